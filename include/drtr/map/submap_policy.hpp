// drtr/map/submap_policy.hpp: when teach creates a new submap (ALGORITHMS.md section 3), as two
// small pure components that see only what they decide on.
//
//   (POL1) similarity policy (DRT&R): a new submap when the similarity score s (similarity.hpp)
//          between the active submap's smoothed scan and the current one falls below tau
//          (default 0.95): the scene has changed enough that the active submap no longer
//          describes it;
//   (POL1b) or when the radar is max_spacing (default 2 m) from the active submap: not in the
//          method, a guard for self-similar scenes. Along a corridor the score stays above tau
//          for many metres (the walls look the same from anywhere inside), but the texture that
//          fixes the along-track position decorrelates with the viewpoint, and the longitudinal
//          error of DRL grows with the live frame's distance dx from its vertex (corridor world,
//          4 repeats, 1 m voxels: 4.4 cm RMS at |dx| < 0.5 m, 8 cm at 2-3 m, 14 cm beyond 4 m;
//          with the guard the corridor's 65 submaps become 199 and its RMS 6.1 -> 4.8 cm at
//          0.5 m voxels). Where the scene changes, the score creates submaps sooner (the offroad
//          world: 165 with the guard, 166 without). Infinity: the score alone.
//   (POL2) distance policy (the RT&R baseline): a new submap when the radar has moved at least
//          spacing (default 1.5 m) or turned at least angle (default 30 deg) since the active
//          submap, judged on the odometry pose T_submap_current.
// Both are stateless: the caller keeps the active submap and counts submaps and bytes.
#pragma once

#include <cmath>
#include <limits>
#include <string>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"

namespace drtr {

/// (POL1).
class SimilarityPolicy {
 public:
  struct Options {
    double tau = 0.95;  ///< create a submap when s < tau; in (0, 1]
    double max_spacing_m = 2.0;  ///< [m] (POL1b) > 0; infinity: none
  };
  SimilarityPolicy() : SimilarityPolicy(Options{}) {}
  explicit SimilarityPolicy(const Options& options) : options_(options) {
    ensure(std::isfinite(options.tau) && options.tau > 0 && options.tau <= 1,
           ErrorCode::kInvalidArgument, "similarity policy: tau must be in (0, 1]");
    ensure(options.max_spacing_m > 0, ErrorCode::kInvalidArgument,
           "similarity policy: the maximum spacing must be > 0 (infinity: none)");
  }
  const Options& options() const { return options_; }
  /// True when a submap is due at similarity `s` (a non-finite s counts as changed) with the radar
  /// at T_submap_current in the active submap's frame (a non-finite pose counts as moved).
  bool should_create(double s, const SE2<double>& T_submap_current) const {
    return !(s >= options_.tau) || !(T_submap_current.translation().norm() < options_.max_spacing_m);
  }

 private:
  Options options_;
};

/// (POL2).
class DistancePolicy {
 public:
  struct Options {
    double spacing_m = 1.5;   ///< [m] > 0
    double angle_deg = 30.0;  ///< [deg] > 0
  };
  DistancePolicy() : DistancePolicy(Options{}) {}
  explicit DistancePolicy(const Options& options) : options_(options) {
    ensure(std::isfinite(options.spacing_m) && options.spacing_m > 0 &&
               std::isfinite(options.angle_deg) && options.angle_deg > 0,
           ErrorCode::kInvalidArgument,
           "distance policy: spacing [m] and angle [deg] must be positive");
  }
  const Options& options() const { return options_; }
  /// True when the current pose in the active submap's frame is at least spacing away or turned
  /// by at least angle (a non-finite pose counts as moved).
  bool should_create(const SE2<double>& T_submap_current) const {
    const double d = T_submap_current.translation().norm();
    const double a = std::abs(T_submap_current.angle()) * 180.0 / M_PI;
    return !(d < options_.spacing_m) || !(a < options_.angle_deg);
  }

 private:
  Options options_;
};

}  // namespace drtr
