// drtr/map/teach_map_builder.hpp: teach (ALGORITHMS.md section 3) as a thin pipeline over the
// odometry: after each DRO frame, decide with the selected policy whether the current smoothed
// scan becomes a submap, and grow the topometric map.
//
// Per frame k (odometry frame F_k, smoothed scan M_k, radar pose T_map_k in M_k's frame):
//   1. accumulate the edge from the active vertex with F_k.T_prev_curr (topometric_map.hpp E-ACC);
//   2. the first usable frame creates vertex 0;
//   3. similarity policy: score the patch of M_k around the radar against the active vertex's
//      (similarity.hpp SIM1 on the SIM2 reduction) and judge the accumulated T_vertex_current's
//      distance; distance policy: judge T_vertex_current (submap_policy.hpp POL1, POL1b / POL2);
//   4. when due: a voxel submap of M_k at T_map_k (voxel_submap.hpp V1), a vertex at the
//      odometry pose F_k.T_first_curr with the path length so far, and an edge from the active
//      vertex carrying the accumulated pose and covariance; it becomes the active vertex.
// Patches are square, aligned with the map's grid and centred on the pixel nearest the radar, so
// the odometry relation of two of them is the translation between their centres (no resampling
// of M_k). A failed odometry frame (DRO kept its prediction and did not update M) only extends
// the edge; it never creates a submap.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <utility>

#include "drtr/core/error.hpp"
#include "drtr/map/global_voxel_map.hpp"
#include "drtr/map/similarity.hpp"
#include "drtr/map/submap_policy.hpp"
#include "drtr/map/topometric_map.hpp"
#include "drtr/map/voxel_submap.hpp"
#include "drtr/odometry/direct_radar_odometry.hpp"
#include "drtr/odometry/smoothed_scan.hpp"

namespace drtr {

/// kGlobal: the comparison's baseline (global_voxel_map.hpp): every frame's voxel submap fused
/// into one global map by the teach odometry; vertices as the distance policy places them with
/// global_spacing_m, each holding the global map cut to the submap radius around it (GV3).
enum class SubmapPolicyKind { kSimilarity, kDistance, kGlobal };

inline const char* to_string(SubmapPolicyKind k) {
  return k == SubmapPolicyKind::kSimilarity ? "similarity" : k == SubmapPolicyKind::kDistance ? "distance" : "global";
}

struct TeachOptions {
  SubmapPolicyKind policy = SubmapPolicyKind::kSimilarity;
  SimilarityPolicy::Options similarity;  ///< tau 0.95, at most 2 m apart
  DistancePolicy::Options distance;      ///< 1.5 m / 30 deg
  VoxelSubmapOptions voxel;              ///< nu 0.5 m
  /// [m] half-side of the patches scored by the similarity policy; the radar's useful range.
  double similarity_radius_m = 70.0;
  /// [m/px] pixel of the patches: the smoothed scan reduced by means over factor x factor pixels,
  /// factor = max(1, round(this / its resolution)): 2 on RAS6 (0.1 m), the half resolution of
  /// SIM2; 4 on RAS3 (0.05 m), so that the score costs the same on both.
  double similarity_resolution_m = 0.2;
  OdometryNoise odometry_noise;          ///< edge covariance (E-Q)
  double global_spacing_m = 10.0;        ///< [m] kGlobal: vertex spacing (30 deg turns too)
};

/// What add_frame() did.
struct TeachStep {
  bool created = false;  ///< a vertex was added
  int vertex = -1;       ///< the active vertex after the frame (-1 before the first)
  /// SIM1 score against the active vertex (similarity policy; NaN otherwise or when not scored)
  double similarity = std::numeric_limits<double>::quiet_NaN();
};

template <typename Scalar = float>
class TeachMapBuilder {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;

  /// `sensor`: the canonical radar name stored in the map. Throws Error(kInvalidArgument) for
  /// options out of their domain.
  TeachMapBuilder(const std::string& sensor, const TeachOptions& options = {})
      : options_(options),
        similarity_policy_(options.similarity),
        distance_policy_(options.policy == SubmapPolicyKind::kGlobal
                             ? DistancePolicy::Options{options.global_spacing_m, options.distance.angle_deg}
                             : options.distance),
        edge_(options.odometry_noise),
        map_(sensor),
        global_(options.voxel.voxel_m) {
    options.voxel.validate();
    ensure(std::isfinite(options.similarity_radius_m) && options.similarity_radius_m > 0 &&
               std::isfinite(options.similarity_resolution_m) && options.similarity_resolution_m > 0,
           ErrorCode::kInvalidArgument, "teach: the similarity radius and resolution must be positive");
    auto& a = map_.attributes();
    a["policy"] = to_string(options.policy);
    if (options.policy == SubmapPolicyKind::kSimilarity) {
      a["tau"] = std::to_string(options.similarity.tau);
      a["max_spacing_m"] = std::to_string(options.similarity.max_spacing_m);
    } else if (options.policy == SubmapPolicyKind::kGlobal) {
      a["global_spacing_m"] = std::to_string(options.global_spacing_m);
    } else {
      a["spacing_m"] = std::to_string(options.distance.spacing_m);
      a["angle_deg"] = std::to_string(options.distance.angle_deg);
    }
    a["voxel_m"] = std::to_string(options.voxel.voxel_m);
  }

  const TeachOptions& options() const { return options_; }
  /// The map so far (kGlobal: the vertices' cuts of the global map fused up to the last frame).
  const TopometricMap& map() const {
    if (global_dirty_) {
      for (const MapVertex& v : map_.vertices())
        map_.set_submap(v.id, global_.crop(v.T_map_vertex, options_.voxel.radius_m));
      global_dirty_ = false;
    }
    return map_;
  }
  TopometricMap& map() { return const_cast<TopometricMap&>(std::as_const(*this).map()); }

  /// Steps 1-4 for the frame DRO just produced.
  TeachStep add_frame(const OdometryFrame& frame, const DirectRadarOdometry<Scalar>& odometry) {
    return add_frame(frame, odometry.smoothed_scan(), odometry.T_map_first() * frame.T_first_curr);
  }

  /// Steps 1-4 with the smoothed scan M_k and the radar pose T_map_radar in its frame.
  TeachStep add_frame(const OdometryFrame& frame, const SmoothedScan<Scalar>& M,
                      const SE2<double>& T_map_radar) {
    TeachStep step;
    if (frames_++ > 0) edge_.add(frame.T_prev_curr);  // 1.
    step.vertex = map_.size() - 1;
    if (frame.failed() || M.empty()) return step;
    if (options_.policy == SubmapPolicyKind::kGlobal) {
      global_.add(VoxelSubmap::from_smoothed_scan(M, T_map_radar, options_.voxel), frame.T_first_curr);
      global_dirty_ = true;
    }
    bool create = map_.empty();  // 2.
    std::optional<SimilarityImage<Scalar>> patch;
    if (!create) {  // 3.
      if (options_.policy == SubmapPolicyKind::kSimilarity) {
        Vector2 centre;
        patch = similarity_patch(M, T_map_radar, options_, &centre);
        const Vector2 d = centre - active_centre_;
        step.similarity = active_patch_.energy > 0
                              ? similarity_score(active_patch_, *patch, SE2<Scalar>(Scalar(0), d))
                              : 0.0;
        create = similarity_policy_.should_create(step.similarity, edge_.T_vertex_current());
        if (create) {
          active_patch_ = std::move(*patch);
          active_centre_ = centre;
        }
      } else {  // kDistance, kGlobal
        create = distance_policy_.should_create(edge_.T_vertex_current());
      }
    } else if (options_.policy == SubmapPolicyKind::kSimilarity) {
      active_patch_ = similarity_patch(M, T_map_radar, options_, &active_centre_);
    }
    if (!create) return step;
    MapVertex v;  // 4.
    v.id = map_.size();
    v.time_us = frame.time_us;
    v.T_map_vertex = frame.T_first_curr;
    v.arclength_m = map_.empty() ? 0.0 : map_.vertices().back().arclength_m + edge_.distance();
    if (options_.policy != SubmapPolicyKind::kGlobal)  // kGlobal: cut from the fused map in map()
      v.submap = VoxelSubmap::from_smoothed_scan(M, T_map_radar, options_.voxel);
    map_.add_vertex(std::move(v));
    if (map_.size() > 1)
      map_.add_edge(MapEdge{map_.size() - 2, map_.size() - 1, edge_.T_vertex_current(), edge_.covariance()});
    edge_.reset();
    step.created = true;
    step.vertex = map_.size() - 1;
    return step;
  }

  /// Step 3's image: the patch of M around the radar at T_map_radar, reduced and blurred (SIM2);
  /// *centre its centre in M's frame.
  static SimilarityImage<Scalar> similarity_patch(const SmoothedScan<Scalar>& M, const SE2<double>& T_map_radar,
                                                  const TeachOptions& options, Vector2* centre) {
    const double res = M.options().resolution_m;
    const int factor = std::max(1, static_cast<int>(std::lround(options.similarity_resolution_m / res)));
    const int half = static_cast<int>(std::lround(options.similarity_radius_m / (factor * res)));
    return SimilarityImage<Scalar>::from_reduced(
        M.map_patch(T_map_radar.translation().cast<Scalar>(), half, factor, centre), factor * res);
  }

 private:
  TeachOptions options_;
  SimilarityPolicy similarity_policy_;
  DistancePolicy distance_policy_;
  EdgeAccumulator edge_;
  mutable TopometricMap map_;
  GlobalVoxelMap global_{1.0};
  mutable bool global_dirty_ = false;
  SimilarityImage<Scalar> active_patch_;
  Vector2 active_centre_ = Vector2::Zero();
  int frames_ = 0;
};

}  // namespace drtr
