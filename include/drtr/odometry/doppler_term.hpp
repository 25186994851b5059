// drtr/odometry/doppler_term.hpp: the Doppler term J_D of DRO (ALGORITHMS.md section 2, "With
// alternating chirps add a Doppler term ...") and the single-frame ego velocity it gives.
//
// Physics. A return at true range r seen by azimuth n is measured at r + s_n beta u_n (U1 of
// undistortion.hpp), u_n = d_n^T v_n its radial velocity [m/s], s_n = chirp_sign() (+1 on
// up-chirp rows under the default devkit mapping, -1 on down-chirp rows), beta [s] the Doppler
// constant. In bins (range resolution res [m]), with k = beta / res [bins per m/s] and T_n the
// profile at true range, row n shows I_n(m) = T_n(m - s_n k u_n). The rows of the OTHER chirp
// around n (sign -s_n, nearly the same azimuth and u) show T_n(m + s_n k u_n); their interpolation
// G_n at row n's azimuth is therefore G_n(m) = T_n(m + s_n k u_n), and
//   (D1) I_n(m) = G_n(m - sigma_n),   sigma_n = 2 s_n beta u_n / res   [bins].
// On an up-chirp row (s = +1) the row is the other-chirp interpolation moved out by 2 beta u / res
// bins when the target approaches (u > 0); on a down-chirp row it is moved in by as much. Every
// row, up or down, is compared with the interpolation of the other chirp: the sum is symmetric in
// the two chirps by construction.
//
// Interpolation. G_n is the posterior mean of a Gaussian process over the (azimuth, bin) grid,
// squared-exponential kernel k(da, db) = exp(-da^2 / (2 l_a^2) - db^2 / (2 l_b^2)) (unit signal
// variance, l_a = length_scale_azimuths, l_b = length_scale_bins), i.i.d. noise of std
// sigma_e = noise, observed at the other-chirp rows n + a, |a| <= window_azimuths, and the bins
// m + b, |b| <= window_bins (a fixed local window):
//   (D2) G_n(m) = sum_{a,b} w_ab I_{n+a}(m+b),    w = (K + sigma_e^2 I)^-1 k_*,
//        G'_n(m) = sum_{a,b} w'_ab I_{n+a}(m+b),  w' = (K + sigma_e^2 I)^-1 dk_*/dx,
// K the kernel between the window's points, k_* = k(a, b) between them and the query (0, x = 0),
// dk_*/dx = k_* b / l_b^2 the derivative of that covariance in the query's range. On the regular
// grid w and w' are the same for every pixel: one small solve per set of rows present (rows near
// the first and last azimuth miss some neighbours; the scan is not wrapped, its ends are 0.25 s
// apart). G and G' are two fixed linear filters, applied once per scan.
// Between bins, G_n(x) is the cubic Hermite interpolant of (D2)'s values and slopes at the
// integer bins (C1, exact derivative; 0 beyond the filtered window):
//   (D3) G_n(i + t) = h00(t) G_n(i) + h10(t) G'_n(i) + h01(t) G_n(i+1) + h11(t) G'_n(i+1).
// The term sums cubes like the direct term, over the non-zero pixels P_n of each row:
//   (D4) J_D = sum_n J_n(u_n),   J_n(u) = sum_{m in P_n} (I_nm G_n(m - sigma_n(u)))^3,
//   (D5) dJ_n/du = -(2 s_n beta / res) sum_{m in P_n} 3 I_nm^3 G_n(x)^2 G_n'(x),  x = m - sigma_n,
// G_n'(x) the derivative of (D3). J_D depends on the state only through the per-row radial
// velocities u_n: an objective composes it with u_n = d_n^T v_n of its motion model. For a
// velocity v constant over the scan (the body velocity of a vehicle driving and turning: u_n =
// d_n^T v in each azimuth's own frame):
//   (D6) J_D(v) = sum_n J_n(d_n^T v),   dJ_D/dv = sum_n (dJ_n/du) d_n.
//
// Single-frame velocity (estimate_doppler_velocity). J_D(v) is many-peaked (every row has
// clutter); the global initialisation is a Hough vote over v:
//   (D7) c_n(j) = sum_{m in P_n} (I_nm G_n(m - j))^3 for integer shifts |j| <= S (the row's 1-D
//        correlation), c^_n = c_n / max_j c_n (each row votes with weight 1, so a few bright rows
//        cannot outvote the scan), score(v) = sum_n c^_n(sigma_n(d_n^T v)) (c^_n linear between
//        shifts),
// maximised on a coarse grid of v over the disc |v| <= max_speed with each c^_n max-pooled over
// the shifts a coarse cell spans (so the true cell cannot be missed), then on a fine grid around
// the best coarse cells; then J_D(v) itself (D6) is maximised locally from there by normalised
// gradient ascent with step halving (the DRO solver of section 2).
//
// Window edges (D8). A return that straddles the edge of the range window (a wall crossing the
// 4 m circle beside the vehicle) is cut in both chirps at the same measured range, but its two
// copies lie 2 beta u apart: the one shifted inwards loses more. Comparing the cut copies pulls
// every such row's shift towards 0, both chirps the same way, so the whole term is drawn towards
// standing still (-2.8 % at 10 m/s between two plain walls 4 m either side, -0.2 % with (D8)).
// With (D8) the scan is preprocessed over the window widened by a margin that holds the largest
// shift (doppler_preprocess_options), G (D2) is built from all of it, and the sum (D4) takes
// whole returns (runs of consecutive non-zero bins of a row) whose peak lies in the window
// [sum_min_range_m, sum_max_range_m]: each return it uses has both copies complete.
//
// Cost. Construction: the two filters of (D2), (window_azimuths + 1) rows x (2 window_bins + 1)
// taps each, over the range window of every row (4 x 17 taps on 400 x 1500 RAS6 pixels).
// evaluate(): one Hermite lookup per non-zero pixel, no allocation, const (thread-safe).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/undistortion.hpp"

namespace drtr {

/// Options of DopplerTerm. Defaults are the reference values of ALGORITHMS.md section 2.
struct DopplerTermOptions {
  /// [azimuths] GP length scale l_a across azimuths of (D2), > 0. Default 2.
  double length_scale_azimuths = 2.0;
  /// [bins] GP length scale l_b along range of (D2), > 0. Default 4.
  double length_scale_bins = 4.0;
  /// [-] GP noise standard deviation sigma_e on the preprocessed intensities (in [0, 1]) of (D2),
  /// > 0. Default 0.6.
  double noise = 0.6;
  /// [azimuths] the other-chirp rows n + a with |a| <= this feed the interpolation of row n
  /// (a odd: 3 means rows n-3, n-1, n+1, n+3); >= 1. Default 3 (the row 5 azimuths away has
  /// kernel weight exp(-25/8) = 0.04).
  int window_azimuths = 3;
  /// [bins] half-width of the range window of (D2): bins m + b, |b| <= this; >= 0. Default 8
  /// (2 length scales: kernel weight exp(-2) = 0.14 at the edge; the solved weights are far
  /// smaller there).
  int window_bins = 8;
  /// [m] (D8) the sum (D4) takes the pixels of row n whose centre range lies in [sum_min_range_m,
  /// sum_max_range_m], while the interpolation G (D2) uses every pixel of the preprocessed scan.
  /// Negative: the scan's own window (the default). With a scan preprocessed over a window wider
  /// than this by the largest Doppler shift, no return that the sum uses is cut by the window's
  /// edge in one chirp and not in the other (see (D8) in the header comment).
  double sum_min_range_m = -1.0;
  double sum_max_range_m = -1.0;
};

/// [m] (D8) the default margin: 2 beta 20 m/s (2.02 m on a RAS6) plus the interpolation's window
/// and the preprocessing blur (12 bins, 0.53 m).
inline constexpr double kDopplerWindowMarginM = 2.5;

/// (D8) The preprocessing for the Doppler term of a scan whose odometry window is that of `base`
/// (min_range_m / max_range_m < 0: the sensor's): the window widened by margin_m [m] on both
/// sides (not below 0), and in *term the sum's window set to the unwidened one (margin 0: `base`
/// and *term unchanged, the reference). margin_m >= 0;
/// 2 beta v_max plus the interpolation's reach holds every shift up to v_max (2.5 m: 20 m/s on a
/// RAS6).
inline PreprocessOptions doppler_preprocess_options(const PreprocessOptions& base,
                                                    const SensorParameters& sensor,
                                                    double margin_m, DopplerTermOptions* term) {
  ensure(std::isfinite(margin_m) && margin_m >= 0, ErrorCode::kInvalidArgument,
         "doppler window margin must be finite and >= 0");
  if (margin_m == 0) return base;  // the reference: the odometry's window, returns cut at its edges
  const double lo = base.min_range_m < 0 ? sensor.min_range : base.min_range_m;
  const double hi = base.max_range_m < 0 ? sensor.max_range : base.max_range_m;
  PreprocessOptions wide = base;
  wide.min_range_m = std::max(0.0, lo - margin_m);
  wide.max_range_m = hi + margin_m;
  term->sum_min_range_m = lo;
  term->sum_max_range_m = hi;
  return wide;
}

/// The Doppler term (D4) of one scan; see the header comment.
template <typename Scalar>
class DopplerTerm {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;

  /// From one preprocessed scan and the raw scan it came from (angles, up_chirp flags, sensor).
  /// available() is false for sensors without alternating chirps, scans whose flags do not
  /// alternate row by row, a Doppler constant of 0, or fewer than 2 azimuths (reason() says why);
  /// evaluate() then returns 0. Throws Error(kInconsistent) when the two scans disagree in size or
  /// the raw scan's per-azimuth arrays do not match its image, and Error(kInvalidArgument) for
  /// options out of their domain (including DopplerOptions' signs and beta).
  template <typename RawScalar>
  DopplerTerm(const PreprocessedScan<Scalar>& scan, const ScanImage<RawScalar>& raw,
              const DopplerOptions& doppler = {}, const DopplerTermOptions& options = {})
      : options_(options) {
    validate(options);
    const int rows = scan.azimuths();
    const std::size_t n_az = static_cast<std::size_t>(raw.azimuths());
    ensure(rows == raw.azimuths() && scan.bins() == raw.bins(), ErrorCode::kInconsistent,
           "doppler term: the preprocessed scan (" + std::to_string(rows) + " x " +
               std::to_string(scan.bins()) + ") is not the size of the raw scan (" +
               std::to_string(raw.azimuths()) + " x " + std::to_string(raw.bins()) + ")");
    ensure(raw.angle.size() == n_az && raw.up_chirp.size() == n_az, ErrorCode::kInconsistent,
           "doppler term: the raw scan's angles and chirp flags must have one entry per azimuth");
    ensure(std::abs(doppler.up_chirp_sign) == 1.0 && std::abs(doppler.constant_chirp_sign) == 1.0,
           ErrorCode::kInvalidArgument, "doppler term: chirp signs must be +1 or -1");
    beta_ = doppler.beta ? *doppler.beta : DopplerConstants::beta(raw.sensor.doppler_kappa);
    ensure(std::isfinite(beta_) && beta_ >= 0, ErrorCode::kInvalidArgument,
           "doppler term: beta must be finite and >= 0 [s]");
    range_resolution_ = raw.sensor.range_resolution;
    up_chirp_sign_ = doppler.up_chirp_sign;
    rows_ = rows;
    directions_.resize(n_az);
    for (std::size_t n = 0; n < n_az; ++n) {
      const double a = static_cast<double>(raw.angle[n]);
      directions_[n] = Vector2(static_cast<Scalar>(std::cos(a)), static_cast<Scalar>(std::sin(a)));
    }

    if (!raw.sensor.alternating_chirp) {
      reason_ = std::string("the ") + raw.sensor.name +
                " has no alternating chirps: a single scan carries no Doppler information";
      return;
    }
    if (rows < 2) {
      reason_ = "a scan needs at least 2 azimuths for the Doppler term";
      return;
    }
    for (int n = 1; n < rows; ++n) {
      if ((raw.up_chirp[n] != 0) == (raw.up_chirp[n - 1] != 0)) {
        reason_ = "the chirp flags do not alternate (azimuths " + std::to_string(n - 1) + " and " +
                  std::to_string(n) + " are both " + (raw.up_chirp[n] ? "up" : "down") +
                  "-chirp)";
        return;
      }
    }
    if (!(beta_ > 0)) {
      reason_ = "the Doppler constant beta is 0 (Doppler switched off)";
      return;
    }
    available_ = true;

    // (D1): sigma_n = shift_per_velocity_[n] * u_n.
    shift_per_velocity_.resize(n_az);
    for (std::size_t n = 0; n < n_az; ++n)
      shift_per_velocity_[n] = static_cast<Scalar>(
          2.0 * chirp_sign(raw.sensor, raw.up_chirp[n] != 0, doppler) * beta_ / range_resolution_);

    // The non-zero pixels of the sum (D8), grouped by row.
    const double sum_lo = options.sum_min_range_m >= 0 ? options.sum_min_range_m : -1e300;
    const double sum_hi = options.sum_max_range_m >= 0 ? options.sum_max_range_m : 1e300;
    // A return (a run of consecutive non-zero bins of a row) enters whole, by the range of its
    // peak, so that no return the sum uses is cut on one side.
    std::vector<char> keep(scan.pixels.size(), 1);
    if (options.sum_min_range_m >= 0 || options.sum_max_range_m >= 0) {
      std::size_t a = 0;
      while (a < scan.pixels.size()) {
        std::size_t b = a + 1, peak = a;
        while (b < scan.pixels.size() && scan.pixels[b].row == scan.pixels[a].row &&
               scan.pixels[b].bin == scan.pixels[b - 1].bin + 1) {
          if (scan.pixels[b].value > scan.pixels[peak].value) peak = b;
          ++b;
        }
        const double r = raw.sensor.range_of_bin(static_cast<double>(scan.pixels[peak].bin));
        const char in = r >= sum_lo && r <= sum_hi;
        std::fill(keep.begin() + static_cast<std::ptrdiff_t>(a),
                  keep.begin() + static_cast<std::ptrdiff_t>(b), in);
        a = b;
      }
    }
    row_start_.assign(static_cast<std::size_t>(rows) + 1, 0);
    for (std::size_t i = 0; i < scan.pixels.size(); ++i)
      if (keep[i]) ++row_start_[static_cast<std::size_t>(scan.pixels[i].row) + 1];
    for (int n = 0; n < rows; ++n) row_start_[n + 1] += row_start_[n];
    pixel_bin_.resize(static_cast<std::size_t>(row_start_[rows]));
    pixel_value_.resize(pixel_bin_.size());
    {
      std::vector<int> fill(row_start_.begin(), row_start_.end() - 1);
      for (std::size_t i = 0; i < scan.pixels.size(); ++i) {
        if (!keep[i]) continue;
        const auto& p = scan.pixels[i];
        const int k = fill[static_cast<std::size_t>(p.row)]++;
        pixel_bin_[k] = p.bin;
        pixel_value_[k] = p.value;
      }
    }
    build_interpolation(scan);
  }

  bool available() const { return available_; }
  /// Why the term is not available (empty when it is).
  const std::string& reason() const { return reason_; }
  int azimuths() const { return rows_; }
  /// [s] the Doppler constant beta used.
  double beta() const { return beta_; }
  /// [m] range resolution of the scan's sensor.
  double range_resolution() const { return range_resolution_; }
  /// s_n on up-chirp rows (DopplerOptions::up_chirp_sign).
  double up_chirp_sign() const { return up_chirp_sign_; }
  /// [bins per m/s] d sigma_n / d u_n = 2 s_n beta / res of (D1) (0 when not available).
  Scalar shift_per_velocity(int n) const {
    return available_ ? shift_per_velocity_[static_cast<std::size_t>(n)] : Scalar(0);
  }
  /// Number of non-zero pixels of row n (0 when not available).
  int row_pixels(int n) const {
    return available_ ? row_start_[static_cast<std::size_t>(n) + 1] -
                            row_start_[static_cast<std::size_t>(n)]
                      : 0;
  }
  /// Number of non-zero pixels of the scan (0 when not available).
  int pixels() const { return available_ ? static_cast<int>(pixel_bin_.size()) : 0; }
  /// d_n = (cos alpha_n, sin alpha_n) of every azimuth.
  const std::vector<Vector2>& directions() const { return directions_; }
  /// G_n(m) of (D2) at the integer bins: row n, column k is bin interpolation_first_bin() + k
  /// (empty when not available).
  const ImageX<Scalar>& interpolation() const { return g_; }
  /// G'_n(m) of (D2) [1/bin], laid out like interpolation().
  const ImageX<Scalar>& interpolation_derivative() const { return dg_; }
  /// The bin of column 0 of interpolation() (its first and last columns are the zeros beyond the
  /// filtered window).
  int interpolation_first_bin() const { return col0_; }

  /// (D4) J_D for per-row radial velocities radial_velocity[n] = d_n^T v_n [m/s], n = 0..N-1; if
  /// d_du is given it receives dJ_D/du_n [s/m] (D5) per row (zeros when not available). No
  /// allocation.
  Scalar evaluate(const Scalar* radial_velocity, Scalar* d_du = nullptr) const {
    if (!available_) {
      if (d_du) std::fill(d_du, d_du + rows_, Scalar(0));
      return Scalar(0);
    }
    double total = 0;
    for (int n = 0; n < rows_; ++n) {
      Scalar derivative = 0;
      total += static_cast<double>(row_value(n, radial_velocity[n], d_du ? &derivative : nullptr));
      if (d_du) d_du[n] = derivative;
    }
    return static_cast<Scalar>(total);
  }

  /// (D6) J_D for a velocity v [m/s] constant over the scan (u_n = d_n^T v); gradient [s/m]
  /// receives dJ_D/dv. No allocation.
  Scalar evaluate(const Vector2& v, Vector2* gradient = nullptr) const {
    if (gradient) gradient->setZero();
    if (!available_) return Scalar(0);
    double total = 0;
    Vector2 g = Vector2::Zero();
    for (int n = 0; n < rows_; ++n) {
      if (row_start_[n] == row_start_[n + 1]) continue;
      const Vector2& d = directions_[static_cast<std::size_t>(n)];
      Scalar derivative = 0;
      total += static_cast<double>(row_value(n, d.dot(v), gradient ? &derivative : nullptr));
      if (gradient) g += derivative * d;
    }
    if (gradient) *gradient = g;
    return static_cast<Scalar>(total);
  }

  /// J_n(u) of (D4) for one row n and its radial velocity u [m/s]; d_du receives dJ_n/du (D5).
  Scalar row_value(int n, Scalar u, Scalar* d_du = nullptr) const {
    if (d_du) *d_du = Scalar(0);
    if (!available_) return Scalar(0);
    const int begin = row_start_[static_cast<std::size_t>(n)];
    const int end = row_start_[static_cast<std::size_t>(n) + 1];
    if (begin == end) return Scalar(0);
    const Scalar c = shift_per_velocity_[static_cast<std::size_t>(n)];
    const Scalar sigma = c * u;
    const Scalar* g = g_.row(n).data();
    const Scalar* dg = dg_.row(n).data();
    // Stored coordinate x = m - sigma - col0; Hermite cells [i, i+1] with 0 <= i < last_cell.
    const Scalar shift = sigma + static_cast<Scalar>(col0_);
    const Scalar last_cell = static_cast<Scalar>(g_.cols() - 1);
    Scalar value = 0, slope = 0;
    for (int k = begin; k < end; ++k) {
      const Scalar x = static_cast<Scalar>(pixel_bin_[k]) - shift;
      if (!(x >= Scalar(0) && x < last_cell)) continue;  // G = 0 there (and NaN-safe)
      const int i = static_cast<int>(x);
      const Scalar t = x - static_cast<Scalar>(i);
      const Scalar t2 = t * t, t3 = t2 * t;
      // (D3)
      const Scalar h00 = Scalar(2) * t3 - Scalar(3) * t2 + Scalar(1);
      const Scalar h10 = t3 - Scalar(2) * t2 + t;
      const Scalar h01 = Scalar(3) * t2 - Scalar(2) * t3;
      const Scalar h11 = t3 - t2;
      const Scalar p = h00 * g[i] + h10 * dg[i] + h01 * g[i + 1] + h11 * dg[i + 1];
      const Scalar iv = pixel_value_[k];
      const Scalar q = iv * p;
      value += q * q * q;
      if (d_du) {
        const Scalar dp = (Scalar(6) * t2 - Scalar(6) * t) * (g[i] - g[i + 1]) +
                          (Scalar(3) * t2 - Scalar(4) * t + Scalar(1)) * dg[i] +
                          (Scalar(3) * t2 - Scalar(2) * t) * dg[i + 1];
        slope += Scalar(3) * q * q * iv * dp;
      }
    }
    // (D5): dx/du = -c.
    if (d_du) *d_du = -c * slope;
    return value;
  }

  /// (D7) c_n(j), j = -max_shift..max_shift, into out[j + max_shift] (2 max_shift + 1 entries):
  /// J_n at the integer shifts sigma_n = j [bins], G at integer bins (no interpolation). Zeros
  /// when not available.
  void shift_correlation(int n, int max_shift, double* out) const {
    std::fill(out, out + 2 * max_shift + 1, 0.0);
    if (!available_) return;
    const int begin = row_start_[static_cast<std::size_t>(n)];
    const int end = row_start_[static_cast<std::size_t>(n) + 1];
    const Scalar* g = g_.row(n).data();
    const int cols = static_cast<int>(g_.cols());
    for (int k = begin; k < end; ++k) {
      const double iv = static_cast<double>(pixel_value_[k]);
      const double iv3 = iv * iv * iv;
      const int base = pixel_bin_[k] - col0_;  // stored index of shift 0
      // Stored index base - j must lie in [0, cols - 1].
      const int j_lo = std::max(-max_shift, base - (cols - 1));
      const int j_hi = std::min(max_shift, base);
      for (int j = j_lo; j <= j_hi; ++j) {
        const double gv = static_cast<double>(g[base - j]);
        out[j + max_shift] += iv3 * gv * gv * gv;
      }
    }
  }

  /// The GP weights w (D2) of the full window (every neighbour present), indexed
  /// [row offset index][b + window_bins] with row offsets -A, -A+2, ..., A (A the largest odd
  /// number <= window_azimuths); for tests and documentation.
  std::vector<std::vector<double>> full_window_weights(bool derivative = false) const {
    std::vector<int> offsets = row_offsets();
    const Weights w = solve_weights((1u << offsets.size()) - 1u, offsets);
    return derivative ? w.slope : w.value;
  }

 private:
  struct Weights {
    std::vector<std::vector<double>> value;  // [offset][b + B]
    std::vector<std::vector<double>> slope;
  };

  static void validate(const DopplerTermOptions& o) {
    ensure(std::isfinite(o.length_scale_azimuths) && o.length_scale_azimuths > 0 &&
               std::isfinite(o.length_scale_bins) && o.length_scale_bins > 0,
           ErrorCode::kInvalidArgument, "doppler term: GP length scales must be positive");
    ensure(std::isfinite(o.noise) && o.noise > 0, ErrorCode::kInvalidArgument,
           "doppler term: GP noise must be a positive standard deviation");
    ensure(o.window_azimuths >= 1 && o.window_azimuths <= 15, ErrorCode::kInvalidArgument,
           "doppler term: window_azimuths must be in [1, 15] (got " +
               std::to_string(o.window_azimuths) + ")");
    ensure(o.window_bins >= 0 && o.window_bins <= 64, ErrorCode::kInvalidArgument,
           "doppler term: window_bins must be in [0, 64] (got " + std::to_string(o.window_bins) +
               ")");
    ensure(std::isfinite(o.sum_min_range_m) && std::isfinite(o.sum_max_range_m) &&
               (o.sum_min_range_m < 0 || o.sum_max_range_m < 0 ||
                o.sum_min_range_m < o.sum_max_range_m),
           ErrorCode::kInvalidArgument,
           "doppler term: sum_min_range_m and sum_max_range_m must be finite, and the minimum "
           "below the maximum when both are set");
  }

  // The other-chirp row offsets: odd a with |a| <= window_azimuths.
  std::vector<int> row_offsets() const {
    std::vector<int> offsets;
    const int a_max = options_.window_azimuths % 2 == 1 ? options_.window_azimuths
                                                        : options_.window_azimuths - 1;
    for (int a = -a_max; a <= a_max; a += 2) offsets.push_back(a);
    return offsets;
  }

  // (D2) for the rows of `offsets` selected by `mask`, in double.
  Weights solve_weights(unsigned mask, const std::vector<int>& offsets) const {
    const int B = options_.window_bins;
    const int taps = 2 * B + 1;
    const double la2 = options_.length_scale_azimuths * options_.length_scale_azimuths;
    const double lb2 = options_.length_scale_bins * options_.length_scale_bins;
    std::vector<int> pa, pb, po;  // points: row offset, bin offset, offset index
    for (std::size_t j = 0; j < offsets.size(); ++j) {
      if (!(mask & (1u << j))) continue;
      for (int b = -B; b <= B; ++b) {
        pa.push_back(offsets[j]);
        pb.push_back(b);
        po.push_back(static_cast<int>(j));
      }
    }
    const int P = static_cast<int>(pa.size());
    Eigen::MatrixXd K(P, P);
    Eigen::MatrixXd rhs(P, 2);
    for (int i = 0; i < P; ++i) {
      for (int j = 0; j < P; ++j) {
        const double da = pa[i] - pa[j], db = pb[i] - pb[j];
        K(i, j) = std::exp(-da * da / (2 * la2) - db * db / (2 * lb2));
      }
      K(i, i) += options_.noise * options_.noise;
      const double ks = std::exp(-static_cast<double>(pa[i]) * pa[i] / (2 * la2) -
                                 static_cast<double>(pb[i]) * pb[i] / (2 * lb2));
      rhs(i, 0) = ks;
      rhs(i, 1) = ks * pb[i] / lb2;  // dk_*/dx at x = 0
    }
    const Eigen::MatrixXd w = K.llt().solve(rhs);
    Weights out;
    out.value.assign(offsets.size(), std::vector<double>(static_cast<std::size_t>(taps), 0.0));
    out.slope = out.value;
    for (int i = 0; i < P; ++i) {
      out.value[po[i]][pb[i] + B] = w(i, 0);
      out.slope[po[i]][pb[i] + B] = w(i, 1);
    }
    return out;
  }

  // (D2) applied to the whole scan: G and G' over the range window widened by window_bins, plus
  // one zero column either side.
  void build_interpolation(const PreprocessedScan<Scalar>& scan) {
    const int rows = rows_;
    const int B = options_.window_bins;
    const int first = scan.first_bin;
    const int width = std::max(0, scan.last_bin - scan.first_bin + 1);
    const int filtered = width + 2 * B;  // columns first - B .. last + B
    col0_ = first - B - 1;
    g_ = ImageX<Scalar>::Zero(rows, filtered + 2);
    dg_ = ImageX<Scalar>::Zero(rows, filtered + 2);
    if (width == 0) return;
    // (D2) as a scatter: G_n(m) = sum_j sum_b w_jb I_{n + a_j}(m + b), so each non-zero source
    // pixel (bin p) adds w_jb I to column m = p - b of the rows that read it. The preprocessed
    // image is sparse (about a tenth of the window), so this costs an order of magnitude less
    // than filtering every bin.
    std::vector<std::size_t> row_begin(static_cast<std::size_t>(rows) + 1, 0);
    for (const auto& p : scan.pixels) ++row_begin[static_cast<std::size_t>(p.row) + 1];
    for (int n = 0; n < rows; ++n) row_begin[n + 1] += row_begin[n];

    const std::vector<int> offsets = row_offsets();
    const std::size_t n_off = offsets.size();
    std::vector<Weights> cache(std::size_t{1} << n_off);
    std::vector<char> solved(cache.size(), 0);
    std::vector<Scalar> wv(static_cast<std::size_t>(2 * B + 1)), ws(wv.size());
    for (int n = 0; n < rows; ++n) {
      unsigned mask = 0;
      for (std::size_t j = 0; j < n_off; ++j)
        if (n + offsets[j] >= 0 && n + offsets[j] < rows) mask |= 1u << j;
      if (!solved[mask]) {
        cache[mask] = solve_weights(mask, offsets);
        solved[mask] = 1;
      }
      const Weights& w = cache[mask];
      Scalar* g = g_.row(n).data();
      Scalar* dg = dg_.row(n).data();
      for (std::size_t j = 0; j < n_off; ++j) {
        if (!(mask & (1u << j))) continue;
        for (int b = -B; b <= B; ++b) {
          wv[b + B] = static_cast<Scalar>(w.value[j][b + B]);
          ws[b + B] = static_cast<Scalar>(w.slope[j][b + B]);
        }
        const int source = n + offsets[j];
        for (std::size_t i = row_begin[source]; i < row_begin[source + 1]; ++i) {
          const auto& p = scan.pixels[i];
          // Stored column k (1..filtered) is bin col0_ + k; source bin p.bin feeds m = p.bin - b.
          const int k0 = p.bin - col0_;
          for (int b = -B; b <= B; ++b) {
            g[k0 - b] += wv[b + B] * p.value;
            dg[k0 - b] += ws[b + B] * p.value;
          }
        }
      }
    }
  }

  DopplerTermOptions options_;
  bool available_ = false;
  std::string reason_;
  int rows_ = 0;
  double beta_ = 0;
  double range_resolution_ = 0;
  double up_chirp_sign_ = 1;
  std::vector<Vector2> directions_;
  std::vector<Scalar> shift_per_velocity_;
  std::vector<int> row_start_;
  std::vector<int> pixel_bin_;
  std::vector<Scalar> pixel_value_;
  ImageX<Scalar> g_, dg_;
  int col0_ = 0;
};

/// Options of estimate_doppler_velocity.
struct DopplerVelocityOptions {
  /// [m/s] largest speed searched (the disc |v| <= this), > 0. Default 40.
  double max_speed_mps = 40.0;
  /// [m/s] spacing of the coarse Hough grid of (D7), > 0. Default 1.
  double coarse_step_mps = 1.0;
  /// [m/s] spacing of the fine grid searched within one coarse step of each coarse candidate, > 0
  /// and <= coarse_step_mps. Default 0.1.
  double fine_step_mps = 0.1;
  /// [-] coarse cells (the best ones, at least 2 coarse steps apart) refined on the fine grid,
  /// >= 1. Default 3.
  int candidates = 3;
  /// [m/s] the local refinement stops when its step falls below this, > 0. Default 1e-4.
  double tolerance_mps = 1e-4;
  /// [-] most evaluations of J_D in the local refinement, >= 1. Default 200.
  int max_iterations = 200;
  /// [-] fewest rows with returns (non-zero pixels) for an estimate, >= 2. Default 20.
  int min_rows = 20;
  /// [-] smallest ratio of the eigenvalues of sum_n d_n d_n^T over the rows with returns: below
  /// it the returns lie in too narrow a sector to observe both velocity components. Default 0.02.
  double min_direction_spread = 0.02;
};

/// The single-frame ego velocity of estimate_doppler_velocity.
struct DopplerVelocity {
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  ///< [m/s] radar frame (x forward, y right)
  double objective = 0;  ///< J_D (D6) at the estimate
  int iterations = 0;    ///< J_D evaluations of the local refinement
  int rows = 0;          ///< rows with returns that voted (D7)
  double vote = 0;       ///< [rows] the Hough score of (D7) at the fine-grid maximum
  bool ok = false;       ///< false: reason says why (no alternating chirps, too few returns, no peak)
  std::string reason;
};

/// The single-frame ego velocity from the Doppler term alone (what DRO does on its first scan):
/// the Hough vote of (D7) on a coarse then a fine grid, then a local maximisation of J_D(v) (D6)
/// by normalised gradient ascent with step halving. Never throws for data (only for options out
/// of their domain: Error(kInvalidArgument)); ok = false with a reason when the term is not
/// available, there are too few returns, or no correlation peak.
template <typename Scalar>
DopplerVelocity estimate_doppler_velocity(const DopplerTerm<Scalar>& term,
                                          const DopplerVelocityOptions& options = {}) {
  ensure(std::isfinite(options.max_speed_mps) && options.max_speed_mps > 0 &&
             std::isfinite(options.coarse_step_mps) && options.coarse_step_mps > 0 &&
             std::isfinite(options.fine_step_mps) && options.fine_step_mps > 0 &&
             options.fine_step_mps <= options.coarse_step_mps &&
             std::isfinite(options.tolerance_mps) && options.tolerance_mps > 0,
         ErrorCode::kInvalidArgument,
         "doppler velocity: speeds and steps must be positive, fine_step <= coarse_step");
  ensure(options.candidates >= 1 && options.max_iterations >= 1 && options.min_rows >= 2,
         ErrorCode::kInvalidArgument,
         "doppler velocity: candidates and max_iterations must be >= 1, min_rows >= 2");
  DopplerVelocity result;
  if (!term.available()) {
    result.reason = term.reason();
    return result;
  }
  const int rows = term.azimuths();

  // Rows with returns, and whether their directions observe both components.
  std::vector<int> used;
  Eigen::Matrix2d spread = Eigen::Matrix2d::Zero();
  for (int n = 0; n < rows; ++n) {
    if (term.row_pixels(n) == 0) continue;
    used.push_back(n);
    const Eigen::Vector2d d = term.directions()[static_cast<std::size_t>(n)].template cast<double>();
    spread += d * d.transpose();
  }
  result.rows = static_cast<int>(used.size());
  if (result.rows < options.min_rows) {
    result.reason = "too few returns: " + std::to_string(result.rows) +
                    " azimuths have pixels above threshold (need " +
                    std::to_string(options.min_rows) + ")";
    return result;
  }
  {
    // Eigenvalues of the symmetric 2 x 2 matrix: mean -+ radius.
    const double mean = 0.5 * (spread(0, 0) + spread(1, 1));
    const double radius = std::hypot(0.5 * (spread(0, 0) - spread(1, 1)), spread(0, 1));
    if (!(mean - radius >= options.min_direction_spread * (mean + radius))) {
      result.reason = "the returns lie in too narrow a sector to observe both velocity components";
      return result;
    }
  }

  // (D7) per-row curves over |j| <= S, normalised to a peak of 1.
  double max_c = 0;
  for (int n : used) max_c = std::max(max_c, std::abs(static_cast<double>(term.shift_per_velocity(n))));
  const int S = static_cast<int>(std::ceil(max_c * options.max_speed_mps)) + 2;
  const int L = 2 * S + 1;
  std::vector<double> curves(used.size() * static_cast<std::size_t>(L));
  std::vector<int> voters;  // index into used of rows with a positive peak
  for (std::size_t i = 0; i < used.size(); ++i) {
    double* c = curves.data() + i * L;
    term.shift_correlation(used[i], S, c);
    double peak = 0;
    for (int j = 0; j < L; ++j) peak = std::max(peak, c[j]);
    if (!(peak > 0)) continue;
    for (int j = 0; j < L; ++j) c[j] = std::max(0.0, c[j]) / peak;
    voters.push_back(static_cast<int>(i));
  }
  if (static_cast<int>(voters.size()) < options.min_rows) {
    result.reason = "no correlation peak: " + std::to_string(voters.size()) +
                    " azimuths correlate with the other chirp at any shift (need " +
                    std::to_string(options.min_rows) + ")";
    return result;
  }
  // Per voter: a_n = (2 s_n beta / res) d_n, so sigma_n(v) = a_n^T v [bins].
  std::vector<Eigen::Vector2d> a(voters.size());
  for (std::size_t k = 0; k < voters.size(); ++k) {
    const int n = used[static_cast<std::size_t>(voters[k])];
    a[k] = static_cast<double>(term.shift_per_velocity(n)) *
           term.directions()[static_cast<std::size_t>(n)].template cast<double>();
  }
  // Linear interpolation of a curve at shift sigma (0 outside).
  auto sample = [&](const double* c, double sigma) {
    const double x = sigma + S;
    if (!(x >= 0 && x <= L - 1)) return 0.0;
    const int i = std::min(static_cast<int>(x), L - 2);
    const double t = x - i;
    return (1 - t) * c[i] + t * c[i + 1];
  };
  auto score = [&](const std::vector<double>& source, const Eigen::Vector2d& v) {
    double s = 0;
    for (std::size_t k = 0; k < voters.size(); ++k)
      s += sample(source.data() + static_cast<std::size_t>(voters[k]) * L, a[k].dot(v));
    return s;
  };

  // Coarse grid on curves max-pooled over the shifts a cell spans: |a_n^T dv| <= |a_n| h sqrt(2)
  // for |dv_x|, |dv_y| <= h = coarse_step / 2.
  const double h = options.coarse_step_mps / 2;
  const int pool = static_cast<int>(std::ceil(max_c * h * std::sqrt(2.0)));
  std::vector<double> pooled(curves.size(), 0.0);
  for (int vi : voters) {
    const double* c = curves.data() + static_cast<std::size_t>(vi) * L;
    double* p = pooled.data() + static_cast<std::size_t>(vi) * L;
    for (int j = 0; j < L; ++j) {
      double m = 0;
      for (int i = std::max(0, j - pool); i <= std::min(L - 1, j + pool); ++i) m = std::max(m, c[i]);
      p[j] = m;
    }
  }
  struct Cell {
    Eigen::Vector2d v;
    double score;
  };
  std::vector<Cell> cells;
  const int half = static_cast<int>(std::floor(options.max_speed_mps / options.coarse_step_mps));
  for (int ix = -half; ix <= half; ++ix)
    for (int iy = -half; iy <= half; ++iy) {
      const Eigen::Vector2d v(ix * options.coarse_step_mps, iy * options.coarse_step_mps);
      if (v.norm() > options.max_speed_mps + 1e-9) continue;
      cells.push_back({v, score(pooled, v)});
    }
  std::sort(cells.begin(), cells.end(),
            [](const Cell& x, const Cell& y) { return x.score > y.score; });
  std::vector<Eigen::Vector2d> seeds;
  for (const Cell& c : cells) {
    if (static_cast<int>(seeds.size()) >= options.candidates) break;
    bool far = true;
    for (const auto& s : seeds)
      if ((s - c.v).cwiseAbs().maxCoeff() < 2 * options.coarse_step_mps - 1e-9) far = false;
    if (far) seeds.push_back(c.v);
  }

  // Fine grid within one coarse step of each seed, on the unpooled curves.
  Eigen::Vector2d best_v = Eigen::Vector2d::Zero();
  double best_score = -1;
  const int fine = static_cast<int>(std::ceil(options.coarse_step_mps / options.fine_step_mps));
  for (const auto& seed : seeds)
    for (int ix = -fine; ix <= fine; ++ix)
      for (int iy = -fine; iy <= fine; ++iy) {
        const Eigen::Vector2d v =
            seed + options.fine_step_mps * Eigen::Vector2d(static_cast<double>(ix), static_cast<double>(iy));
        if (v.norm() > options.max_speed_mps + 1e-9) continue;
        const double s = score(curves, v);
        if (s > best_score) {
          best_score = s;
          best_v = v;
        }
      }
  result.vote = best_score;

  // Local maximisation of J_D(v) (D6): normalised gradient ascent, the step halved (and the move
  // reverted) whenever J_D does not increase.
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  Vector2 x = best_v.template cast<Scalar>();
  Vector2 grad, grad_new;
  double J = static_cast<double>(term.evaluate(x, &grad));
  int evaluations = 1;
  double q = options.fine_step_mps;
  while (evaluations < options.max_iterations && q >= options.tolerance_mps) {
    const double g_norm = grad.template cast<double>().norm();
    if (!(g_norm > 0) || !std::isfinite(g_norm)) break;
    const Vector2 x_new =
        (x.template cast<double>() + (q / g_norm) * grad.template cast<double>()).template cast<Scalar>();
    const double J_new = static_cast<double>(term.evaluate(x_new, &grad_new));
    ++evaluations;
    if (J_new > J) {
      x = x_new;
      J = J_new;
      grad = grad_new;
    } else {
      q *= 0.5;
    }
  }
  result.velocity = x.template cast<double>();
  result.objective = J;
  result.iterations = evaluations;
  if (!(J > 0) || !result.velocity.allFinite()) {
    result.reason = "no correlation peak: J_D is not positive at the best vote";
    return result;
  }
  result.ok = true;
  return result;
}

}  // namespace drtr
