// drtr/control/reference_path.hpp: a taught path for the path tracker (ALGORITHMS.md section 5), a
// polyline of poses in one plane frame with its arclength s [m] from the first pose.
//
//   (P1) s_0 = 0, s_(i+1) = s_i + |p_(i+1) - p_i|; poses closer than 1 mm to the previous kept one
//        are merged into it (a vehicle standing still while teaching).
//   (P2) pose_at(s): the position linear along the segment holding s; the heading is the poses'
//        heading, interpolated along the shortest angle, theta_i + t wrap(theta_(i+1) - theta_i).
//   (P3) curvature_at(s): the signed curvature of the circle through three vertices: b the
//        vertex nearest to s (not an end), a and c the nearest vertices at least 0.25 m before
//        and after b (or the ends of the path): kappa = 2 cross(b - a, c - b) /
//        (|b - a| |c - b| |c - a|), a central difference of the heading over >= 0.5 m, positive
//        where the heading grows with s. Vertices, not points interpolated on the polyline,
//        which lie inside a sampled circle by the chords' sagitta (a 4 % error at 0.1 m spacing
//        and radius 10 m). It reads positions, not the stored headings (which a reversing
//        vehicle would flip); piecewise constant between vertices.
//   (P4) project(p): the arclength of the point of the path nearest to p, over the part of the
//        path within the window [s_hint - window_m, s_hint + window_m] (clamped); ties go to
//        the smaller s.
//   (P5) lateral_error(p): (p - p_path) . (-sin theta_path, cos theta_path) at the projection, the
//        +y coordinate of p in the path pose's frame: to the right of the driving direction in the
//        radar's z-down frame (ALGORITHMS.md section 0), to the left in a z-up frame.
// The queries do not allocate and cost O(log n) plus the segments inside the window.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"

namespace drtr {

namespace control_detail {
/// a [rad] wrapped to [-pi, pi).
inline double wrap_angle(double a) {
  constexpr double kPi = 3.14159265358979323846;
  if (a >= -kPi && a < kPi) return a;
  return a - 2.0 * kPi * std::floor((a + kPi) / (2.0 * kPi));
}
}  // namespace control_detail

class ReferencePath {
 public:
  ReferencePath() = default;

  /// poses (in one frame) in driving order; consecutive poses closer than 1 mm are merged (P1).
  /// Throws Error(kInvalidArgument) on a non-finite pose or fewer than 2 distinct positions.
  explicit ReferencePath(const std::vector<SE2d>& poses) {
    for (std::size_t i = 0; i < poses.size(); ++i) {
      const SE2d& T = poses[i];
      ensure(T.translation().allFinite() && T.unit_complex().allFinite(), ErrorCode::kInvalidArgument,
             "reference path: pose " + std::to_string(i) + " is not finite");
    }
    p_.reserve(poses.size());
    theta_.reserve(poses.size());
    s_.reserve(poses.size());
    for (const SE2d& T : poses) {
      if (!p_.empty()) {
        const double d = (T.translation() - p_.back()).norm();
        if (d < kMergeDistance) continue;  // (P1)
        s_.push_back(s_.back() + d);
      } else {
        s_.push_back(0.0);
      }
      p_.push_back(T.translation());
      theta_.push_back(T.angle());
    }
    ensure(p_.size() >= 2, ErrorCode::kInvalidArgument,
           "reference path: needs at least 2 poses more than 1 mm apart (got " + std::to_string(poses.size()) +
               " poses, " + std::to_string(p_.size()) + " distinct)");
  }

  /// [m] the arclength of the last pose; 0 when empty.
  double length() const { return p_.empty() ? 0.0 : s_.back(); }
  bool empty() const { return p_.empty(); }
  /// The vertices after merging (P1), and their arclengths [m].
  std::size_t size() const { return p_.size(); }
  double arclength_of_vertex(std::size_t i) const { return s_.at(i); }

  /// (P2) the pose at arclength s [m], s clamped to [0, length()].
  SE2d pose_at(double s) const {
    require_not_empty();
    const std::size_t i = segment_of(s);
    const double t = segment_parameter(i, s);
    return SE2d(theta_[i] + t * control_detail::wrap_angle(theta_[i + 1] - theta_[i]), point_on(i, t));
  }

  /// (P3) [1/m] the signed curvature at s [m] (clamped), from the vertices 0.25 m either side.
  double curvature_at(double s) const {
    require_not_empty();
    const std::size_t n = p_.size();
    if (n < 3) return 0.0;
    // b: the vertex nearest to s, not an end; a, c: the nearest vertices at least 0.25 m before and
    // after b along the path (or the ends), at least one vertex away
    const std::size_t i = segment_of(s);
    const double sc = clamp_s(s);
    std::size_t b = (sc - s_[i] <= s_[i + 1] - sc) ? i : i + 1;
    b = std::clamp<std::size_t>(b, 1, n - 2);
    std::size_t a = segment_of(s_[b] - kCurvatureHalfSpan);
    a = std::min(a, b - 1);
    std::size_t c = static_cast<std::size_t>(
        std::lower_bound(s_.begin(), s_.end(), s_[b] + kCurvatureHalfSpan) - s_.begin());
    c = std::clamp(c, b + 1, n - 1);
    const Eigen::Vector2d ab = p_[b] - p_[a], bc = p_[c] - p_[b], ac = p_[c] - p_[a];
    const double denominator = ab.norm() * bc.norm() * ac.norm();
    if (!(denominator > 0)) return 0.0;  // cannot happen with distinct vertices; kept for safety
    return 2.0 * (ab.x() * bc.y() - ab.y() * bc.x()) / denominator;
  }

  /// [1/m] the mean of |curvature_at| over [s0, s1] [m] (clamped, either order), sampled
  /// uniformly every <= 0.25 m, both ends included.
  double mean_abs_curvature(double s0, double s1) const {
    require_not_empty();
    s0 = clamp_s(s0);
    s1 = clamp_s(s1);
    if (s1 < s0) std::swap(s0, s1);
    const int intervals = std::max(1, static_cast<int>(std::ceil((s1 - s0) / kCurvatureSampling)));
    double sum = 0;
    for (int k = 0; k <= intervals; ++k) sum += std::abs(curvature_at(s0 + (s1 - s0) * k / intervals));
    return sum / (intervals + 1);
  }

  /// (P4) [m] the arclength of the point of the path nearest to p [m], searched within
  /// [s_hint - window_m, s_hint + window_m] (the whole path when window_m <= 0).
  double project(const Eigen::Vector2d& p, double s_hint = 0, double window_m = 0) const {
    require_not_empty();
    double lo = 0, hi = length();
    if (window_m > 0) {
      const double h = clamp_s(s_hint);
      lo = std::max(0.0, h - window_m);
      hi = std::min(length(), h + window_m);
    }
    const std::size_t i_lo = segment_of(lo), i_hi = segment_of(hi);
    double best_s = lo, best_d2 = (position_at(lo) - p).squaredNorm();
    for (std::size_t i = i_lo; i <= i_hi; ++i) {
      const Eigen::Vector2d d = p_[i + 1] - p_[i];
      const double t = std::clamp((p - p_[i]).dot(d) / d.squaredNorm(), 0.0, 1.0);
      const double s = std::clamp(s_[i] + t * (s_[i + 1] - s_[i]), lo, hi);
      const double d2 = (point_on(i, segment_parameter(i, s)) - p).squaredNorm();
      if (d2 < best_d2) {
        best_d2 = d2;
        best_s = s;
      }
    }
    return best_s;
  }

  /// (P5) [m] the signed lateral distance of p [m] to the path at project(p, s_hint, window_m):
  /// positive on the +y side of the path pose.
  double lateral_error(const Eigen::Vector2d& p, double s_hint = 0, double window_m = 0) const {
    return lateral_error_at(p, project(p, s_hint, window_m));
  }
  /// (P5) at a projection s already known (project(p, ...)).
  double lateral_error_at(const Eigen::Vector2d& p, double s) const {
    const SE2d T = pose_at(s);
    const Eigen::Vector2d& z = T.unit_complex();
    return (p - T.translation()).dot(Eigen::Vector2d(-z.y(), z.x()));
  }

 private:
  static constexpr double kMergeDistance = 1e-3;       ///< [m] (P1)
  static constexpr double kCurvatureHalfSpan = 0.25;   ///< [m] (P3)
  static constexpr double kCurvatureSampling = 0.25;   ///< [m] mean_abs_curvature

  void require_not_empty() const {
    // not ensure(): its message string would allocate on every query
    if (p_.empty()) throw Error(ErrorCode::kInvalidArgument, "reference path: the path is empty");
  }
  double clamp_s(double s) const { return std::clamp(s, 0.0, length()); }
  /// The segment [i, i+1] holding s (clamped); the last segment for s = length().
  std::size_t segment_of(double s) const {
    const std::size_t n = s_.size();
    const auto it = std::upper_bound(s_.begin(), s_.end(), clamp_s(s));
    const std::size_t i = static_cast<std::size_t>(it - s_.begin());
    return std::min(i == 0 ? 0 : i - 1, n - 2);
  }
  double segment_parameter(std::size_t i, double s) const {
    return std::clamp((clamp_s(s) - s_[i]) / (s_[i + 1] - s_[i]), 0.0, 1.0);
  }
  Eigen::Vector2d point_on(std::size_t i, double t) const { return p_[i] + t * (p_[i + 1] - p_[i]); }
  Eigen::Vector2d position_at(double s) const {
    const std::size_t i = segment_of(s);
    return point_on(i, segment_parameter(i, s));
  }

  std::vector<Eigen::Vector2d> p_;  ///< [m] vertices
  std::vector<double> theta_;       ///< [rad] headings of the vertices' poses, in (-pi, pi]
  std::vector<double> s_;           ///< [m] (P1)
};

}  // namespace drtr
