// drtr/eval/odometry_drift.hpp: odometry drift against ground truth, KITTI/Boreas style
// (ALGORITHMS.md section 6, "Odometry: drift (% of distance, deg/100 m)").
//
// Convention: the KITTI odometry devkit (Geiger, Lenz, Urtasun, "Are we ready for autonomous
// driving? The KITTI vision benchmark suite", CVPR 2012, evaluate_odometry.cpp), which the Boreas
// odometry benchmark (Burnett et al., "Boreas: a multi-season autonomous driving dataset",
// IJRR 2023, pyboreas) uses as well: the error of every sub-segment is divided by the segment's
// nominal length, and the quotients are averaged over all segments of all lengths.
//
// With ground-truth poses T_gt_k and estimated poses T_est_k of the same times k = 0..N-1:
//   (D1) path length   d_k = sum_{m=1..k} |t(T_gt_m) - t(T_gt_{m-1})|                     [m]
//   (D2) segment end   j(i, L) = the first j > i with d_j - d_i >= L (1 - 1e-9); a start i
//                      with no such j is skipped for that length
//   (D3) segment error E = (T_gt_i^-1 T_gt_j)^-1 (T_est_i^-1 T_est_j)
//   (D4) translational error  e_t = |t(E)| / L                                               [-]
//   (D5) rotational error     e_r = |angle(E)| / L                                       [rad/m]
//   (D6) drift  = mean of e_t over all segments * 100                                       [%],
//                 mean of e_r over all segments * (180/pi) * 100                      [deg/100 m]
// for start frames i = 0, step, 2 step, ... and every length L of the options. The per-length
// breakdown applies (D6) to the segments of one length.
//
// Remarks. (D3) is the inverse of KITTI's inv(dT_est) dT_gt; |t| and |angle| are the same for a
// transform and its inverse, so the numbers are identical. KITTI's devkit asks for d_j - d_i > L
// (strictly) and steps 10 frames; (D2) takes the first frame that reaches L, with a relative
// slack of 1e-9 so that rounding in the accumulated path cannot push a segment that is exactly L
// long to the next frame, and the default step is 1 (every start frame: "all sub-segments").
// Only relative poses enter (D1)-(D5), so the result does not depend on the frame the two
// trajectories are given in, as long as each is consistent (usually the frame of its first pose).
//
// Along-track scale of one frame (a degenerate scene shortens the estimated motion along the
// direction the scene does not constrain; the drift averages that with everything else):
//   (D7) rho_k = t(T_est_{k-1}^-1 T_est_k) . u_k / |t(T_gt_{k-1}^-1 T_gt_k)|,
//        u_k = t(T_gt_{k-1}^-1 T_gt_k) / |t(...)|   the true direction of motion of the frame,
// the estimated motion projected on the true one over the true length (1: exact; 0.97: 3 % short).
//
// No segment at all (a trajectory shorter than the shortest length): `segments` is 0 and the
// means are NaN (has_segments() says so); the same holds per length.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"

namespace drtr {

/// Options of odometry_drift.
struct OdometryDriftOptions {
  /// [m] segment lengths L, each finite and > 0; default 10, 20, ..., 100 (KITTI's are 100..800 m
  /// for cars; Boreas radar odometry uses the same 100..800 m; short lengths suit short drives).
  std::vector<double> segment_lengths = {10.0, 20.0, 30.0, 40.0, 50.0,
                                         60.0, 70.0, 80.0, 90.0, 100.0};
  /// [frames] distance between consecutive start frames, >= 1; 1 = every sub-segment (KITTI: 10).
  std::size_t step = 1;
};

/// Drift of the segments of one length.
struct SegmentLengthDrift {
  double length = 0.0;  ///< [m] nominal segment length L
  std::size_t segments = 0;  ///< number of segments of this length that fit
  /// [%] mean translational error (D4) * 100; NaN when segments == 0.
  double translation_percent = std::numeric_limits<double>::quiet_NaN();
  /// [deg/100 m] mean rotational error (D5) * (180/pi) * 100; NaN when segments == 0.
  double rotation_deg_per_100m = std::numeric_limits<double>::quiet_NaN();
};

/// Result of odometry_drift: (D6) over all segments, and per length.
struct OdometryDrift {
  /// [%] mean translational drift over all segments of all lengths; NaN when segments == 0.
  double translation_percent = std::numeric_limits<double>::quiet_NaN();
  /// [deg/100 m] mean rotational drift over all segments; NaN when segments == 0.
  double rotation_deg_per_100m = std::numeric_limits<double>::quiet_NaN();
  std::size_t segments = 0;  ///< number of segments evaluated (all lengths together)
  /// One entry per OdometryDriftOptions::segment_lengths entry, in the same order.
  std::vector<SegmentLengthDrift> per_length;
  double path_length = 0.0;  ///< [m] ground-truth path length d_{N-1} of (D1)
  /// False when no segment fitted (the means are then NaN).
  bool has_segments() const { return segments > 0; }
};

namespace detail {
template <typename Scalar>
void check_drift_poses(const std::vector<SE2<Scalar>>& poses, const char* which) {
  using std::isfinite;
  for (std::size_t k = 0; k < poses.size(); ++k) {
    const auto& z = poses[k].unit_complex();
    const auto& t = poses[k].translation();
    ensure(isfinite(z[0]) && isfinite(z[1]) && isfinite(t[0]) && isfinite(t[1]),
           ErrorCode::kNumerical,
           std::string("odometry_drift: ") + which + " pose " + std::to_string(k) +
               " is not finite");
  }
}
}  // namespace detail

/// Drift (D1)-(D6) of T_est against T_gt: poses of the same N times, each trajectory in one
/// consistent frame (usually that of its first pose). Computed in double for any Scalar.
/// Throws Error: kInvalidArgument for empty input, different sizes, step 0 or a length that is
/// not finite and > 0; kNumerical naming the first non-finite pose.
template <typename Scalar>
OdometryDrift odometry_drift(const std::vector<SE2<Scalar>>& T_gt,
                             const std::vector<SE2<Scalar>>& T_est,
                             const OdometryDriftOptions& options = {}) {
  ensure(!T_gt.empty(), ErrorCode::kInvalidArgument,
         "odometry_drift: the ground-truth trajectory is empty");
  ensure(T_gt.size() == T_est.size(), ErrorCode::kInvalidArgument,
         "odometry_drift: " + std::to_string(T_gt.size()) + " ground-truth poses but " +
             std::to_string(T_est.size()) + " estimated poses; both must be of the same times");
  ensure(options.step >= 1, ErrorCode::kInvalidArgument,
         "odometry_drift: OdometryDriftOptions::step must be >= 1");
  for (double L : options.segment_lengths)
    ensure(std::isfinite(L) && L > 0.0, ErrorCode::kInvalidArgument,
           "odometry_drift: segment length " + std::to_string(L) + " m is not finite and > 0");
  detail::check_drift_poses(T_gt, "ground-truth");
  detail::check_drift_poses(T_est, "estimated");

  const std::size_t n = T_gt.size();
  std::vector<SE2d> gt, est;
  if constexpr (std::is_same_v<Scalar, double>) {
    gt = T_gt;
    est = T_est;
  } else {
    for (std::size_t k = 0; k < n; ++k) {
      gt.push_back(T_gt[k].template cast<double>());
      est.push_back(T_est[k].template cast<double>());
    }
  }
  std::vector<double> d(n, 0.0);  // (D1)
  for (std::size_t k = 1; k < n; ++k)
    d[k] = d[k - 1] + (gt[k].translation() - gt[k - 1].translation()).norm();

  OdometryDrift result;
  result.path_length = d.back();
  constexpr double kRadToDeg = 180.0 / EIGEN_PI;
  constexpr double kSlack = 1e-9;  // (D2)
  double sum_t = 0.0, sum_r = 0.0;
  for (double L : options.segment_lengths) {
    SegmentLengthDrift entry;
    entry.length = L;
    double length_sum_t = 0.0, length_sum_r = 0.0;
    // j(i, L) does not decrease with i (d is non-decreasing), so one forward scan finds them all.
    std::size_t j = 0;
    for (std::size_t i = 0; i < n; i += options.step) {
      if (j < i + 1) j = i + 1;
      const double reach = L * (1.0 - kSlack);
      while (j < n && d[j] - d[i] < reach) ++j;
      if (j >= n) break;  // later starts are no farther from the end
      const SE2d E = gt[i].between(gt[j]).between(est[i].between(est[j]));  // (D3)
      length_sum_t += E.translation().norm() / L;                          // (D4)
      length_sum_r += std::abs(E.angle()) / L;                             // (D5)
      ++entry.segments;
    }
    if (entry.segments > 0) {
      const double count = static_cast<double>(entry.segments);
      entry.translation_percent = 100.0 * length_sum_t / count;
      entry.rotation_deg_per_100m = 100.0 * kRadToDeg * length_sum_r / count;
    }
    sum_t += length_sum_t;
    sum_r += length_sum_r;
    result.segments += entry.segments;
    result.per_length.push_back(entry);
  }
  if (result.segments > 0) {  // (D6)
    const double count = static_cast<double>(result.segments);
    result.translation_percent = 100.0 * sum_t / count;
    result.rotation_deg_per_100m = 100.0 * kRadToDeg * sum_r / count;
  }
  return result;
}

/// (D7): the along-track ratio of one frame's estimated motion to its true motion. NaN when the
/// true motion is shorter than `min_motion` [m] (standing still has no along-track direction).
template <typename Scalar>
double along_track_ratio(const SE2<Scalar>& true_motion, const SE2<Scalar>& estimated_motion,
                         double min_motion = 1e-3) {
  const Eigen::Vector2d t = true_motion.translation().template cast<double>();
  const double length = t.norm();
  if (!(length >= min_motion)) return std::numeric_limits<double>::quiet_NaN();
  return estimated_motion.translation().template cast<double>().dot(t) / (length * length);
}

}  // namespace drtr
