// drtr/eval/localization_error.hpp: localization error against ground truth, the method's
// headline table (ALGORITHMS.md section 6, "Localization").
//
// Per live frame, with the estimate T_est = T_ref_live (the localization of the live radar in the
// reference vertex's radar frame, loc.txt) and the ground truth of the same pair of scans
//   (L1) T_gt = inv(T_world_ref) * T_world_live         (any one world frame, e.g. ENU)
//   (L2) E = inv(T_gt) * T_est                            (the estimate in the true live frame)
//   (L3) longitudinal = x(E), lateral = y(E) [m], yaw = angle(E) [deg, in (-180, 180]]
// E is expressed in the true live radar frame (x forward, y right), so longitudinal is the error
// along the direction of travel and lateral across it; a positive longitudinal error is an
// estimate ahead of the truth.
//   (L4) per sequence: RMS sqrt(mean(e^2)), max |e| and, for the two translations, the mean
//        (signed: a bias) of each error over the frames.
// correlation() is Pearson's r, used to show that the error does not correlate with, e.g., the
// lateral offset of the repeat from the taught path.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"

namespace drtr {

/// Error (L2)-(L3) of one frame.
struct LocalizationError {
  double longitudinal_m = 0.0;  ///< [m] x of E: along the live radar's forward axis
  double lateral_m = 0.0;       ///< [m] y of E: along the live radar's right axis
  double yaw_deg = 0.0;         ///< [deg] angle of E, in (-180, 180]
};

/// Statistics (L4) of the errors of a sequence.
struct LocalizationErrorStats {
  int frames = 0;                     ///< number of frames
  double rms_longitudinal_m = 0.0;    ///< [m]
  double rms_lateral_m = 0.0;         ///< [m]
  double rms_yaw_deg = 0.0;           ///< [deg]
  double max_longitudinal_m = 0.0;    ///< [m] largest |longitudinal|
  double max_lateral_m = 0.0;         ///< [m] largest |lateral|
  double max_yaw_deg = 0.0;           ///< [deg] largest |yaw|
  double mean_longitudinal_m = 0.0;   ///< [m] signed mean (bias)
  double mean_lateral_m = 0.0;        ///< [m] signed mean (bias)
};

namespace detail {
inline bool se2_is_finite(const SE2d& T) {
  return T.unit_complex().allFinite() && T.translation().allFinite();
}
}  // namespace detail

/// Ground truth (L1) of T_ref_live from the poses of the reference and the live scan in one world
/// frame. Throws Error(kNumerical) when a pose is not finite.
inline SE2d ground_truth_T_ref_live(const SE2d& T_world_ref, const SE2d& T_world_live) {
  ensure(detail::se2_is_finite(T_world_ref) && detail::se2_is_finite(T_world_live),
         ErrorCode::kNumerical, "ground_truth_T_ref_live: a pose is not finite");
  return T_world_ref.between(T_world_live);
}

/// Error (L2)-(L3) of the estimate T_ref_live_estimate against T_ref_live_truth (L1).
/// Throws Error(kNumerical) when a pose is not finite.
inline LocalizationError localization_error(const SE2d& T_ref_live_estimate,
                                            const SE2d& T_ref_live_truth) {
  ensure(detail::se2_is_finite(T_ref_live_estimate) && detail::se2_is_finite(T_ref_live_truth),
         ErrorCode::kNumerical, "localization_error: a pose is not finite");
  const SE2d E = T_ref_live_truth.between(T_ref_live_estimate);  // (L2)
  constexpr double kRadToDeg = 180.0 / EIGEN_PI;
  return {E.x(), E.y(), E.angle() * kRadToDeg};  // (L3)
}

/// Statistics (L4) over the frames' errors. Throws Error: kInvalidArgument when `errors` is empty,
/// kNumerical naming the first frame with a non-finite error.
inline LocalizationErrorStats localization_error_stats(
    const std::vector<LocalizationError>& errors) {
  ensure(!errors.empty(), ErrorCode::kInvalidArgument,
         "localization_error_stats: no frames (the statistics of an empty sequence are undefined)");
  LocalizationErrorStats s;
  double sum_sq_lon = 0.0, sum_sq_lat = 0.0, sum_sq_yaw = 0.0, sum_lon = 0.0, sum_lat = 0.0;
  for (std::size_t k = 0; k < errors.size(); ++k) {
    const LocalizationError& e = errors[k];
    ensure(std::isfinite(e.longitudinal_m) && std::isfinite(e.lateral_m) &&
               std::isfinite(e.yaw_deg),
           ErrorCode::kNumerical,
           "localization_error_stats: the error of frame " + std::to_string(k) + " is not finite");
    sum_sq_lon += e.longitudinal_m * e.longitudinal_m;
    sum_sq_lat += e.lateral_m * e.lateral_m;
    sum_sq_yaw += e.yaw_deg * e.yaw_deg;
    sum_lon += e.longitudinal_m;
    sum_lat += e.lateral_m;
    s.max_longitudinal_m = std::max(s.max_longitudinal_m, std::abs(e.longitudinal_m));
    s.max_lateral_m = std::max(s.max_lateral_m, std::abs(e.lateral_m));
    s.max_yaw_deg = std::max(s.max_yaw_deg, std::abs(e.yaw_deg));
  }
  const double n = static_cast<double>(errors.size());
  s.frames = static_cast<int>(errors.size());
  s.rms_longitudinal_m = std::sqrt(sum_sq_lon / n);
  s.rms_lateral_m = std::sqrt(sum_sq_lat / n);
  s.rms_yaw_deg = std::sqrt(sum_sq_yaw / n);
  s.mean_longitudinal_m = sum_lon / n;
  s.mean_lateral_m = sum_lat / n;
  return s;
}

/// Pearson's correlation coefficient r = sum (a - mean a)(b - mean b) /
/// sqrt(sum (a - mean a)^2 sum (b - mean b)^2) of paired samples, in [-1, 1] (two-pass, centred
/// sums). Throws Error: kInvalidArgument when the sizes differ, there are fewer than 3 pairs, or a
/// sequence is constant (zero variance: r is undefined); kNumerical naming the first non-finite
/// value, or when the sums overflow.
inline double correlation(const std::vector<double>& a, const std::vector<double>& b) {
  ensure(a.size() == b.size(), ErrorCode::kInvalidArgument,
         "correlation: " + std::to_string(a.size()) + " values against " +
             std::to_string(b.size()) + "; the samples must be paired");
  ensure(a.size() >= 3, ErrorCode::kInvalidArgument,
         "correlation: " + std::to_string(a.size()) + " pairs; at least 3 are needed");
  double sum_a = 0.0, sum_b = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    ensure(std::isfinite(a[k]) && std::isfinite(b[k]), ErrorCode::kNumerical,
           "correlation: pair " + std::to_string(k) + " is not finite");
    sum_a += a[k];
    sum_b += b[k];
  }
  const auto [a_min, a_max] = std::minmax_element(a.begin(), a.end());
  const auto [b_min, b_max] = std::minmax_element(b.begin(), b.end());
  ensure(*a_min != *a_max && *b_min != *b_max, ErrorCode::kInvalidArgument,
         std::string("correlation: the ") + (*a_min == *a_max ? "first" : "second") +
             " sequence is constant (zero variance); the correlation is undefined");
  const double n = static_cast<double>(a.size());
  const double mean_a = sum_a / n, mean_b = sum_b / n;
  double s_ab = 0.0, s_aa = 0.0, s_bb = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    const double da = a[k] - mean_a, db = b[k] - mean_b;
    s_ab += da * db;
    s_aa += da * da;
    s_bb += db * db;
  }
  const double denominator = std::sqrt(s_aa) * std::sqrt(s_bb);
  ensure(std::isfinite(s_ab) && std::isfinite(denominator) && denominator > 0.0,
         ErrorCode::kNumerical,
         "correlation: the sums overflow or underflow (values too large or too close together)");
  return std::clamp(s_ab / denominator, -1.0, 1.0);
}

}  // namespace drtr
