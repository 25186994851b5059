// drtr/odometry/gyro_preintegration.hpp: the intra-scan rotation and position integrals of DRO's
// motion model (ALGORITHMS.md section 2), from gyroscope samples, and the relative pose between two
// times (one scan start to the next) for the models with and without a gyro.
//
// The gyro signal is the piecewise-linear interpolation of its finite samples, bias removed:
//   (G1) w(t) = w_k + (w_{k+1} - w_k) (t - t_k) / (t_{k+1} - t_k) - b     for t_k <= t <= t_{k+1},
// held flat at the first / last sample outside them (flat extrapolation, always reported).
// Integrals are exact over (G1): each sample interval is a trapezoid, and a partial interval ends
// at the linearly interpolated rate:
//   (G2) theta(t_a, t) = integral_{t_a}^{t} w(s) ds,      theta_n = theta(t_1, t_n)        [rad]
// A_n integrates the rotation of the azimuth frame over the scan, with the trapezoid rule on the
// azimuth times (reference behaviour of section 2):
//   (G3) A_n = integral_{t_1}^{t_n} R(theta(tau)) dtau
//            ~ A_{n-1} + (tau_n - tau_{n-1}) / 2 (R(theta_{n-1}) + R(theta_n)),   A_1 = 0     [s]
// so that a body velocity v [m/s], constant in the (rotating) radar frame, moves the radar by
// p_n = A_n v [m] in the scan-start frame. Between two arbitrary times (the relative pose of one
// scan start to the next) the same integral is taken with Simpson's rule on pieces that split at
// every sample and are at most Options::quadrature_step_us long (theta is quadratic inside a
// sample interval, so the rule's error is O(step^4 |w|^4)):
//   (G4) T_a_b = (R(theta(t_a, t_b)), A_ab v),  A_ab = integral_{t_a}^{t_b} R(theta(t_a, tau)) dtau
// Without a gyro the yaw rate w is a state and the velocity v is constant in the scan-start frame:
//   (G5) T_a_b = (R(w (t_b - t_a)), v (t_b - t_a)),
// or (free) with v a body velocity constant in the rotating radar frame, the arc
//   (G6) T_a_b = exp((v, w) (t_b - t_a)).
//
// Frames and signs (section 0): the yaw rate is about the radar z axis (down), positive turning
// right, so R(theta) = [cos -sin; sin cos] in the radar's (x forward, y right) coordinates is the
// SE2 rotation of angle theta; T_a_b maps coordinates in the radar frame at t_b to the frame at
// t_a.
// Times are int64 microseconds at the interface and seconds (double) inside. The integrals are
// computed in double whatever Scalar is, and only the results are cast to Scalar.
//
// Bad input. Sample or azimuth times that do not strictly increase throw Error(kInconsistent); a
// non-finite bias or an empty time list throws Error(kInvalidArgument). Everything else is a
// property of the data that the odometry must flag rather than hide, so it is reported in a
// GyroCoverage (never thrown): non-finite samples are skipped (and counted), an interval that the
// samples do not reach is extrapolated flat (and its length reported), and a span longer than
// Options::max_gap_us without a sample makes the status kGap: a frame with that status must be
// flagged, its rotation is a guess. ensure_usable() turns an unusable coverage into an Error for
// callers that prefer exceptions.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/gyro_sample.hpp"
#include "drtr/core/se2.hpp"

namespace drtr {

struct GyroPreintegrationOptions {
  /// [us] longest span of the integration interval allowed without a finite sample: between two
  /// consecutive samples, or between an end of the interval and the nearest sample when the
  /// samples do not reach it. Longer spans make the status kGap. Default 25000 (25 ms: five
  /// missing samples at 200 Hz, Boreas-RT's DMU rate; two at the 100 Hz Applanix rate).
  std::int64_t max_gap_us = 25000;
  /// [us] longest Simpson piece of the relative-pose integral (G4). Default 1000 (1 ms): the
  /// rule's relative error is then below 1e-12 at 1 rad/s.
  std::int64_t quadrature_step_us = 1000;
};

/// How well the gyro samples support an integration interval, from best to worst.
enum class GyroStatus {
  kOk,         ///< finite samples bracket the interval, none skipped, no span beyond max_gap_us
  kPatched,    ///< usable, but non-finite samples were skipped or an end was extrapolated flat,
               ///< each unsupported span at most max_gap_us long
  kGap,        ///< some span longer than max_gap_us has no sample: flag the frame
  kNoSamples,  ///< no finite sample at all: the rate is taken as 0 - bias; flag the frame
};

inline const char* to_string(GyroStatus status) {
  switch (status) {
    case GyroStatus::kOk: return "ok";
    case GyroStatus::kPatched: return "patched";
    case GyroStatus::kGap: return "gap";
    case GyroStatus::kNoSamples: return "no samples";
  }
  return "unknown";
}

/// What the samples said about one integration interval [begin_us, end_us].
struct GyroCoverage {
  GyroStatus status = GyroStatus::kNoSamples;
  std::int64_t begin_us = 0;  ///< [us] start of the interval
  std::int64_t end_us = 0;    ///< [us] end of the interval
  int samples = 0;            ///< finite samples used (those inside plus the two bracketing ones)
  int non_finite_skipped = 0; ///< NaN/Inf samples skipped between the bracketing samples
  /// [us] time from begin_us to the first finite sample when that sample comes after begin_us
  /// (the rate is held flat before it); 0 otherwise. The whole interval when there is none.
  std::int64_t extrapolated_before_us = 0;
  /// [us] time from the last finite sample to end_us when that sample comes before end_us (the
  /// rate is held flat after it); 0 otherwise.
  std::int64_t extrapolated_after_us = 0;
  /// [us] longest spacing between consecutive finite samples that overlaps the interval.
  std::int64_t longest_gap_us = 0;

  /// True unless the status is kGap or kNoSamples.
  bool usable() const { return status == GyroStatus::kOk || status == GyroStatus::kPatched; }

  /// One sentence for a log or a report.
  std::string message() const {
    std::string m = std::string("gyro over [") + std::to_string(begin_us) + ", " +
                    std::to_string(end_us) + "] us: " + to_string(status) + " (" +
                    std::to_string(samples) + " samples";
    if (non_finite_skipped > 0)
      m += ", " + std::to_string(non_finite_skipped) + " non-finite skipped";
    if (extrapolated_before_us > 0)
      m += ", first " + std::to_string(extrapolated_before_us) + " us extrapolated";
    if (extrapolated_after_us > 0)
      m += ", last " + std::to_string(extrapolated_after_us) + " us extrapolated";
    m += ", longest gap " + std::to_string(longest_gap_us) + " us)";
    return m;
  }
};

/// Throws Error(kMissing) with coverage.message() unless the coverage is usable.
inline void ensure_usable(const GyroCoverage& coverage, const std::string& what = "gyro") {
  ensure(coverage.usable(), ErrorCode::kMissing, what + ": " + coverage.message());
}

/// The bias-corrected yaw rate (G1) over one interval [begin_us, end_us], as knots of a
/// piecewise-linear function, with its exact integral (G2) and the rotation integral of (G4).
/// Built once per interval (it allocates); the queries do not allocate.
class GyroSignal {
 public:
  /// `samples`: gyro samples in strictly increasing time (checked over the samples the interval
  /// uses), any span of time (the whole recording is fine: the interval is found by binary
  /// search). `bias`: [rad/s] subtracted from every sample. Interval [begin_us, end_us] [us],
  /// begin_us <= end_us.
  GyroSignal(const std::vector<GyroSample>& samples, double bias, std::int64_t begin_us,
             std::int64_t end_us, const GyroPreintegrationOptions& options = {})
      : options_(options) {
    ensure(std::isfinite(bias), ErrorCode::kInvalidArgument,
           "gyro preintegration: the bias must be finite");
    ensure(begin_us <= end_us, ErrorCode::kInconsistent,
           "gyro preintegration: the interval [" + std::to_string(begin_us) + ", " +
               std::to_string(end_us) + "] us ends before it begins");
    ensure(options.max_gap_us > 0 && options.quadrature_step_us > 0,
           ErrorCode::kInvalidArgument,
           "gyro preintegration: max_gap_us and quadrature_step_us must be positive");
    build(samples, bias, begin_us, end_us);
  }

  std::int64_t begin_us() const { return t_.front(); }
  std::int64_t end_us() const { return t_.back(); }
  const GyroCoverage& coverage() const { return coverage_; }
  const GyroPreintegrationOptions& options() const { return options_; }

  /// [rad/s] (G1) at time t [us]; flat outside [begin_us, end_us].
  double rate(std::int64_t t) const {
    const std::size_t k = knot_before(t);
    if (t <= t_.front()) return w_.front();
    if (t >= t_.back()) return w_.back();
    return rate_in(k, seconds(t - t_[k]));
  }

  /// [rad] (G2): the integral of (G1) from begin_us to t [us]; t outside the interval continues
  /// at the end rates (flat).
  double angle(std::int64_t t) const {
    if (t <= t_.front()) return -seconds(t_.front() - t) * w_.front();
    if (t >= t_.back()) return integral_.back() + seconds(t - t_.back()) * w_.back();
    const std::size_t k = knot_before(t);
    return angle_in(k, seconds(t - t_[k]));
  }

  /// [s] integral over [t_a, t_b] of R(angle(tau) - angle(t_a)) dtau, (G4), by Simpson's rule
  /// on pieces split at every knot and at most options().quadrature_step_us long.
  /// Precondition (Error(kInvalidArgument) otherwise): begin_us <= t_a <= t_b <= end_us.
  Eigen::Matrix2d rotation_integral(std::int64_t t_a, std::int64_t t_b) const {
    ensure(t_.front() <= t_a && t_a <= t_b && t_b <= t_.back(), ErrorCode::kInvalidArgument,
           "gyro preintegration: rotation integral over [" + std::to_string(t_a) + ", " +
               std::to_string(t_b) + "] us leaves the signal's interval [" +
               std::to_string(t_.front()) + ", " + std::to_string(t_.back()) + "] us");
    const double theta_a = angle(t_a);
    // Simpson: integral of (cos, sin)(phi) over a piece of length h is h/6 (f0 + 4 f_mid + f1);
    // R(phi) is determined by (cos phi, sin phi).
    double c_sum = 0, s_sum = 0;
    const double max_step = seconds(options_.quadrature_step_us);
    for (std::size_t k = knot_before(t_a); k + 1 < t_.size() && t_[k] < t_b; ++k) {
      const std::int64_t lo = std::max(t_[k], t_a);
      const std::int64_t hi = std::min(t_[k + 1], t_b);
      if (hi <= lo) continue;
      const double x0 = seconds(lo - t_[k]);
      const double length = seconds(hi - lo);
      const int pieces = std::max(1, static_cast<int>(std::ceil(length / max_step)));
      const double h = length / pieces;
      double phi0 = angle_in(k, x0) - theta_a;
      for (int i = 0; i < pieces; ++i) {
        const double x = x0 + i * h;
        const double phi_mid = angle_in(k, x + h / 2) - theta_a;
        const double phi1 = angle_in(k, x + h) - theta_a;
        c_sum += h / 6 * (std::cos(phi0) + 4 * std::cos(phi_mid) + std::cos(phi1));
        s_sum += h / 6 * (std::sin(phi0) + 4 * std::sin(phi_mid) + std::sin(phi1));
        phi0 = phi1;
      }
    }
    Eigen::Matrix2d a;
    a << c_sum, -s_sum, s_sum, c_sum;
    return a;
  }

 private:
  static double seconds(std::int64_t us) { return static_cast<double>(us) * 1e-6; }

  // Index k of the knot interval [t_k, t_{k+1}] holding t, clamped to the first / last interval.
  std::size_t knot_before(std::int64_t t) const {
    if (t_.size() < 2) return 0;
    const auto it = std::upper_bound(t_.begin(), t_.end(), t);
    const std::size_t k = it == t_.begin() ? 0 : static_cast<std::size_t>(it - t_.begin()) - 1;
    return std::min(k, t_.size() - 2);
  }

  // (G1) at x [s] after knot k (inside its interval).
  double rate_in(std::size_t k, double x) const {
    if (k + 1 >= t_.size()) return w_[k];
    const double length = seconds(t_[k + 1] - t_[k]);
    return w_[k] + (w_[k + 1] - w_[k]) * (x / length);
  }

  // (G2) from begin_us to x [s] after knot k: the cumulative trapezoids to knot k plus the
  // partial trapezoid that ends at the interpolated rate, exact for the linear piece.
  double angle_in(std::size_t k, double x) const {
    return integral_[k] + x * (w_[k] + rate_in(k, x)) / 2;
  }

  void build(const std::vector<GyroSample>& samples, double bias, std::int64_t begin_us,
             std::int64_t end_us) {
    GyroCoverage& c = coverage_;
    c.begin_us = begin_us;
    c.end_us = end_us;
    const std::size_t count = samples.size();
    auto finite = [&](std::size_t i) { return std::isfinite(samples[i].yaw_rate); };
    auto check_order = [&](std::size_t i) {  // samples[i - 1] before samples[i]
      if (samples[i].time_us <= samples[i - 1].time_us)
        throw Error(ErrorCode::kInconsistent,
                    "gyro preintegration: sample times do not increase at sample " +
                        std::to_string(i) + " (" + std::to_string(samples[i - 1].time_us) +
                        " us then " + std::to_string(samples[i].time_us) + " us)");
    };

    // lo: the last finite sample at or before begin_us (count if none); the samples walked over
    // on the way are checked for order and, when non-finite, counted.
    const auto first_after = std::upper_bound(
        samples.begin(), samples.end(), begin_us,
        [](std::int64_t t, const GyroSample& s) { return t < s.time_us; });
    std::size_t start = static_cast<std::size_t>(first_after - samples.begin());
    std::size_t lo = count;
    int skipped_before = 0;
    for (std::size_t i = start; i-- > 0;) {
      if (i + 1 < count) check_order(i + 1);
      if (finite(i)) {
        lo = i;
        break;
      }
      ++skipped_before;
    }
    // Forward from the bracket (or from the first sample after begin_us) to the first finite
    // sample at or after end_us.
    std::vector<std::int64_t> st;  // finite sample times, lo .. hi
    std::vector<double> sw;
    std::size_t first = lo == count ? start : lo;
    if (lo == count) skipped_before = 0;  // nothing brackets: those were before every sample
    int skipped = skipped_before;
    bool reached_end = false;
    for (std::size_t i = first; i < count; ++i) {
      if (i > first) check_order(i);
      if (!finite(i)) {
        ++skipped;
        continue;
      }
      st.push_back(samples[i].time_us);
      sw.push_back(samples[i].yaw_rate - bias);
      if (samples[i].time_us >= end_us) {
        reached_end = true;
        break;
      }
    }
    if (!reached_end) {
      // Non-finite samples after the last finite one are not between bracketing samples.
      for (std::size_t i = count; i-- > first && !finite(i);) --skipped;
    }
    c.non_finite_skipped = skipped;
    c.samples = static_cast<int>(st.size());

    t_.clear();
    w_.clear();
    if (st.empty()) {
      // No finite sample: a rate of 0 - bias, flat. The status says it is a guess.
      t_.push_back(begin_us);
      w_.push_back(-bias);
      if (end_us > begin_us) {
        t_.push_back(end_us);
        w_.push_back(-bias);
      }
      c.status = GyroStatus::kNoSamples;
      c.extrapolated_before_us = end_us - begin_us;
      c.longest_gap_us = end_us - begin_us;
      finish_integral();
      return;
    }

    // Distances to the nearest sample, not clipped to the interval: a lone sample far away
    // supports nothing, however short the interval.
    c.extrapolated_before_us = st.front() > begin_us ? st.front() - begin_us : 0;
    c.extrapolated_after_us = st.back() < end_us ? end_us - st.back() : 0;
    for (std::size_t i = 1; i < st.size(); ++i)
      c.longest_gap_us = std::max(c.longest_gap_us, st[i] - st[i - 1]);

    // Knots: begin_us, the finite samples strictly inside, end_us; the end rates by (G1).
    auto interpolate = [&](std::int64_t t) {
      if (t <= st.front()) return sw.front();
      if (t >= st.back()) return sw.back();
      const std::size_t j =
          static_cast<std::size_t>(std::upper_bound(st.begin(), st.end(), t) - st.begin()) - 1;
      return sw[j] + (sw[j + 1] - sw[j]) * (static_cast<double>(t - st[j]) /
                                            static_cast<double>(st[j + 1] - st[j]));
    };
    t_.push_back(begin_us);
    w_.push_back(interpolate(begin_us));
    for (std::size_t i = 0; i < st.size(); ++i) {
      if (st[i] <= begin_us || st[i] >= end_us) continue;
      t_.push_back(st[i]);
      w_.push_back(sw[i]);
    }
    if (end_us > begin_us) {
      t_.push_back(end_us);
      w_.push_back(interpolate(end_us));
    }
    finish_integral();

    const std::int64_t worst = std::max(
        {c.longest_gap_us, c.extrapolated_before_us, c.extrapolated_after_us});
    if (worst > options_.max_gap_us)
      c.status = GyroStatus::kGap;
    else if (c.non_finite_skipped > 0 || c.extrapolated_before_us > 0 ||
             c.extrapolated_after_us > 0)
      c.status = GyroStatus::kPatched;
    else
      c.status = GyroStatus::kOk;
  }

  // Cumulative (G2) at every knot: one exact trapezoid per knot interval.
  void finish_integral() {
    integral_.assign(t_.size(), 0.0);
    for (std::size_t k = 1; k < t_.size(); ++k)
      integral_[k] = integral_[k - 1] + seconds(t_[k] - t_[k - 1]) * (w_[k - 1] + w_[k]) / 2;
  }

  GyroPreintegrationOptions options_;
  GyroCoverage coverage_;
  std::vector<std::int64_t> t_;   // [us] knots, strictly increasing, t_.front() = begin_us
  std::vector<double> w_;         // [rad/s] bias-corrected rate at each knot
  std::vector<double> integral_;  // [rad] (G2) from begin_us to each knot
};

/// theta_n and A_n of one scan, (G2) and (G3), indexed like the scan's azimuths.
template <typename Scalar>
struct GyroPreintegration {
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;
  std::vector<Scalar> tau;    ///< [s] tau_n = t_n - t_1
  std::vector<Scalar> theta;  ///< [rad] theta_n, (G2); theta_1 = 0
  std::vector<Matrix2> A;     ///< [s] A_n, (G3); A_1 = 0; p_n = A_n v
  GyroCoverage coverage;      ///< of the signal's interval ([t_1, t_N] when built from samples)
};

/// (G2) and (G3) at the azimuth times `time_us` [us] (strictly increasing, else
/// Error(kInconsistent)), which must lie in the signal's interval (else Error(kInvalidArgument)).
template <typename Scalar>
GyroPreintegration<Scalar> preintegrate_gyro(const GyroSignal& signal,
                                             const std::vector<std::int64_t>& time_us) {
  ensure(!time_us.empty(), ErrorCode::kInvalidArgument,
         "gyro preintegration: a scan needs at least one azimuth time");
  ensure(time_us.front() >= signal.begin_us() && time_us.back() <= signal.end_us(),
         ErrorCode::kInvalidArgument,
         "gyro preintegration: azimuth times [" + std::to_string(time_us.front()) + ", " +
             std::to_string(time_us.back()) + "] us leave the gyro signal's interval [" +
             std::to_string(signal.begin_us()) + ", " + std::to_string(signal.end_us()) + "] us");
  const std::size_t n_az = time_us.size();
  GyroPreintegration<Scalar> out;
  out.tau.resize(n_az);
  out.theta.resize(n_az);
  out.A.resize(n_az);
  out.coverage = signal.coverage();
  const double theta_1 = signal.angle(time_us.front());
  Eigen::Matrix2d a = Eigen::Matrix2d::Zero();
  double c_prev = 1, s_prev = 0;
  for (std::size_t n = 0; n < n_az; ++n) {
    if (n > 0 && time_us[n] <= time_us[n - 1])
      throw Error(ErrorCode::kInconsistent,
                  "gyro preintegration: azimuth times do not increase at azimuth " +
                      std::to_string(n) + " (" + std::to_string(time_us[n - 1]) + " us then " +
                      std::to_string(time_us[n]) + " us)");
    const double theta = signal.angle(time_us[n]) - theta_1;  // (G2)
    const double c = std::cos(theta), s = std::sin(theta);
    if (n > 0) {
      // (G3): trapezoid between azimuths n-1 and n.
      const double half_dt = static_cast<double>(time_us[n] - time_us[n - 1]) * 0.5e-6;
      const double sum_c = half_dt * (c_prev + c), sum_s = half_dt * (s_prev + s);
      a(0, 0) += sum_c;
      a(0, 1) -= sum_s;
      a(1, 0) += sum_s;
      a(1, 1) += sum_c;
    }
    c_prev = c;
    s_prev = s;
    out.tau[n] = static_cast<Scalar>(static_cast<double>(time_us[n] - time_us.front()) * 1e-6);
    out.theta[n] = static_cast<Scalar>(theta);
    out.A[n] = a.cast<Scalar>();
  }
  return out;
}

/// (G2) and (G3) for the azimuth times `time_us` [us] from `samples` with bias `bias` [rad/s]:
/// builds the GyroSignal of [t_1, t_N]; the result's coverage reports gaps and skipped samples.
template <typename Scalar>
GyroPreintegration<Scalar> preintegrate_gyro(const std::vector<GyroSample>& samples, double bias,
                                             const std::vector<std::int64_t>& time_us,
                                             const GyroPreintegrationOptions& options = {}) {
  ensure(!time_us.empty(), ErrorCode::kInvalidArgument,
         "gyro preintegration: a scan needs at least one azimuth time");
  const GyroSignal signal(samples, bias, time_us.front(), std::max(time_us.front(), time_us.back()),
                          options);
  return preintegrate_gyro<Scalar>(signal, time_us);
}

/// A relative pose with the coverage of the gyro samples it was integrated from.
template <typename Scalar>
struct GyroRelativePose {
  SE2<Scalar> T_a_b;      ///< radar frame at t_b into the radar frame at t_a
  GyroCoverage coverage;  ///< of [t_a, t_b]
};

/// (G4): the motion from t_a to t_b [us] (begin_us <= t_a <= t_b <= end_us of the signal) of a
/// radar moving at body velocity v [m/s] (radar frame, constant in that rotating frame) and
/// turning at the signal's rate. J_v [s]: d T_a_b / d v in se2.hpp's right-perturbation
/// convention, [R(theta)^T A_ab; 0 0].
template <typename Scalar>
SE2<Scalar> relative_pose_with_gyro(const GyroSignal& signal, std::int64_t t_a,
                                    std::int64_t t_b, const Eigen::Matrix<Scalar, 2, 1>& v,
                                    Eigen::Matrix<Scalar, 3, 2>* J_v = nullptr) {
  const Eigen::Matrix2d a = signal.rotation_integral(t_a, t_b);
  const double theta = signal.angle(t_b) - signal.angle(t_a);
  const Eigen::Vector2d p = a * v.template cast<double>();
  const SE2<Scalar> T(static_cast<Scalar>(theta), p.cast<Scalar>());
  if (J_v) {
    // T(v + dv) = T * (I, R^T A dv): a pure translation in the tangent of T.
    J_v->template topRows<2>() = (T.rotation_matrix().template cast<double>().transpose() * a)
                                     .template cast<Scalar>();
    J_v->row(2).setZero();
  }
  return T;
}

/// (G4) from `samples` with bias `bias` [rad/s] over [t_a, t_b] [us] (t_a <= t_b, else
/// Error(kInconsistent)), e.g. from one scan start to the next, for body velocity v [m/s].
template <typename Scalar>
GyroRelativePose<Scalar> relative_pose_with_gyro(const std::vector<GyroSample>& samples,
                                                 double bias, std::int64_t t_a, std::int64_t t_b,
                                                 const Eigen::Matrix<Scalar, 2, 1>& v,
                                                 const GyroPreintegrationOptions& options = {},
                                                 Eigen::Matrix<Scalar, 3, 2>* J_v = nullptr) {
  const GyroSignal signal(samples, bias, t_a, t_b, options);
  return GyroRelativePose<Scalar>{relative_pose_with_gyro<Scalar>(signal, t_a, t_b, v, J_v),
                                  signal.coverage()};
}

/// (G5): the motion from t_a to t_b [us] at velocity v [m/s], constant in the frame at t_a, and
/// yaw rate w [rad/s]. Times in any order (t_b < t_a runs the model backwards). Jacobians in
/// se2.hpp's right-perturbation convention: J_v = [R(w dt)^T dt; 0 0] [s], J_w = (0, 0, dt) [s].
template <typename Scalar>
SE2<Scalar> relative_pose_without_gyro(const Eigen::Matrix<Scalar, 2, 1>& v, Scalar w,
                                       std::int64_t t_a, std::int64_t t_b,
                                       Eigen::Matrix<Scalar, 3, 2>* J_v = nullptr,
                                       Eigen::Matrix<Scalar, 3, 1>* J_w = nullptr) {
  const Scalar dt = static_cast<Scalar>(static_cast<double>(t_b - t_a) * 1e-6);
  const SE2<Scalar> T(w * dt, v * dt);
  if (J_v) {
    J_v->template topRows<2>() = T.rotation_matrix().transpose() * dt;
    J_v->row(2).setZero();
  }
  if (J_w) *J_w = Eigen::Matrix<Scalar, 3, 1>(Scalar(0), Scalar(0), dt);
  return T;
}

/// (G6) (free): the motion from t_a to t_b [us] at body velocity v [m/s], constant in the
/// rotating radar frame, and yaw rate w [rad/s]: the arc T_a_b = exp((v, w) (t_b - t_a)) of
/// se2.hpp, (E1). Times in any order. Jacobians in the right-perturbation convention:
/// [J_v | J_w] = Jr((v, w) dt) dt [s].
template <typename Scalar>
SE2<Scalar> relative_pose_constant_twist(const Eigen::Matrix<Scalar, 2, 1>& v, Scalar w,
                                         std::int64_t t_a, std::int64_t t_b,
                                         Eigen::Matrix<Scalar, 3, 2>* J_v = nullptr,
                                         Eigen::Matrix<Scalar, 3, 1>* J_w = nullptr) {
  const Scalar dt = static_cast<Scalar>(static_cast<double>(t_b - t_a) * 1e-6);
  typename SE2<Scalar>::Jacobian Jr;
  const SE2<Scalar> T = SE2<Scalar>::exp(
      typename SE2<Scalar>::Tangent(v.x() * dt, v.y() * dt, w * dt), (J_v || J_w) ? &Jr : nullptr);
  if (J_v) *J_v = Jr.template leftCols<2>() * dt;
  if (J_w) *J_w = Jr.col(2) * dt;
  return T;
}

}  // namespace drtr
