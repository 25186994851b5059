// drtr/sim/route.hpp: open-loop ground truth: a smooth path through a world's route waypoints,
// a speed profile along it, and the motion of a vehicle driving it (teach, or a repeat displaced
// across the path).
//
// Frames and signs (world frame W of motion_state.hpp: z down, x east, y south): a heading theta
// grows clockwise seen from above, from +x toward +y, like a radar azimuth; the unit tangent is
// t = (cos theta, sin theta) and the RIGHT normal is n = (-sin theta, cos theta), which is the
// radar's +y axis when the radar looks along t. Curvature kappa = d theta / d s is positive on a
// right turn, so the centre of curvature lies at p + n / kappa, and yaw rate = kappa * speed is
// positive turning right, as the radar's z-down yaw rate is.
//
// Path construction (PathOptions):
//   1. every interior waypoint is a corner of the polyline, rounded by a tangent circular arc of
//      radius min(turn_radius, the largest radius whose tangent length r tan(|delta|/2) fits in
//      half of each adjacent segment, or all of an end segment), delta = turn angle;
//   2. the resulting piecewise-constant curvature kappa0(s) is smoothed by a centred moving
//      average of width transition_length, kappa(s) = (K(s + w/2) - K(s - w/2)) / w with
//      K = integral of kappa0 (exact, K is piecewise linear): curvature ramps linearly into and
//      out of every arc (clothoid-like), so yaw rate never steps, and the turn angle of every
//      corner is kept;
//   3. heading and position are integrated from the first waypoint along the first segment:
//      theta by the trapezoid rule on kappa (linear between samples, so theta is exactly the
//      quadratic whose derivative is the interpolated kappa), position by Simpson's rule.
// Between samples the position is the cubic Hermite interpolant with the unit tangents of the
// samples, so d position / d s matches the heading to O(h^3). Smoothing moves the path off the
// arcs by a few centimetres: the generator checks clearance against this final path.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/sim/motion_state.hpp"
#include "drtr/sim/world.hpp"

namespace drtr::sim {

struct PathOptions {
  /// [m] radius of the arc that rounds each corner (smaller where the segments are too short).
  double turn_radius = 10.0;
  /// [m] width of the moving average that ramps curvature into and out of each arc; values
  /// below sample_spacing are raised to it.
  double transition_length = 4.0;
  /// [m] arclength between stored samples (the interpolation is exact to ~h^3).
  double sample_spacing = 0.05;
};

/// The path at one arclength.
struct PathSample {
  double s = 0;                                        ///< [m] arclength from the first waypoint
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  ///< [m] in W
  double heading = 0;    ///< [rad] in W, continuous (not wrapped), clockwise from +x seen from above
  double curvature = 0;  ///< [1/m] d heading / d s, positive turning right
  double curvature_rate = 0;  ///< [1/m^2] d curvature / d s (piecewise constant)
};

/// A smooth planar path with arclength parametrisation (see the header comment).
class Path {
 public:
  Path() = default;

  /// Throws Error(kInvalidArgument) for fewer than two waypoints, coincident consecutive
  /// waypoints, a turn of more than 175 deg at a waypoint, or non-positive options.
  explicit Path(const std::vector<Eigen::Vector2d>& waypoints, const PathOptions& options = {}) {
    ensure(waypoints.size() >= 2, ErrorCode::kInvalidArgument,
           "Path: at least two waypoints are needed, got " + std::to_string(waypoints.size()) + ".");
    ensure(options.turn_radius > 0 && options.sample_spacing > 0 && options.transition_length >= 0,
           ErrorCode::kInvalidArgument,
           "Path: turn_radius and sample_spacing must be > 0 and transition_length >= 0.");
    const int n = static_cast<int>(waypoints.size());
    std::vector<double> seg_len(n - 1), seg_heading(n - 1);
    for (int i = 0; i + 1 < n; ++i) {
      const Eigen::Vector2d d = waypoints[i + 1] - waypoints[i];
      seg_len[i] = d.norm();
      ensure(seg_len[i] > 1e-6, ErrorCode::kInvalidArgument,
             "Path: waypoints " + std::to_string(i) + " and " + std::to_string(i + 1) +
                 " coincide.");
      seg_heading[i] = std::atan2(d.y(), d.x());
    }
    // Corner arcs at interior waypoints j = 1 .. n-2: turn angle, radius, tangent length.
    std::vector<double> turn(n, 0.0), radius(n, 0.0), tangent(n, 0.0);
    for (int j = 1; j + 1 < n; ++j) {
      turn[j] = wrap_pi(seg_heading[j] - seg_heading[j - 1]);
      ensure(std::abs(turn[j]) <= 175.0 * EIGEN_PI / 180.0, ErrorCode::kInvalidArgument,
             "Path: the turn at waypoint " + std::to_string(j) + " exceeds 175 deg.");
    }
    for (int j = 1; j + 1 < n; ++j) {
      const double tan_half = std::tan(std::abs(turn[j]) / 2.0);
      if (tan_half < 1e-12) continue;
      const double avail_prev = (j - 1 == 0) ? seg_len[j - 1] : seg_len[j - 1] / 2.0;
      const double avail_next = (j + 1 == n - 1) ? seg_len[j] : seg_len[j] / 2.0;
      radius[j] = std::min(options.turn_radius, std::min(avail_prev, avail_next) / tan_half);
      tangent[j] = radius[j] * tan_half;
    }
    // Pieces of constant raw curvature, in order.
    for (int i = 0; i + 1 < n; ++i) {
      const double straight = std::max(0.0, seg_len[i] - tangent[i] - tangent[i + 1]);
      if (straight > 0) add_piece(straight, 0.0);
      const int j = i + 1;
      if (j + 1 < n && radius[j] > 0)
        add_piece(radius[j] * std::abs(turn[j]), (turn[j] > 0 ? 1.0 : -1.0) / radius[j]);
    }
    length_ = piece_s0_.empty() ? 0.0 : piece_s0_.back() + piece_len_.back();

    const int intervals = std::max(1, static_cast<int>(std::ceil(length_ / options.sample_spacing)));
    h_ = length_ / intervals;
    const double w = std::max(options.transition_length, h_);
    samples_.resize(intervals + 1);
    for (int i = 0; i <= intervals; ++i) {
      samples_[i].s = i * h_;
      samples_[i].curvature = (raw_turn(i * h_ + w / 2) - raw_turn(i * h_ - w / 2)) / w;
    }
    samples_[0].heading = seg_heading[0];
    samples_[0].position = waypoints[0];
    for (int i = 0; i < intervals; ++i) {
      PathSample& a = samples_[i];
      PathSample& b = samples_[i + 1];
      a.curvature_rate = (b.curvature - a.curvature) / h_;
      b.heading = a.heading + h_ * (a.curvature + b.curvature) / 2.0;
      const double mid = a.heading + h_ * (3.0 * a.curvature + b.curvature) / 8.0;
      b.position = a.position + h_ / 6.0 * (tangent_of(a.heading) + 4.0 * tangent_of(mid) +
                                            tangent_of(b.heading));
    }
    samples_.back().curvature_rate = 0;
    coarse_stride_ = std::max(1, static_cast<int>(std::lround(1.0 / h_)));
  }

  /// [m] total arclength.
  double length() const { return length_; }
  /// The stored samples, spaced by sample_spacing() [m].
  const std::vector<PathSample>& samples() const { return samples_; }
  /// [m]
  double sample_spacing() const { return h_; }

  /// The path at arclength s [m], clamped to [0, length()].
  PathSample at(double s) const {
    if (samples_.empty()) return PathSample{};
    s = std::clamp(s, 0.0, length_);
    const int last = static_cast<int>(samples_.size()) - 2;
    const int i = std::clamp(static_cast<int>(s / h_), 0, std::max(0, last));
    const PathSample& a = samples_[i];
    if (last < 0) return a;
    const PathSample& b = samples_[i + 1];
    const double u = s - a.s;
    const double x = u / h_;
    PathSample r;
    r.s = s;
    r.curvature_rate = a.curvature_rate;
    r.curvature = a.curvature + a.curvature_rate * u;
    r.heading = a.heading + a.curvature * u + 0.5 * a.curvature_rate * u * u;
    // Cubic Hermite with unit tangents scaled by the interval length.
    const double h00 = (1 + 2 * x) * (1 - x) * (1 - x), h10 = x * (1 - x) * (1 - x);
    const double h01 = x * x * (3 - 2 * x), h11 = x * x * (x - 1);
    r.position = h00 * a.position + h10 * h_ * tangent_of(a.heading) + h01 * b.position +
                 h11 * h_ * tangent_of(b.heading);
    return r;
  }

  /// [m] position in W at arclength s [m].
  Eigen::Vector2d point_at(double s) const { return at(s).position; }
  /// [rad] heading at arclength s [m] (continuous, not wrapped).
  double heading_at(double s) const { return at(s).heading; }
  /// [1/m] curvature at arclength s [m], positive turning right.
  double curvature_at(double s) const { return at(s).curvature; }
  /// T_world_path at arclength s [m]: x along the tangent, y along the right normal.
  SE2d pose_at(double s) const {
    const PathSample p = at(s);
    return SE2d(p.heading, p.position);
  }
  /// Unit right normal (-sin theta, cos theta) at arclength s [m].
  Eigen::Vector2d normal_at(double s) const { return right_normal_of(at(s).heading); }

  /// [m] arclength of the point of the path nearest to p [m, W] (the global minimum: every
  /// branch of the path that comes near p is searched).
  double nearest_arclength(const Eigen::Vector2d& p) const {
    if (samples_.size() < 2) return 0;
    const int n = static_cast<int>(samples_.size());
    const double coarse_spacing = coarse_stride_ * h_;
    std::vector<std::pair<int, double>> coarse;
    coarse.reserve(n / coarse_stride_ + 2);
    double best_coarse = std::numeric_limits<double>::infinity();
    for (int i = 0;; i = std::min(i + coarse_stride_, n - 1)) {
      const double d = (samples_[i].position - p).norm();
      coarse.emplace_back(i, d);
      best_coarse = std::min(best_coarse, d);
      if (i == n - 1) break;
    }
    // The coarse sample nearest (in arclength) to the true minimiser is within half a coarse
    // spacing of it, hence within best_coarse + coarse_spacing / 2 of p (triangle inequality).
    const double threshold = best_coarse + 0.5 * coarse_spacing + 1e-9;
    double best_s = 0, best_d2 = std::numeric_limits<double>::infinity();
    for (const auto& [ci, d] : coarse) {
      if (d > threshold) continue;
      const int lo = std::max(0, ci - coarse_stride_), hi = std::min(n - 1, ci + coarse_stride_);
      for (int i = lo; i < hi; ++i) {
        const Eigen::Vector2d a = samples_[i].position, e = samples_[i + 1].position - a;
        const double u = std::clamp((p - a).dot(e) / e.squaredNorm(), 0.0, 1.0);
        const double d2 = (a + u * e - p).squaredNorm();
        if (d2 < best_d2) {
          best_d2 = d2;
          best_s = samples_[i].s + u * h_;
        }
      }
    }
    // Newton on f(s) = (p - c(s)) . t(s): f' = -1 + kappa (p - c) . n removes the chord error.
    for (int it = 0; it < 2; ++it) {
      const PathSample c = at(best_s);
      const Eigen::Vector2d r = p - c.position;
      const double f = r.dot(tangent_of(c.heading));
      const double fp = 1.0 - c.curvature * r.dot(right_normal_of(c.heading));
      if (fp < 0.1) break;
      best_s = std::clamp(best_s + f / fp, 0.0, length_);
    }
    return best_s;
  }

  /// [m] distance from p [m, W] to the path.
  double distance_to(const Eigen::Vector2d& p) const {
    return (point_at(nearest_arclength(p)) - p).norm();
  }

  /// (cos theta, sin theta).
  static Eigen::Vector2d tangent_of(double theta) {
    return Eigen::Vector2d(std::cos(theta), std::sin(theta));
  }
  /// (-sin theta, cos theta): the right-hand normal in W (radar +y).
  static Eigen::Vector2d right_normal_of(double theta) {
    return Eigen::Vector2d(-std::sin(theta), std::cos(theta));
  }
  /// angle wrapped into (-pi, pi] [rad].
  static double wrap_pi(double a) {
    a = std::remainder(a, 2.0 * EIGEN_PI);
    return a <= -EIGEN_PI ? a + 2.0 * EIGEN_PI : a;
  }

 private:
  void add_piece(double len, double curvature) {
    const double s0 = piece_s0_.empty() ? 0.0 : piece_s0_.back() + piece_len_.back();
    const double k0 = piece_s0_.empty() ? 0.0 : piece_k0_.back() + piece_len_.back() * piece_kappa_.back();
    piece_s0_.push_back(s0);
    piece_len_.push_back(len);
    piece_kappa_.push_back(curvature);
    piece_k0_.push_back(k0);
  }
  /// K(s) = integral_0^s kappa0 [rad], with kappa0 = 0 outside [0, length].
  double raw_turn(double s) const {
    if (s <= 0 || piece_s0_.empty()) return 0;
    const auto it = std::upper_bound(piece_s0_.begin(), piece_s0_.end(), s);
    const std::size_t k = static_cast<std::size_t>(it - piece_s0_.begin()) - 1;
    const double u = std::min(s - piece_s0_[k], piece_len_[k]);
    return piece_k0_[k] + u * piece_kappa_[k];
  }

  std::vector<double> piece_s0_, piece_len_, piece_kappa_, piece_k0_;
  std::vector<PathSample> samples_;
  double length_ = 0;
  double h_ = 1;
  int coarse_stride_ = 1;
};

/// The path a vehicle drives through a world: its route waypoints, smoothed.
inline Path make_path(const World& world, const PathOptions& options = {}) {
  return Path(world.route, options);
}

}  // namespace drtr::sim
