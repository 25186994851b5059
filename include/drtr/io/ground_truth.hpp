// drtr/io/ground_truth.hpp: planar ground truth at the times of an estimate, from the Boreas
// radar poses (applanix/radar_poses.csv rows, see boreas_sequence.hpp for their convention).
//
// For times t_0, t_1, ... (e.g. the scan times of an odometry file) it gives T_first_k, the planar
// radar pose at t_k in the radar frame at t_0 (x forward, y right, theta about z down): the form
// odometry_drift (eval/odometry_drift.hpp) and the odometry file (io/odometry_file.hpp) use.
//
//   (G1) a row r of exactly time t_k:  P_k = relative_se2(T_enu_ref, T_enu_r), and exactly the
//        identity for r = ref
//   (G2) t_a < t_k < t_b, rows a and b neighbours:
//        P_k = SE2::interpolate(P_a, P_b, s), s = (t_k - t_a) / (t_b - t_a),
//        the constant-twist motion between the two rows (linear in time in the tangent space)
//   (G3) T_first_k = P_0^-1 P_k
// where ref is the row of time t_0 when there is one (then P_0 is the identity and (G3) is skipped,
// so that T_first_k is exactly relative_se2 of the two rows), else the row just before t_0.
// The 3-D poses are reduced to SE(2) once, relative to ref (reduce_to_se2 keeps the x, y
// translation and the rotation about the radar z axis); interpolation then happens in the plane.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/io/boreas_sequence.hpp"

namespace drtr {

/// T_first_k of (G1)-(G3) for every time of `times_us` [us, UTC], in that order (times may come
/// in any order; the first one defines the frame). `poses` are rows as read_radar_poses returns
/// them. An empty `times_us` gives an empty result. Throws Error: kMissing when `poses` is empty
/// or a time lies outside [first row time, last row time] (naming the time and the range);
/// kInconsistent when the row times do not strictly increase.
inline std::vector<SE2d> ground_truth_at_times(const std::vector<RadarPoseRecord>& poses,
                                               const std::vector<std::int64_t>& times_us) {
  ensure(!poses.empty(), ErrorCode::kMissing, "ground_truth_at_times: no ground-truth pose rows");
  for (std::size_t r = 1; r < poses.size(); ++r)
    ensure(poses[r].time_us > poses[r - 1].time_us, ErrorCode::kInconsistent,
           "ground_truth_at_times: ground-truth row " + std::to_string(r) + " (time " +
               std::to_string(poses[r].time_us) + " us) is not after row " +
               std::to_string(r - 1) + " (time " + std::to_string(poses[r - 1].time_us) +
               " us); row times must strictly increase");
  std::vector<SE2d> out;
  if (times_us.empty()) return out;

  // Bracket of t: rows a <= b with t_a <= t <= t_b; a == b for an exact row.
  struct Bracket {
    std::size_t a, b;
    double s;
  };
  const auto bracket = [&](std::int64_t t) {
    const auto it =
        std::lower_bound(poses.begin(), poses.end(), t,
                         [](const RadarPoseRecord& r, std::int64_t time) { return r.time_us < time; });
    if (it != poses.end() && it->time_us == t) {
      const auto r = static_cast<std::size_t>(it - poses.begin());
      return Bracket{r, r, 0.0};
    }
    if (it == poses.begin() || it == poses.end())
      throw Error(ErrorCode::kMissing,
                  "ground_truth_at_times: time " + std::to_string(t) +
                      " us is outside the ground truth's range [" +
                      std::to_string(poses.front().time_us) + ", " +
                      std::to_string(poses.back().time_us) + "] us");
    const auto b = static_cast<std::size_t>(it - poses.begin());
    const std::size_t a = b - 1;
    const double s = static_cast<double>(t - poses[a].time_us) /
                     static_cast<double>(poses[b].time_us - poses[a].time_us);
    return Bracket{a, b, s};
  };

  const Bracket first = bracket(times_us.front());
  const std::size_t ref = first.a;
  const Eigen::Matrix4d& T_enu_ref = poses[ref].T_enu_radar;
  const auto planar_row = [&](std::size_t r) {  // (G1)
    return r == ref ? SE2d() : relative_se2(T_enu_ref, poses[r].T_enu_radar);
  };
  const auto planar = [&](const Bracket& k) {  // (G2)
    if (k.a == k.b) return planar_row(k.a);
    return SE2d::interpolate(planar_row(k.a), planar_row(k.b), k.s);
  };
  const bool exact_first = first.a == first.b;
  const SE2d P_0_inverse = exact_first ? SE2d() : planar(first).inverse();

  out.reserve(times_us.size());
  for (std::size_t k = 0; k < times_us.size(); ++k) {
    const SE2d P_k = k == 0 ? planar(first) : planar(bracket(times_us[k]));
    out.push_back(exact_first ? P_k : P_0_inverse * P_k);  // (G3)
  }
  return out;
}

}  // namespace drtr
