// drtr/odometry/smoothed_scan.hpp: DRO's smoothed scan (local map) M and its blurred, sampled copy
// Mbar (ALGORITHMS.md section 2, "Smoothed scan (local map) M").
//
// M is a square Cartesian image, resolution res [m/px], 2 half + 1 pixels a side (half =
// ceil(radius / res)), pixel (i, j) at the point window_centre + (-(i - half) res, (j - half) res)
// (x forward, y right, the grid of core/cartesian_grid.hpp). Per scan k:
//   (S1) M_k = (1 - beta_ema) M_{k-1} + beta_ema I_k,      M_1 = I_1,
// with I_k the preprocessed scan converted to Cartesian (S3)-(S4), and the solver samples
//   (S5) Mbar = kappa (G * M),  G = [1 2 1]^T [1 2 1] / 16 (the 3x3 binomial Gaussian, sigma about
//        0.85 px, zero padding at the window edge), kappa = max M / max (G * M),
// "rescaled to the same maximum". Both maxima are taken over the region refreshed by the insert:
// the 4 x 4 pixel tiles in which the scan changed M, and their 8 neighbour tiles (which hold every
// pixel whose 3 x 3 neighbourhood changed); Mbar is recomputed there, and pixels outside keep the
// kappa of the insert that last refreshed them. The new scan normally holds the map's strongest
// returns, so this differs from the global maxima only by a slowly varying factor near 1.
//
// FIXED MAP FRAME. The reference re-expresses the old map in every new scan-start frame ("move the
// old map by the predicted motion"). Here M lives in one fixed map frame (the frame of the caller's
// poses T_map_scan): the new scan is placed into the map at T_map_scan instead, which is the same
// geometry without re-interpolating (and so re-blurring) the whole old map every scan. The stored
// window follows the radar by whole-pixel shifts (exact copies, no interpolation): when the latest
// scan origin is farther than recentre_distance_m from the window centre, the window is recentred
// on the lattice pixel nearest to that origin; content leaving the window is dropped and newly
// exposed pixels are 0. The lattice is fixed by the first insert (centre at the nearest multiple
// of res to the first origin), so recentring never moves content off it.
//
//   (S2) lazy decay: M = s U, Mbar = s Ubar with one global scale s. An insert sets
//        s_k = (1 - beta_ema) s_{k-1} and U += (beta_ema / s_k) I_k, which is (S1) for every pixel
//        while touching only the pixels where I_k != 0. The first insert (and every insert with
//        beta_ema = 1) clears the content and sets s = 1, U = I. When s falls below 1e-12 the
//        content is multiplied by s (values under 1e-30 flushed to 0) and s reset to 1.
//
// Cartesian conversion of scan I (rows n = 0..N-1, bins m, pixel (n, m) at h = r_m e_n + o_n in
// the scan-start frame S, (U2) of undistortion.hpp, o_n = p_n - s_n e_n with p_n the azimuth's
// position and s_n = e_n^T (p_n - o_n) its range-Doppler shift; S at T_map_scan in the map):
//   (S3) a map pixel p goes to q = T_map_scan^-1 p. Between rows n and n+1 (row N-1 is followed
//        by row 0: the scan wraps across 2 pi) the beams are interpolated linearly,
//        e(f) = (1-f) e_n + f e_{n+1}, p(f) = (1-f) p_n + f p_{n+1}, f in [0, 1). q lies in cell
//        n when c(n) = e_n x (q - p_n) >= 0 > c(n+1) (x: the 2-D cross product; c decreases
//        through 0 where the beam sweeps past q, and increases through 0 on the opposite ray). The
//        cell is found by walking from a guess (a 4096-entry table angle -> row built from the
//        rows' e_n angles, or the previous pixel's cell); f is the root in [0, 1) of the quadratic
//        e(f) x (q - p(f)) = 0, r = e(f)^T (q - p(f)) / |e(f)|^2 the range from the beam's origin,
//        and each row is read at its own measured range r + s_k, the fractional bin
//        col_k = (r + s_k - range_offset) / range_resolution - 0.5 (k = n, n+1). Interpolating o
//        instead would read both rows at one bin: with alternating chirps s_n and s_{n+1} differ
//        by 2 beta d^T v (2.2 m straight ahead at 22 m/s), and every return would be smeared over
//        that length in the map. No atan2 approximation enters the result: the table only seeds
//        the walk. Where the beams cover a direction twice (a yaw rate > 0 sweeps them over more
//        than 2 pi) the walk keeps the first cell it reaches (from the table's guess: the earlier
//        rows).
//   (S4) I_cart(p) = (1-f) ((1-g_n) I(n, m_n) + g_n I(n, m_n+1)) + f ((1-g_{n+1}) I(n+1, m_{n+1})
//        + g_{n+1} I(n+1, m_{n+1}+1)) with m_k = floor(col_k), g_k = col_k - m_k (the last cell of
//        the window when col_k = last_bin); a row's term is 0 when its col_k is outside
//        [first_bin, last_bin] or r + s_k > max_range_m.
//
// Coverage. The map remembers which pixels any inserted scan covered: (S9) after an insert, every
// pixel within max_range_m of the scan's first or last azimuth position (the union of the two
// discs; the lens they miss between them is under 1 cm wide at 70 m and 3 m apart) is seen.
// covered(p) reads that flag. With fill_unseen, (S1') replaces (S1) on pixels not yet seen:
//   (S1') M_k = I_k     where no earlier scan covered the pixel.
// The odometry masks the scan pixels whose predicted map position is not covered (a scan pixel
// beyond the map's front edge finds nothing there, and moving the scan back would find the wall
// it belongs to: the same pull towards less motion as the ramp).
//
// Sampling (the solver's hot path; inline, no allocation, no throw):
//   (S6) sample: Mbar bilinear at p and the exact derivative of that bilinear interpolant [1/m].
//   (S7) sample_smooth: gradient = bilinear interpolation of the central-difference images
//        Gi = (Mbar(i+1, j) - Mbar(i-1, j)) / 2, Gj = (Mbar(i, j+1) - Mbar(i, j-1)) / 2 (Mbar = 0
//        outside the window), converted to x, y [1/m]; Hessian = the derivative of that
//        interpolant, symmetrised [1/m^2]. Both are computed from Mbar's 4 x 4 neighbourhood on the
//        fly, so no gradient images are stored.
// Outside the window (fractional pixel outside [0, 2 half]^2) value, gradient and Hessian are 0
// and the samplers return false.
//
// Skipping empty space:
//   (S8) skipping: the points of cell n at ranges [ra, rb] from the beams' origins lie in the
//        convex hull of the four corners r e_k + p_k, r in {ra, rb}, k in {n, n+1}, so a map pixel
//        can be non-zero only if it lies in the bounding box of such a hull for a (row cell, bin
//        block) with a non-zero pixel, ra and rb the block's measured ranges less the larger and
//        the smaller of the two rows' shifts s_k. Only the 4 x 4
//        pixel tiles those boxes touch are converted; every other pixel of I_cart is exactly 0 and,
//        by (S2), costs nothing. The result is identical to converting every pixel.
//
// Cost. Memory: two (2 half + 3)^2 images of Scalar (M and Mbar with a one-pixel zero border),
// 72 MB in float at the defaults. insert: O(N x window bins) to find the occupied polar blocks, the
// conversion of the occupied tiles, a blur and rescale pass over the changed tiles; a
// recentring copies the window once. Buffers are reused: no allocation after the first insert of a
// given scan size. On the real RAS6 frame (0.1 m/px, 150 m) an insert takes about 6 ms on one core
// (bench_odometry BM_SmoothedScanInsert_RAS6); sample about 5 ns, sample_smooth about 11 ns.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "drtr/core/cartesian_grid.hpp"
#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/undistortion.hpp"

namespace drtr {

/// Options of SmoothedScan. Defaults: the RAS6 on-road values of ALGORITHMS.md section 2.
struct SmoothedScanOptions {
  /// [m/px] pixel size of M, > 0. Default 0.1.
  double resolution_m = 0.1;
  /// [m] half-side of the stored square window, > 0 (at most 10000 pixels). Default 150.
  double radius_m = 150.0;
  /// (0, 1], weight of the new scan in (S1). Default 0.25 (DRT&R; the odometry code alone: 0.1).
  double beta_ema = 0.25;
  /// [m] >= 0 and < radius_m: the window is recentred when the scan origin is farther than this
  /// from its centre. Default 20.
  double recentre_distance_m = 20.0;
  /// (S1') a pixel the map has never covered takes the new scan's value, M = I (weight 1), instead
  /// of beta_ema I: without it a region ramps up over about 1 / beta_ema scans after it comes into
  /// range, and the dim front edge of the map pulls every scan back along uniform walls (a
  /// corridor drive 1.6 % short without Doppler at beta 0.25, 5.7 % at 0.1). false: the
  /// reference's (S1). Default true.
  bool fill_unseen = true;
};

namespace detail {

/// The per-scan part of (S3)-(S4) and (S8): converts one preprocessed scan, placed at T_map_scan,
/// to map pixels of a window. Kept in a reusable object so an insert allocates nothing; public for
/// tests (SmoothedScan uses it; value() is the unskipped per-pixel reference).
template <typename Scalar>
class ScanToWindow {
 public:
  static constexpr int kTableSize = 4096;

  /// Validates the inputs (Error) and builds the per-row arrays and the guess table.
  /// centre_x/centre_y [m]: map point of window pixel (half, half); res [m/px].
  void prepare(const PreprocessedScan<Scalar>& scan, const Undistortion<Scalar>& h,
               const SE2<Scalar>& T_map_scan, double range_resolution_m, double range_offset_m,
               Scalar centre_x, Scalar centre_y, Scalar res, int half) {
    const int rows = scan.azimuths();
    const int bins = scan.bins();
    ensure(rows > 0 && bins > 0, ErrorCode::kInvalidArgument,
           "smoothed scan: the preprocessed scan is empty (" + std::to_string(rows) + " x " +
               std::to_string(bins) + ")");
    ensure(h.azimuths() == rows, ErrorCode::kInconsistent,
           "smoothed scan: the undistortion has " + std::to_string(h.azimuths()) +
               " azimuths, the scan " + std::to_string(rows));
    ensure(rows >= 2, ErrorCode::kInvalidArgument,
           "smoothed scan: a scan needs at least 2 azimuths to interpolate between");
    ensure(scan.first_bin >= 0 && scan.first_bin <= scan.last_bin && scan.last_bin < bins,
           ErrorCode::kInconsistent,
           "smoothed scan: the scan's range window [" + std::to_string(scan.first_bin) + ", " +
               std::to_string(scan.last_bin) + "] is not inside its " + std::to_string(bins) +
               " bins");
    ensure(std::isfinite(scan.max_range_m) && scan.max_range_m > 0, ErrorCode::kInconsistent,
           "smoothed scan: the scan's max_range_m must be finite and > 0");
    ensure(std::isfinite(range_resolution_m) && range_resolution_m > 0,
           ErrorCode::kInvalidArgument,
           "smoothed scan: range_resolution_m must be finite and > 0 (got " +
               std::to_string(range_resolution_m) + ")");
    ensure(std::isfinite(range_offset_m), ErrorCode::kInvalidArgument,
           "smoothed scan: range_offset_m must be finite");
    ensure(T_map_scan.unit_complex().allFinite() && T_map_scan.translation().allFinite(),
           ErrorCode::kInvalidArgument, "smoothed scan: T_map_scan is not finite");

    rows_ = rows;
    stride_ = bins;
    image_ = scan.image.data();
    first_ = scan.first_bin;
    last_ = scan.last_bin;
    last_cell_ = std::max(first_, last_ - 1);
    max_range_ = static_cast<Scalar>(scan.max_range_m);
    inv_range_res_ = static_cast<Scalar>(1.0 / range_resolution_m);
    col_offset_ = static_cast<Scalar>(-range_offset_m / range_resolution_m - 0.5);
    col_max_ = std::min(Scalar(last_), max_range_ * inv_range_res_ + col_offset_);
    range_res_ = range_resolution_m;
    range_offset_ = range_offset_m;

    // Row arrays with row 0 repeated at index N: cell N-1 is the wrap cell (S3).
    ex_.resize(static_cast<std::size_t>(rows) + 1);
    ey_.resize(ex_.size());
    px_.resize(ex_.size());
    py_.resize(ex_.size());
    shift_.resize(ex_.size());
    bool finite = true;
    for (int n = 0; n <= rows; ++n) {
      const UndistortionRow<Scalar>& row = h.row(n == rows ? 0 : n);
      ex_[n] = row.direction[0];
      ey_[n] = row.direction[1];
      px_[n] = row.position[0];
      py_[n] = row.position[1];
      shift_[n] = row.direction.dot(row.position - row.offset) * inv_range_res_;  // in bins
      finite = finite && row.direction.allFinite() && row.offset.allFinite() && row.position.allFinite();
    }
    ensure(finite, ErrorCode::kNumerical, "smoothed scan: the undistortion rows are not finite");

    // Guess table: table_[k] = the last row whose unwrapped e_n angle is <= phi_0 + 2 pi k / K.
    const double two_pi = 2.0 * M_PI;
    table_.resize(kTableSize);
    phi0_ = std::atan2(static_cast<double>(ey_[0]), static_cast<double>(ex_[0]));
    double phi_prev = phi0_;
    int k = 0;
    for (int n = 1; n <= rows && k < kTableSize; ++n) {
      double phi = std::atan2(static_cast<double>(ey_[n]), static_cast<double>(ex_[n]));
      phi += two_pi * std::round((phi_prev - phi) / two_pi);  // continuous with the previous row
      if (n == rows) phi = phi0_ + two_pi;  // row 0 one revolution on
      phi_prev = phi;
      while (k < kTableSize && phi0_ + two_pi * k / kTableSize < phi) table_[k++] = n - 1;
    }
    for (; k < kTableSize; ++k) table_[k] = rows - 1;
    table_scale_ = kTableSize / two_pi;

    // q = R^T (p - t) with p = centre + (-(i - half) res, (j - half) res).
    cos_ = T_map_scan.unit_complex()[0];
    sin_ = T_map_scan.unit_complex()[1];
    tx_ = T_map_scan.translation()[0];
    ty_ = T_map_scan.translation()[1];
    dx0_ = centre_x - T_map_scan.translation()[0];
    dy0_ = centre_y - T_map_scan.translation()[1];
    res_ = res;
    half_ = half;
  }

  /// [m] scan-frame point q of window pixel (i, j), (S3).
  void scan_point(int i, int j, Scalar& qx, Scalar& qy) const {
    const Scalar dx = dx0_ - Scalar(i - half_) * res_;
    const Scalar dy = dy0_ + Scalar(j - half_) * res_;
    qx = cos_ * dx + sin_ * dy;
    qy = cos_ * dy - sin_ * dx;
  }

  /// The guess row of (S3) for scan-frame point q.
  int guess(Scalar qx, Scalar qy) const {
    double a = std::atan2(static_cast<double>(qy), static_cast<double>(qx)) - phi0_;
    a -= 2.0 * M_PI * std::floor(a / (2.0 * M_PI));
    int k = static_cast<int>(a * table_scale_);
    k = std::min(std::max(k, 0), kTableSize - 1);
    return table_[k];
  }

  /// I_cart at scan-frame point q, (S3)-(S4). n: in, the row cell to start the walk from
  /// (0 <= n < N); out, the cell found (unchanged on failure).
  Scalar value_at(Scalar qx, Scalar qy, int& n_io) const {
    const Scalar* ex = ex_.data();
    const Scalar* ey = ey_.data();
    const Scalar* ox = px_.data();
    const Scalar* oy = py_.data();
    auto cross = [&](int k) { return ex[k] * (qy - oy[k]) - ey[k] * (qx - ox[k]); };
    int n = n_io;
    Scalar c0 = cross(n);
    Scalar c1 = cross(n + 1);
    int steps = 0;
    while (!(c0 >= Scalar(0) && c1 < Scalar(0))) {
      if (++steps > rows_) return Scalar(0);  // no crossing (q at the sensor, or NaN)
      if (c0 < Scalar(0)) {
        n = n == 0 ? rows_ - 1 : n - 1;
        c1 = c0;  // index N repeats row 0
        c0 = cross(n);
      } else {
        n = n + 1 == rows_ ? 0 : n + 1;
        c0 = c1;
        c1 = cross(n + 1);
      }
    }
    n_io = n;
    // (S3) c(f) = c0 + b f + kq f^2 with kq = -(de x do), c(1) = c1.
    const Scalar dex = ex[n + 1] - ex[n], dey = ey[n + 1] - ey[n];
    const Scalar dox = ox[n + 1] - ox[n], doy = oy[n + 1] - oy[n];
    const Scalar kq = -(dex * doy - dey * dox);
    const Scalar b = c1 - c0 - kq;
    const Scalar disc = b * b - Scalar(4) * kq * c0;
    const Scalar denom = -b + std::sqrt(std::max(disc, Scalar(0)));
    Scalar f = denom > Scalar(0) ? Scalar(2) * c0 / denom : c0 / (c0 - c1);
    f = std::min(std::max(f, Scalar(0)), Scalar(1));
    const Scalar exf = ex[n] + f * dex, eyf = ey[n] + f * dey;
    const Scalar wx = qx - (ox[n] + f * dox), wy = qy - (oy[n] + f * doy);
    const Scalar r = (exf * wx + eyf * wy) / (exf * exf + eyf * eyf);
    // (S4), each row at its own measured range r + s_k, col_k = col + s_k / range_resolution
    const Scalar col = r * inv_range_res_ + col_offset_;
    const Scalar* row0 = image_ + static_cast<std::ptrdiff_t>(n) * stride_;
    const Scalar* row1 = image_ + static_cast<std::ptrdiff_t>(n + 1 == rows_ ? 0 : n + 1) * stride_;
    return (Scalar(1) - f) * row_value(row0, col + shift_[n]) + f * row_value(row1, col + shift_[n + 1]);
  }

  /// [m] the farthest range converted (the scan's max_range_m).
  Scalar max_range() const { return max_range_; }

  /// (S4) along one row: the row read at fractional bin col, 0 outside the window (and beyond
  /// max_range_m).
  Scalar row_value(const Scalar* row, Scalar col) const {
    if (!(col >= Scalar(first_) && col <= col_max_)) return Scalar(0);
    int m0 = static_cast<int>(col);
    if (m0 > last_cell_) m0 = last_cell_;
    const int m1 = m0 < last_ ? m0 + 1 : m0;
    const Scalar g = col - Scalar(m0);
    return (Scalar(1) - g) * row[m0] + g * row[m1];
  }

  /// I_cart at window pixel (i, j) without any skipping, walking from the table's guess: the
  /// reference the skipping insert must reproduce exactly.
  Scalar value(int i, int j) const {
    Scalar qx, qy;
    scan_point(i, j, qx, qy);
    int n = guess(qx, qy);
    return value_at(qx, qy, n);
  }

  int rows() const { return rows_; }
  int first_bin() const { return first_; }
  int last_bin() const { return last_; }
  const Scalar* image() const { return image_; }
  int stride() const { return stride_; }
  /// [m] range of (fractional) bin m.
  Scalar range_of_bin(double m) const {
    return static_cast<Scalar>((m + 0.5) * range_res_ + range_offset_);
  }
  Scalar ex(int n) const { return ex_[n]; }
  Scalar ey(int n) const { return ey_[n]; }
  /// [m] p_n, the azimuth's position (S3).
  Scalar px(int n) const { return px_[n]; }
  Scalar py(int n) const { return py_[n]; }
  /// [m] s_n, the row's range-Doppler shift (S3).
  Scalar shift(int n) const { return shift_[n] / inv_range_res_; }
  Scalar pose_cos() const { return cos_; }
  Scalar pose_sin() const { return sin_; }
  Scalar pose_x() const { return tx_; }
  Scalar pose_y() const { return ty_; }

 private:
  int rows_ = 0;
  int stride_ = 0;
  const Scalar* image_ = nullptr;
  int first_ = 0, last_ = 0, last_cell_ = 0;
  Scalar max_range_ = 0, inv_range_res_ = 1, col_offset_ = 0, col_max_ = 0;
  double range_res_ = 1, range_offset_ = 0;
  std::vector<Scalar> ex_, ey_, px_, py_, shift_;
  std::vector<int> table_;
  double phi0_ = 0, table_scale_ = 1;
  Scalar cos_ = 1, sin_ = 0, tx_ = 0, ty_ = 0, dx0_ = 0, dy0_ = 0, res_ = 1;
  int half_ = 0;
};

}  // namespace detail

/// DRO's local map M and its sampled blur Mbar; see the header comment for (S1)-(S8).
template <typename Scalar>
class SmoothedScan {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;

  /// Validates `options` (Error(kInvalidArgument) naming the field) and allocates the window.
  explicit SmoothedScan(const SmoothedScanOptions& options = {}) : options_(options) {
    ensure(std::isfinite(options.resolution_m) && options.resolution_m > 0,
           ErrorCode::kInvalidArgument,
           "smoothed scan: resolution_m must be finite and > 0 (got " +
               std::to_string(options.resolution_m) + ")");
    ensure(std::isfinite(options.radius_m) && options.radius_m > 0, ErrorCode::kInvalidArgument,
           "smoothed scan: radius_m must be finite and > 0 (got " +
               std::to_string(options.radius_m) + ")");
    ensure(options.radius_m / options.resolution_m <= 10000.0, ErrorCode::kInvalidArgument,
           "smoothed scan: radius_m / resolution_m must be at most 10000 pixels (got " +
               std::to_string(options.radius_m / options.resolution_m) + ")");
    ensure(std::isfinite(options.beta_ema) && options.beta_ema > 0 && options.beta_ema <= 1,
           ErrorCode::kInvalidArgument,
           "smoothed scan: beta_ema must be in (0, 1] (got " + std::to_string(options.beta_ema) +
               ")");
    ensure(std::isfinite(options.recentre_distance_m) && options.recentre_distance_m >= 0 &&
               options.recentre_distance_m < options.radius_m,
           ErrorCode::kInvalidArgument,
           "smoothed scan: recentre_distance_m must be >= 0 and < radius_m (got " +
               std::to_string(options.recentre_distance_m) + ")");
    grid_ = CartesianGrid<Scalar>::from_radius(static_cast<Scalar>(options.radius_m),
                                               static_cast<Scalar>(options.resolution_m));
    half_ = grid_.half;
    size_ = 2 * half_ + 1;
    stride_ = size_ + 2;
    res_ = static_cast<Scalar>(options.resolution_m);
    inv_res_ = Scalar(1) / res_;
    const std::size_t n = static_cast<std::size_t>(stride_) * static_cast<std::size_t>(stride_);
    map_.assign(n, Scalar(0));
    blur_.assign(n, Scalar(0));
    seen_.assign(n, 0);
    tiles_ = (size_ + kTile - 1) / kTile;
    tile_mask_.assign(static_cast<std::size_t>(tiles_) * static_cast<std::size_t>(tiles_), 0);
    refresh_mask_.assign(tile_mask_.size(), 0);
    changed_tiles_.reserve(tile_mask_.size());
    row_buffer_.assign(static_cast<std::size_t>(stride_), Scalar(0));
    reset();
  }

  const SmoothedScanOptions& options() const { return options_; }
  /// True when nothing was inserted since construction or reset().
  bool empty() const { return inserted_ == 0; }
  /// Scans inserted since construction or reset().
  int inserted() const { return inserted_; }

  /// Clears M and Mbar and forgets the window position.
  void reset() {
    if (content_.valid()) clear_box(content_);
    content_ = Box{};
    clear_seen();
    scale_ = Scalar(1);
    inserted_ = 0;
    centre_i_ = 0;
    centre_j_ = 0;
    update_centre();
  }

  /// Inserts preprocessed scan I (pixel (n, m) at h = r_m e_n + o_n, the rows of `h` evaluated at
  /// the scan's state; r_m = (m + 0.5) range_resolution_m + range_offset_m [m]) whose scan-start
  /// frame is at T_map_scan in the map frame: recentres the window if needed, converts I to the
  /// window (S3)-(S4), (S8), applies (S1) via (S2) and refreshes Mbar (S5) over the changed box.
  /// Throws Error for h.azimuths() != scan rows, a non-finite pose, a non-positive range
  /// resolution, or an empty or inconsistent scan; the map is unchanged then.
  void insert(const PreprocessedScan<Scalar>& scan, const Undistortion<Scalar>& h,
              const SE2<Scalar>& T_map_scan, double range_resolution_m, double range_offset_m) {
    // Validate everything before changing any state.
    context_.prepare(scan, h, T_map_scan, range_resolution_m, range_offset_m, centre_x_,
                     centre_y_, res_, half_);
    validate_image(scan);

    const Vector2 origin = T_map_scan.translation();
    if (empty()) {
      // The lattice: the multiple of res nearest the first origin.
      centre_i_ = -static_cast<long long>(std::llround(static_cast<double>(origin[0] / res_)));
      centre_j_ = static_cast<long long>(std::llround(static_cast<double>(origin[1] / res_)));
      update_centre();
    } else if ((origin - Vector2(centre_x_, centre_y_)).norm() >
               static_cast<Scalar>(options_.recentre_distance_m)) {
      recentre(origin);
    }
    context_.prepare(scan, h, T_map_scan, range_resolution_m, range_offset_m, centre_x_,
                     centre_y_, res_, half_);

    // (S2): the weight of I in U.
    const bool restart = empty() || options_.beta_ema >= 1.0;
    Scalar weight = Scalar(1);
    if (restart) {
      if (content_.valid()) clear_box(content_);
      content_ = Box{};
      clear_seen();
      scale_ = Scalar(1);
    } else {
      if (scale_ < Scalar(1e-12)) renormalise();
      scale_ *= static_cast<Scalar>(1.0 - options_.beta_ema);
      weight = static_cast<Scalar>(options_.beta_ema) / scale_;
    }

    mark_tiles();
    convert_tiles(weight, Scalar(1) / scale_);
    ++inserted_;
    content_ = content_.united(refresh_blur());
    // (S9)
    const Scalar reach = context_.max_range();
    mark_seen(origin, reach);
    mark_seen(T_map_scan * h.row(h.azimuths() - 1).offset, reach);
  }

  /// (S9) Whether an inserted scan covered map point p [m] (false outside the window).
  bool covered(const Vector2& p_map) const {
    const Scalar fi = Scalar(half_) - (p_map[0] - centre_x_) * inv_res_;
    const Scalar fj = Scalar(half_) + (p_map[1] - centre_y_) * inv_res_;
    const Scalar last = Scalar(size_ - 1);
    if (!(fi >= Scalar(-0.5) && fi < last + Scalar(0.5) && fj >= Scalar(-0.5) &&
          fj < last + Scalar(0.5)))
      return false;
    const int i = static_cast<int>(std::floor(fi + Scalar(0.5)));
    const int j = static_cast<int>(std::floor(fj + Scalar(0.5)));
    return seen_[index(i, j)] != 0;
  }

  /// (S6) Mbar at map point p [m], bilinear; gradient: its exact derivative d Mbar / d p [1/m].
  /// Outside the window: value 0, gradient 0, returns false.
  bool sample(const Vector2& p_map, Scalar& value, Vector2* gradient = nullptr) const {
    Scalar u, v;
    int i0, j0;
    if (!locate(p_map, u, v, i0, j0)) {
      value = Scalar(0);
      if (gradient) gradient->setZero();
      return false;
    }
    const Scalar* b = blur_.data() + index(i0, j0);
    const Scalar b00 = b[0], b01 = b[1], b10 = b[stride_], b11 = b[stride_ + 1];
    const Scalar a = b00 + v * (b01 - b00);
    const Scalar c = b10 + v * (b11 - b10);
    value = scale_ * (a + u * (c - a));
    if (gradient) {
      const Scalar d_u = c - a;
      const Scalar d_v = (Scalar(1) - u) * (b01 - b00) + u * (b11 - b10);
      (*gradient)[0] = -scale_ * inv_res_ * d_u;
      (*gradient)[1] = scale_ * inv_res_ * d_v;
    }
    return true;
  }

  /// (S7) value as sample(); gradient [1/m] the bilinear interpolation of the central-difference
  /// gradient images of Mbar; hessian [1/m^2] the derivative of that interpolant, symmetrised.
  /// Outside the window: zeros, returns false.
  bool sample_smooth(const Vector2& p_map, Scalar& value, Vector2& gradient,
                     Matrix2& hessian) const {
    Scalar u, v;
    int i0, j0;
    if (!locate(p_map, u, v, i0, j0)) {
      value = Scalar(0);
      gradient.setZero();
      hessian.setZero();
      return false;
    }
    const int w = stride_;
    const Scalar* b = blur_.data() + index(i0, j0);  // b[di * w + dj] = Mbar(i0 + di, j0 + dj)
    const Scalar b00 = b[0], b01 = b[1], b10 = b[w], b11 = b[w + 1];
    const Scalar a = b00 + v * (b01 - b00);
    const Scalar c = b10 + v * (b11 - b10);
    value = scale_ * (a + u * (c - a));
    // Central differences at the four corners (the one-pixel zero border makes -1 and +2 valid).
    const Scalar gi00 = Scalar(0.5) * (b[w] - b[-w]), gi01 = Scalar(0.5) * (b[w + 1] - b[1 - w]);
    const Scalar gi10 = Scalar(0.5) * (b[2 * w] - b[0]);
    const Scalar gi11 = Scalar(0.5) * (b[2 * w + 1] - b[1]);
    const Scalar gj00 = Scalar(0.5) * (b[1] - b[-1]), gj01 = Scalar(0.5) * (b[2] - b[0]);
    const Scalar gj10 = Scalar(0.5) * (b[w + 1] - b[w - 1]);
    const Scalar gj11 = Scalar(0.5) * (b[w + 2] - b[w]);
    const Scalar one_u = Scalar(1) - u, one_v = Scalar(1) - v;
    const Scalar gi = one_u * (one_v * gi00 + v * gi01) + u * (one_v * gi10 + v * gi11);
    const Scalar gj = one_u * (one_v * gj00 + v * gj01) + u * (one_v * gj10 + v * gj11);
    const Scalar gi_u = one_v * (gi10 - gi00) + v * (gi11 - gi01);
    const Scalar gi_v = one_u * (gi01 - gi00) + u * (gi11 - gi10);
    const Scalar gj_u = one_v * (gj10 - gj00) + v * (gj11 - gj01);
    const Scalar gj_v = one_u * (gj01 - gj00) + u * (gj11 - gj10);
    // x = -(i - c) res, y = (j - c) res: d/dx = -(1/res) d/di, d/dy = (1/res) d/dj.
    const Scalar k1 = scale_ * inv_res_;
    const Scalar k2 = k1 * inv_res_;
    gradient[0] = -k1 * gi;
    gradient[1] = k1 * gj;
    const Scalar off = Scalar(-0.5) * k2 * (gi_v + gj_u);
    hessian(0, 0) = k2 * gi_u;
    hessian(1, 1) = k2 * gj_v;
    hessian(0, 1) = off;
    hessian(1, 0) = off;
    return true;
  }

  /// M (not blurred) at true scale, bilinear, at map point p [m]; 0 outside the window.
  Scalar map_value(const Vector2& p_map) const {
    Scalar u, v;
    int i0, j0;
    if (!locate(p_map, u, v, i0, j0)) return Scalar(0);
    const Scalar* m = map_.data() + index(i0, j0);
    const Scalar a = m[0] + v * (m[1] - m[0]);
    const Scalar c = m[stride_] + v * (m[stride_ + 1] - m[stride_]);
    return scale_ * (a + u * (c - a));
  }

  /// M at true scale, bilinear exactly as map_value(), on a regular lattice of map points of any
  /// orientation: out(r, c) = M(origin + r step_r + c step_c) [m] for the size `out` already has
  /// (0 outside the window). The fractional window pixel of each point is computed in double,
  /// affine in (r, c), so the lattice costs no SE2 product per point and no rounding accumulates;
  /// it differs from map_value() at the same points only by the latter's float rounding of the
  /// point. The sampling of map/voxel_submap.hpp (V1). No allocation.
  void map_lattice(const Eigen::Vector2d& origin, const Eigen::Vector2d& step_r,
                   const Eigen::Vector2d& step_c, ImageX<Scalar>& out) const {
    // Window pixel of map point p: fi = half - (p_x - centre_x) / res, fj = half + (p_y - centre_y) / res.
    const double inv_res = 1.0 / static_cast<double>(res_);
    const double fi0 = half_ - (origin[0] - static_cast<double>(centre_x_)) * inv_res;
    const double fj0 = half_ + (origin[1] - static_cast<double>(centre_y_)) * inv_res;
    const double di_r = -step_r[0] * inv_res, dj_r = step_r[1] * inv_res;
    const double di_c = -step_c[0] * inv_res, dj_c = step_c[1] * inv_res;
    const double last = size_ - 1;
    for (Eigen::Index r = 0; r < out.rows(); ++r) {  // ImageX is row-major: c along memory
      const double fi_r = fi0 + static_cast<double>(r) * di_r, fj_r = fj0 + static_cast<double>(r) * dj_r;
      Scalar* o = out.row(r).data();
      for (Eigen::Index c = 0; c < out.cols(); ++c) {
        const double fi = fi_r + static_cast<double>(c) * di_c, fj = fj_r + static_cast<double>(c) * dj_c;
        if (!(fi >= 0 && fi <= last && fj >= 0 && fj <= last)) {
          o[c] = Scalar(0);
          continue;
        }
        const int i0 = std::min(static_cast<int>(fi), size_ - 2);
        const int j0 = std::min(static_cast<int>(fj), size_ - 2);
        const Scalar u = static_cast<Scalar>(fi - i0), v = static_cast<Scalar>(fj - j0);
        const Scalar* m = map_.data() + index(i0, j0);
        const Scalar a = m[0] + v * (m[1] - m[0]);
        const Scalar b = m[stride_] + v * (m[stride_ + 1] - m[stride_]);
        o[c] = scale_ * (a + u * (b - a));
      }
    }
  }

  /// M of the stored window at true scale; pixel (i, j) is at the map point
  /// window_centre() + window_grid().point(i, j).
  ImageX<Scalar> map_image() const { return copy_window(map_); }
  /// Mbar of the stored window at true scale, same pixels as map_image().
  ImageX<Scalar> blurred_image() const { return copy_window(blur_); }
  /// M at true scale over a square patch of (2 half + 1)^2 pixels aligned with the window's
  /// grid, each the mean of factor x factor window pixels (factor 2: the reduction of
  /// map/similarity.hpp (SIM2)), placed so that the centre of patch pixel (half, half) is the
  /// nearest such point to p_map; window pixels outside the window count as 0. *patch_centre:
  /// that centre [m] in the map frame (patch pixel (r, c) at patch_centre + (-(r - half),
  /// (c - half)) factor res). Throws Error(kInvalidArgument) for half < 0, factor < 1, a
  /// non-finite p_map.
  ImageX<Scalar> map_patch(const Vector2& p_map, int half, int factor, Vector2* patch_centre) const {
    ensure(half >= 0 && factor >= 1 && p_map.allFinite(), ErrorCode::kInvalidArgument,
           "map patch: half >= 0, factor >= 1 and a finite centre");
    const double offset = 0.5 * (factor - 1);  // window-index offset of a patch pixel's centre
    const double fi = half_ - (static_cast<double>(p_map[0]) - centre_x_) / options_.resolution_m;
    const double fj = half_ + (static_cast<double>(p_map[1]) - centre_y_) / options_.resolution_m;
    const long ci = std::lround(fi - offset), cj = std::lround(fj - offset);
    const long i0 = ci - static_cast<long>(factor) * half, j0 = cj - static_cast<long>(factor) * half;
    if (patch_centre)
      *patch_centre = Vector2(static_cast<Scalar>(centre_x_ - (ci + offset - half_) * options_.resolution_m),
                              static_cast<Scalar>(centre_y_ + (cj + offset - half_) * options_.resolution_m));
    const int n = 2 * half + 1;
    const Scalar w = scale_ / static_cast<Scalar>(factor * factor);
    // Patch row r: the sum of its factor window rows into `sum` (sum[j - j0], 0 outside the
    // window), then each pixel the sum of its factor consecutive entries.
    const long width = static_cast<long>(factor) * n;
    const long j_lo = std::max(0L, j0), j_hi = std::min(static_cast<long>(size_) - 1, j0 + width - 1);
    if (j_lo > j_hi) return ImageX<Scalar>::Zero(n, n);
    ImageX<Scalar> out(n, n);
    std::vector<Scalar> sum(static_cast<std::size_t>(width));
    for (int r = 0; r < n; ++r) {
      const long i_lo = std::max(0L, i0 + static_cast<long>(factor) * r);
      const long i_hi = std::min(static_cast<long>(size_) - 1, i0 + static_cast<long>(factor) * (r + 1) - 1);
      if (i_lo > i_hi) {
        out.row(r).setZero();
        continue;
      }
      std::fill(sum.begin(), sum.end(), Scalar(0));
      Scalar* s = sum.data() + (j_lo - j0);
      const long len = j_hi - j_lo + 1;
      for (long i = i_lo; i <= i_hi; ++i) {
        const Scalar* row = map_.data() + index(static_cast<int>(i), static_cast<int>(j_lo));
        for (long j = 0; j < len; ++j) s[j] += row[j];
      }
      for (int c = 0; c < n; ++c) {
        const Scalar* block = sum.data() + static_cast<std::ptrdiff_t>(factor) * c;
        Scalar v = block[0];
        for (int b = 1; b < factor; ++b) v += block[b];
        out(r, c) = w * v;
      }
    }
    return out;
  }
  /// [m] map-frame point of the window's centre pixel (half, half).
  Vector2 window_centre() const { return Vector2(centre_x_, centre_y_); }
  /// The window's grid (resolution, half).
  CartesianGrid<Scalar> window_grid() const { return grid_; }

 private:
  static constexpr int kTile = 4;   // (S8) tile side [px]
  static constexpr int kBlock = 8;  // (S8) polar block [bins]

  struct Box {  // inclusive pixel box; empty when i0 > i1
    int i0 = 0, i1 = -1, j0 = 0, j1 = -1;
    bool valid() const { return i0 <= i1 && j0 <= j1; }
    Box dilated(int d) const { return valid() ? Box{i0 - d, i1 + d, j0 - d, j1 + d} : *this; }
    Box clipped(int size) const {
      Box b{std::max(i0, 0), std::min(i1, size - 1), std::max(j0, 0), std::min(j1, size - 1)};
      return b.valid() ? b : Box{};
    }
    Box shifted(int di, int dj) const {
      return valid() ? Box{i0 - di, i1 - di, j0 - dj, j1 - dj} : *this;
    }
    Box united(const Box& o) const {
      if (!valid()) return o;
      if (!o.valid()) return *this;
      return Box{std::min(i0, o.i0), std::max(i1, o.i1), std::min(j0, o.j0), std::max(j1, o.j1)};
    }
  };

  std::size_t index(int i, int j) const {
    return static_cast<std::size_t>(i + 1) * static_cast<std::size_t>(stride_) +
           static_cast<std::size_t>(j + 1);
  }

  // Fractional pixel (u, v in [0, 1]) of the cell (i0, j0) holding p; false outside the window.
  bool locate(const Vector2& p, Scalar& u, Scalar& v, int& i0, int& j0) const {
    const Scalar fi = Scalar(half_) - (p[0] - centre_x_) * inv_res_;
    const Scalar fj = Scalar(half_) + (p[1] - centre_y_) * inv_res_;
    const Scalar last = Scalar(size_ - 1);
    if (!(fi >= Scalar(0) && fi <= last && fj >= Scalar(0) && fj <= last)) return false;
    i0 = std::min(static_cast<int>(fi), size_ - 2);
    j0 = std::min(static_cast<int>(fj), size_ - 2);
    u = fi - Scalar(i0);
    v = fj - Scalar(j0);
    return true;
  }

  void update_centre() {
    // Pixel (half, half) of the window with lattice indices (centre_i_, centre_j_): x = -i res.
    centre_x_ = static_cast<Scalar>(-static_cast<double>(centre_i_) * options_.resolution_m);
    centre_y_ = static_cast<Scalar>(static_cast<double>(centre_j_) * options_.resolution_m);
  }

  void validate_image(const PreprocessedScan<Scalar>& scan) const {
    const int width = scan.last_bin - scan.first_bin + 1;
    for (int n = 0; n < scan.azimuths(); ++n)
      ensure(scan.image.row(n).segment(scan.first_bin, width).allFinite(), ErrorCode::kNumerical,
             "smoothed scan: the preprocessed scan has NaN or Inf in row " + std::to_string(n));
  }

  ImageX<Scalar> copy_window(const std::vector<Scalar>& image) const {
    ImageX<Scalar> out(size_, size_);
    for (int i = 0; i < size_; ++i)
      for (int j = 0; j < size_; ++j) out(i, j) = scale_ * image[index(i, j)];
    return out;
  }

  // (S9): flags the pixels within `reach` of `centre` as seen.
  void mark_seen(const Vector2& centre, Scalar reach) {
    const Scalar ci = Scalar(half_) - (centre[0] - centre_x_) * inv_res_;
    const Scalar cj = Scalar(half_) + (centre[1] - centre_y_) * inv_res_;
    const Scalar rp = reach * inv_res_;
    const int i0 = std::max(0, static_cast<int>(std::ceil(ci - rp)));
    const int i1 = std::min(size_ - 1, static_cast<int>(std::floor(ci + rp)));
    for (int i = i0; i <= i1; ++i) {
      const Scalar di = Scalar(i) - ci;
      const Scalar w = std::sqrt(std::max(Scalar(0), rp * rp - di * di));
      const int j0 = std::max(0, static_cast<int>(std::ceil(cj - w)));
      const int j1 = std::min(size_ - 1, static_cast<int>(std::floor(cj + w)));
      if (j0 > j1) continue;
      std::fill_n(seen_.begin() + static_cast<std::ptrdiff_t>(index(i, j0)), j1 - j0 + 1,
                  std::uint8_t(1));
      seen_box_ = seen_box_.united(Box{i, i, j0, j1});
    }
  }

  void clear_seen() {
    if (!seen_box_.valid()) return;
    const std::size_t len = static_cast<std::size_t>(seen_box_.j1 - seen_box_.j0 + 1);
    for (int i = seen_box_.i0; i <= seen_box_.i1; ++i)
      std::fill_n(seen_.begin() + static_cast<std::ptrdiff_t>(index(i, seen_box_.j0)), len,
                  std::uint8_t(0));
    seen_box_ = Box{};
  }

  void clear_box(const Box& box) {
    const std::size_t len = static_cast<std::size_t>(box.j1 - box.j0 + 1);
    for (int i = box.i0; i <= box.i1; ++i) {
      std::fill_n(map_.begin() + static_cast<std::ptrdiff_t>(index(i, box.j0)), len, Scalar(0));
      std::fill_n(blur_.begin() + static_cast<std::ptrdiff_t>(index(i, box.j0)), len, Scalar(0));
    }
  }

  // (S2) M = s U: fold s into U and Ubar.
  void renormalise() {
    if (content_.valid()) {
      const Scalar tiny = Scalar(1e-30);
      for (int i = content_.i0; i <= content_.i1; ++i) {
        Scalar* m = map_.data() + index(i, content_.j0);
        Scalar* b = blur_.data() + index(i, content_.j0);
        for (int j = 0; j <= content_.j1 - content_.j0; ++j) {
          const Scalar mv = m[j] * scale_, bv = b[j] * scale_;
          m[j] = std::abs(mv) < tiny ? Scalar(0) : mv;
          b[j] = std::abs(bv) < tiny ? Scalar(0) : bv;
        }
      }
    }
    scale_ = Scalar(1);
  }

  // Moves the window by whole pixels so its centre is the lattice pixel nearest `origin`.
  void recentre(const Vector2& origin) {
    const long long new_i = -std::llround(static_cast<double>(origin[0] / res_));
    const long long new_j = std::llround(static_cast<double>(origin[1] / res_));
    const long long ddi = new_i - centre_i_;
    const long long ddj = new_j - centre_j_;
    if (ddi == 0 && ddj == 0) return;
    centre_i_ = new_i;
    centre_j_ = new_j;
    update_centre();
    shift_seen(static_cast<int>(std::clamp<long long>(ddi, -size_, size_)),
               static_cast<int>(std::clamp<long long>(ddj, -size_, size_)));
    if (!content_.valid()) return;
    if (std::llabs(ddi) >= size_ || std::llabs(ddj) >= size_) {
      clear_box(content_);
      content_ = Box{};
      return;
    }
    // New pixel (i, j) = old pixel (i + di, j + dj).
    const int di = static_cast<int>(ddi), dj = static_cast<int>(ddj);
    const Box old_box = content_;
    const Box new_box = old_box.shifted(di, dj).clipped(size_);
    if (new_box.valid()) {
      const std::size_t len = static_cast<std::size_t>(new_box.j1 - new_box.j0 + 1);
      auto move_row = [&](int i) {
        for (std::vector<Scalar>* image : {&map_, &blur_}) {
          Scalar* data = image->data();
          std::memmove(data + index(i, new_box.j0), data + index(i + di, new_box.j0 + dj),
                       len * sizeof(Scalar));
        }
      };
      // Rows read (i + di) are never ones already written.
      if (di >= 0) {
        for (int i = new_box.i0; i <= new_box.i1; ++i) move_row(i);
      } else {
        for (int i = new_box.i1; i >= new_box.i0; --i) move_row(i);
      }
    }
    // Zero what the old box held outside the new one.
    auto zero = [&](int i, int j0, int j1) {
      if (j0 > j1) return;
      const std::size_t len = static_cast<std::size_t>(j1 - j0 + 1);
      std::fill_n(map_.begin() + static_cast<std::ptrdiff_t>(index(i, j0)), len, Scalar(0));
      std::fill_n(blur_.begin() + static_cast<std::ptrdiff_t>(index(i, j0)), len, Scalar(0));
    };
    for (int i = old_box.i0; i <= old_box.i1; ++i) {
      if (new_box.valid() && i >= new_box.i0 && i <= new_box.i1) {
        zero(i, old_box.j0, std::min(old_box.j1, new_box.j0 - 1));
        zero(i, std::max(old_box.j0, new_box.j1 + 1), old_box.j1);
      } else {
        zero(i, old_box.j0, old_box.j1);
      }
    }
    content_ = new_box;
  }

  // The seen flags follow a recentring: new pixel (i, j) = old pixel (i + di, j + dj).
  void shift_seen(int di, int dj) {
    if (!seen_box_.valid()) return;
    const Box old_box = seen_box_;
    const Box new_box = old_box.shifted(di, dj).clipped(size_);
    std::vector<std::uint8_t>& f = seen_;
    if (new_box.valid()) {
      const std::size_t len = static_cast<std::size_t>(new_box.j1 - new_box.j0 + 1);
      auto move_row = [&](int i) {
        std::memmove(f.data() + index(i, new_box.j0), f.data() + index(i + di, new_box.j0 + dj), len);
      };
      if (di >= 0) {
        for (int i = new_box.i0; i <= new_box.i1; ++i) move_row(i);
      } else {
        for (int i = new_box.i1; i >= new_box.i0; --i) move_row(i);
      }
    }
    auto zero = [&](int i, int j0, int j1) {
      if (j0 <= j1) std::fill_n(f.begin() + static_cast<std::ptrdiff_t>(index(i, j0)), j1 - j0 + 1, 0);
    };
    for (int i = old_box.i0; i <= old_box.i1; ++i) {
      if (new_box.valid() && i >= new_box.i0 && i <= new_box.i1) {
        zero(i, old_box.j0, std::min(old_box.j1, new_box.j0 - 1));
        zero(i, std::max(old_box.j0, new_box.j1 + 1), old_box.j1);
      } else {
        zero(i, old_box.j0, old_box.j1);
      }
    }
    seen_box_ = new_box;
  }

  // (S8): flags the tiles that the bounding box of an occupied (row cell, bin block) touches.
  void mark_tiles() {
    const detail::ScanToWindow<Scalar>& ctx = context_;
    const int rows = ctx.rows();
    const int first = ctx.first_bin(), last = ctx.last_bin();
    const int blocks = (last - first) / kBlock + 1;  // block b: cells with m0 in [first + 16b, ..)
    // Block b reads bins [first + 16 b, min(first + 16 (b + 1), last)].
    row_flags_.assign(static_cast<std::size_t>(rows) * static_cast<std::size_t>(blocks), 0);
    for (int n = 0; n < rows; ++n) {
      const Scalar* row = ctx.image() + static_cast<std::ptrdiff_t>(n) * ctx.stride();
      std::uint8_t* flags = row_flags_.data() + static_cast<std::size_t>(n) * blocks;
      for (int m = first; m <= last; ++m) {
        if (row[m] == Scalar(0)) continue;
        const int rel = m - first;
        const int b = rel / kBlock;
        if (b < blocks) flags[b] = 1;
        if (rel % kBlock == 0 && b > 0) flags[b - 1] = 1;
      }
    }
    tile_box_ = Box{};
    const Scalar c = ctx.pose_cos(), s = ctx.pose_sin();
    const Scalar tx = ctx.pose_x(), ty = ctx.pose_y();
    const Scalar margin = Scalar(0.05);  // [px] against rounding
    for (int n = 0; n < rows; ++n) {
      const std::uint8_t* f0 = row_flags_.data() + static_cast<std::size_t>(n) * blocks;
      const std::uint8_t* f1 =
          row_flags_.data() + static_cast<std::size_t>(n + 1 == rows ? 0 : n + 1) * blocks;
      for (int b = 0; b < blocks; ++b) {
        if (!(f0[b] | f1[b])) continue;
        const Scalar s_hi = std::max(ctx.shift(n), ctx.shift(n + 1));
        const Scalar s_lo = std::min(ctx.shift(n), ctx.shift(n + 1));
        const Scalar ra = ctx.range_of_bin(first + kBlock * b) - s_hi;
        const Scalar rb = ctx.range_of_bin(std::min(first + kBlock * (b + 1), last)) - s_lo;
        Scalar imin = std::numeric_limits<Scalar>::max(), imax = -imin;
        Scalar jmin = imin, jmax = -imin;
        for (int k = 0; k < 4; ++k) {
          const int row = n + (k >> 1);
          const Scalar r = (k & 1) ? rb : ra;
          const Scalar qx = r * ctx.ex(row) + ctx.px(row);
          const Scalar qy = r * ctx.ey(row) + ctx.py(row);
          const Scalar px = c * qx - s * qy + tx;
          const Scalar py = s * qx + c * qy + ty;
          const Scalar fi = Scalar(half_) - (px - centre_x_) * inv_res_;
          const Scalar fj = Scalar(half_) + (py - centre_y_) * inv_res_;
          imin = std::min(imin, fi);
          imax = std::max(imax, fi);
          jmin = std::min(jmin, fj);
          jmax = std::max(jmax, fj);
        }
        const Scalar lim = Scalar(size_);
        if (!(imax >= -margin && jmax >= -margin && imin <= lim && jmin <= lim)) continue;
        const int i0 = std::max(0, static_cast<int>(std::ceil(imin - margin)));
        const int i1 = std::min(size_ - 1, static_cast<int>(std::floor(imax + margin)));
        const int j0 = std::max(0, static_cast<int>(std::ceil(jmin - margin)));
        const int j1 = std::min(size_ - 1, static_cast<int>(std::floor(jmax + margin)));
        if (i0 > i1 || j0 > j1) continue;
        const Box t{i0 / kTile, i1 / kTile, j0 / kTile, j1 / kTile};
        for (int ti = t.i0; ti <= t.i1; ++ti)
          std::fill_n(tile_mask_.begin() + static_cast<std::ptrdiff_t>(ti) * tiles_ + t.j0,
                      t.j1 - t.j0 + 1, std::uint8_t(1));
        tile_box_ = tile_box_.united(t);
      }
    }
  }

  // (S3), (S4) on the marked tiles, U += weight I_cart (S2); lists the tiles that changed.
  // (S2) with weight `weight`; with fill_unseen, pixels not seen yet take `fresh` I instead
  // ((S1'): fresh = 1 / s).
  void convert_tiles(Scalar weight, Scalar fresh) {
    const bool fill = options_.fill_unseen;
    changed_tiles_.clear();
    if (!tile_box_.valid()) return;
    const detail::ScanToWindow<Scalar>& ctx = context_;
    for (int ti = tile_box_.i0; ti <= tile_box_.i1; ++ti) {
      int previous_tj = -2, previous_start = 0;
      for (int tj = tile_box_.j0; tj <= tile_box_.j1; ++tj) {
        std::uint8_t& mark = tile_mask_[static_cast<std::size_t>(ti) * tiles_ + tj];
        if (!mark) continue;
        mark = 0;
        const int i_begin = ti * kTile, i_end = std::min(size_, i_begin + kTile);
        const int j_begin = tj * kTile, j_end = std::min(size_, j_begin + kTile);
        Scalar qx, qy;
        // The walk of (S3) starts from the left neighbour tile's cell, else from the table.
        int row_start = previous_start;
        if (tj != previous_tj + 1) {
          ctx.scan_point(i_begin, j_begin, qx, qy);
          row_start = ctx.guess(qx, qy);
        }
        previous_tj = tj;
        bool first_row = true;
        bool any = false;
        for (int i = i_begin; i < i_end; ++i) {
          int n = row_start;
          Scalar* u = map_.data() + index(i, 0);
          const std::uint8_t* seen = seen_.data() + index(i, 0);
          for (int j = j_begin; j < j_end; ++j) {
            ctx.scan_point(i, j, qx, qy);
            const Scalar value = ctx.value_at(qx, qy, n);
            if (j == j_begin) {
              row_start = n;
              if (first_row) previous_start = n;
              first_row = false;
            }
            if (seen[j] || !fill) {
              u[j] += weight * value;  // (S2); adding 0 leaves U as it was
              any = any || value != Scalar(0);
            } else {
              any = any || value != Scalar(0) || u[j] != Scalar(0);
              u[j] = fresh * value;  // (S1')
            }
          }
        }
        if (any) changed_tiles_.push_back(ti * tiles_ + tj);
      }
    }
  }

  // (S5) Ubar = kappa (G * U) on the changed tiles and their neighbours,
  // kappa = max U / max (G * U) over them. Returns the refreshed pixel box (empty: no change).
  Box refresh_blur() {
    if (changed_tiles_.empty()) return Box{};
    Box tb;
    for (const int id : changed_tiles_) {
      const int ti = id / tiles_, tj = id % tiles_;
      const Box t = Box{ti - 1, ti + 1, tj - 1, tj + 1}.clipped(tiles_);
      for (int a = t.i0; a <= t.i1; ++a)
        std::fill_n(refresh_mask_.begin() + static_cast<std::ptrdiff_t>(a) * tiles_ + t.j0,
                    t.j1 - t.j0 + 1, std::uint8_t(1));
      tb = tb.united(t);
    }
    const int w = stride_;
    Scalar max_m = Scalar(0), max_b = Scalar(0);
    Scalar* vsum = row_buffer_.data() + 1;  // vsum[j], j in [-1, size]
    // Calls f(i, j0, j1) on every pixel row span of refreshed tiles.
    auto for_spans = [&](auto&& f) {
      for (int ti = tb.i0; ti <= tb.i1; ++ti) {
        const std::uint8_t* mask = refresh_mask_.data() + static_cast<std::size_t>(ti) * tiles_;
        for (int tj = tb.j0; tj <= tb.j1;) {
          if (!mask[tj]) {
            ++tj;
            continue;
          }
          int tk = tj;
          while (tk + 1 <= tb.j1 && mask[tk + 1]) ++tk;
          const int j0 = tj * kTile, j1 = std::min(size_, (tk + 1) * kTile) - 1;
          const int i_end = std::min(size_, (ti + 1) * kTile);
          for (int i = ti * kTile; i < i_end; ++i) f(i, j0, j1);
          tj = tk + 1;
        }
      }
    };
    for_spans([&](int i, int j0, int j1) {
      const Scalar* m = map_.data() + index(i, 0);
      for (int j = j0 - 1; j <= j1 + 1; ++j) vsum[j] = m[j - w] + Scalar(2) * m[j] + m[j + w];
      Scalar* b = blur_.data() + index(i, 0);
      for (int j = j0; j <= j1; ++j) {
        const Scalar g = (vsum[j - 1] + Scalar(2) * vsum[j] + vsum[j + 1]) * Scalar(0.0625);
        b[j] = g;
        max_b = std::max(max_b, g);
        max_m = std::max(max_m, m[j]);
      }
    });
    if (max_b > Scalar(0)) {  // else all zero: Ubar is already G * U = 0
      const Scalar kappa = max_m / max_b;
      for_spans([&](int i, int j0, int j1) {
        Scalar* b = blur_.data() + index(i, 0);
        for (int j = j0; j <= j1; ++j) b[j] *= kappa;
      });
    }
    for (int ti = tb.i0; ti <= tb.i1; ++ti)
      std::fill_n(refresh_mask_.begin() + static_cast<std::ptrdiff_t>(ti) * tiles_ + tb.j0,
                  tb.j1 - tb.j0 + 1, std::uint8_t(0));
    return Box{tb.i0 * kTile, (tb.i1 + 1) * kTile - 1, tb.j0 * kTile, (tb.j1 + 1) * kTile - 1}
        .clipped(size_);
  }

  SmoothedScanOptions options_;
  CartesianGrid<Scalar> grid_;
  int half_ = 0, size_ = 0, stride_ = 0, tiles_ = 0;
  Scalar res_ = 1, inv_res_ = 1;
  std::vector<Scalar> map_;   // U of (S2), padded by one zero pixel
  std::vector<Scalar> blur_;  // Ubar of (S2), padded by one zero pixel
  std::vector<std::uint8_t> seen_;  // (S9) pixels an inserted scan covered, same layout
  Box seen_box_;                     // where seen_ may be non-zero
  Scalar scale_ = 1;          // s of (S2)
  int inserted_ = 0;
  long long centre_i_ = 0, centre_j_ = 0;  // lattice indices of the window centre
  Scalar centre_x_ = 0, centre_y_ = 0;     // [m]
  Box content_;   // where U or Ubar may be non-zero
  Box tile_box_;  // marked tiles of the current insert
  detail::ScanToWindow<Scalar> context_;
  std::vector<std::uint8_t> row_flags_;
  std::vector<std::uint8_t> tile_mask_;     // (S8) tiles to convert
  std::vector<std::uint8_t> refresh_mask_;  // (S5) tiles to refresh
  std::vector<int> changed_tiles_;          // tiles whose U changed in this insert
  std::vector<Scalar> row_buffer_;
};

using SmoothedScanf = SmoothedScan<float>;
using SmoothedScand = SmoothedScan<double>;

}  // namespace drtr
