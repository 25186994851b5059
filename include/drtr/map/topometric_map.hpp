// drtr/map/topometric_map.hpp: the topometric map of teach (ALGORITHMS.md section 3): a chain of
// vertices, one per submap, joined by edges carrying the relative pose from odometry.
//
// Vertex k: its voxel submap, the teach scan time, the radar pose T_map_k along the taught path
// (map frame = the radar at the first teach scan, as the odometry file) and the path length to it.
// Edge (a, b): T_a_b = T_map_a^-1 T_map_b integrated from the per-frame odometry between the two
// submaps, and its covariance in the tangent of T_a_b (order x, y, theta; right perturbation, the
// convention of core/se2.hpp). The covariance is accumulated frame by frame (EdgeAccumulator):
//   (E-ACC) T_a_(f+1) = T_a_f D_f,   Sigma_(f+1) = Ad(D_f^-1) Sigma_f Ad(D_f^-1)^T + Q_f,
// since T_a_f exp(xi_a) D_f exp(xi_f) = T_a_f D_f exp(Ad(D_f^-1) xi_a + xi_f); Q_f is a random-walk
// odometry noise over the frame's travel d_f = |t(D_f)| (OdometryNoise):
//   (E-Q)  Q_f = diag(st^2, st^2, sr^2) (d_f + d_min),
// st = translation_std_per_sqrt_m, sr = heading_std_per_sqrt_m. (DRO gives no covariance of its
// own: its cubic correlation objective is not a likelihood; the defaults match the odometry's
// drift on the simulator, a few tenths of a percent and deg per 100 m, with margin.)
//
// Queries: next(k) / previous(k) follow the edges; nearest_vertex_along_path(T, hint, query)
// chooses, among vertices within query.window_m of path length of the hint vertex and the hint's
// previous and next vertices (however far apart the policy placed them), the one that
// minimises |p_k - p|^2 + (heading_weight_m * angle(theta_k - theta))^2 (so that where the path
// passes the same place twice the one the robot is on is chosen); nearest_vertex(T) does so over
// the whole map.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/map/voxel_submap.hpp"

namespace drtr {

struct MapVertex {
  int id = 0;                  ///< index in the map, 0, 1, ...
  std::int64_t time_us = 0;    ///< [us] teach scan time (the PNG name) of the submap
  SE2<double> T_map_vertex;    ///< radar pose at time_us in the map frame
  double arclength_m = 0;      ///< [m] taught path length from vertex 0 to this one
  VoxelSubmap submap;          ///< in the vertex's radar frame
};

struct MapEdge {
  int from = 0;
  int to = 0;
  SE2<double> T_from_to;  ///< relative pose from odometry
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  ///< [m^2, m rad, rad^2] tangent of T_from_to
};

/// (E-Q): random-walk odometry noise per frame.
struct OdometryNoise {
  double translation_std_per_sqrt_m = 0.02;  ///< [m / sqrt(m)] st: 0.2 m after 100 m
  double heading_std_per_sqrt_m = 5e-4;      ///< [rad / sqrt(m)] sr: 0.29 deg after 100 m
  double min_distance_m = 0.01;              ///< [m] d_min: standing still still adds a little
  void validate() const {
    ensure(std::isfinite(translation_std_per_sqrt_m) && translation_std_per_sqrt_m >= 0 &&
               std::isfinite(heading_std_per_sqrt_m) && heading_std_per_sqrt_m >= 0 &&
               std::isfinite(min_distance_m) && min_distance_m >= 0,
           ErrorCode::kInvalidArgument, "odometry noise: the standard deviations and d_min must be >= 0");
  }
};

/// (E-ACC): the relative pose and covariance from the last vertex, frame by frame.
class EdgeAccumulator {
 public:
  explicit EdgeAccumulator(const OdometryNoise& noise = {}) : noise_(noise) { noise.validate(); }
  /// Restarts at a new vertex.
  void reset() {
    T_ = SE2<double>();
    covariance_.setZero();
    distance_ = 0;
  }
  /// Appends one frame's relative motion D_f (odometry T_prev_curr).
  void add(const SE2<double>& D) {
    ensure(D.translation().allFinite() && D.unit_complex().allFinite(), ErrorCode::kNumerical,
           "edge: the odometry motion is not finite");
    const Eigen::Matrix3d A = D.inverse().adjoint();
    const double d = D.translation().norm();
    const double w = d + noise_.min_distance_m;
    const double st2 = noise_.translation_std_per_sqrt_m * noise_.translation_std_per_sqrt_m * w;
    const double sr2 = noise_.heading_std_per_sqrt_m * noise_.heading_std_per_sqrt_m * w;
    covariance_ = A * covariance_ * A.transpose();
    covariance_.diagonal() += Eigen::Vector3d(st2, st2, sr2);
    T_ = T_ * D;
    distance_ += d;
  }
  const SE2<double>& T_vertex_current() const { return T_; }
  const Eigen::Matrix3d& covariance() const { return covariance_; }
  /// [m] path length since the vertex.
  double distance() const { return distance_; }

 private:
  OdometryNoise noise_;
  SE2<double> T_;
  Eigen::Matrix3d covariance_ = Eigen::Matrix3d::Zero();
  double distance_ = 0;
};

struct NearestVertexQuery {
  double window_m = 15.0;         ///< [m] path length either side of the hint vertex searched
  double heading_weight_m = 2.0;  ///< [m / rad] weight of the heading difference
};

class TopometricMap {
 public:
  TopometricMap() = default;
  /// `sensor`: the canonical radar name (SensorParameters::name) the map was taught with.
  explicit TopometricMap(std::string sensor) : sensor_(std::move(sensor)) {}

  const std::string& sensor() const { return sensor_; }
  /// Free-form provenance saved with the map (policy, its parameters, the teach sequence, ...).
  std::map<std::string, std::string>& attributes() { return attributes_; }
  const std::map<std::string, std::string>& attributes() const { return attributes_; }

  /// Appends vertex `v` (v.id must be size()). Throws Error(kInvalidArgument) for a wrong id, a
  /// non-finite pose or arclength, a time or arclength before the previous vertex's.
  int add_vertex(MapVertex v) {
    ensure(v.id == size(), ErrorCode::kInvalidArgument,
           "topometric map: vertex id " + std::to_string(v.id) + ", expected " + std::to_string(size()));
    ensure(finite(v.T_map_vertex) && std::isfinite(v.arclength_m) && v.arclength_m >= 0,
           ErrorCode::kInvalidArgument, "topometric map: vertex pose or arclength not finite");
    if (!vertices_.empty())
      ensure(v.time_us > vertices_.back().time_us && v.arclength_m >= vertices_.back().arclength_m,
             ErrorCode::kInvalidArgument,
             "topometric map: vertex " + std::to_string(v.id) +
                 " is not after the previous one in time and path length");
    vertices_.push_back(std::move(v));
    return vertices_.back().id;
  }
  /// Adds edge e between existing vertices. Throws Error(kInvalidArgument) for unknown or equal
  /// ends, a non-finite pose or a covariance that is not symmetric positive semi-definite.
  void add_edge(const MapEdge& e) {
    ensure(e.from >= 0 && e.from < size() && e.to >= 0 && e.to < size() && e.from != e.to,
           ErrorCode::kInvalidArgument,
           "topometric map: edge " + std::to_string(e.from) + " -> " + std::to_string(e.to) +
               " does not join two vertices of the map");
    ensure(finite(e.T_from_to) && e.covariance.allFinite() &&
               (e.covariance - e.covariance.transpose()).cwiseAbs().maxCoeff() <=
                   1e-12 * (1 + e.covariance.cwiseAbs().maxCoeff()) &&
               e.covariance.diagonal().minCoeff() >= 0,
           ErrorCode::kInvalidArgument,
           "topometric map: edge " + std::to_string(e.from) + " -> " + std::to_string(e.to) +
               " has a non-finite pose or a covariance that is not symmetric with a >= 0 diagonal");
    edges_.push_back(e);
  }

  int size() const { return static_cast<int>(vertices_.size()); }
  bool empty() const { return vertices_.empty(); }
  const std::vector<MapVertex>& vertices() const { return vertices_; }
  const std::vector<MapEdge>& edges() const { return edges_; }
  const MapVertex& vertex(int id) const {
    ensure(id >= 0 && id < size(), ErrorCode::kInvalidArgument,
           "topometric map: no vertex " + std::to_string(id) + " (the map has " +
               std::to_string(size()) + ")");
    return vertices_[static_cast<std::size_t>(id)];
  }

  /// Replaces the submap of vertex `id` (a map being fused while teaching).
  void set_submap(int id, VoxelSubmap submap) {
    vertex(id);
    vertices_[static_cast<std::size_t>(id)].submap = std::move(submap);
  }

  /// The vertex the first edge leaving `id` leads to (the next submap along a taught chain).
  std::optional<int> next(int id) const {
    vertex(id);
    for (const MapEdge& e : edges_)
      if (e.from == id) return e.to;
    return std::nullopt;
  }
  /// The vertex whose edge leads to `id` (the previous submap along a taught chain).
  std::optional<int> previous(int id) const {
    vertex(id);
    for (const MapEdge& e : edges_)
      if (e.to == id) return e.from;
    return std::nullopt;
  }

  /// [m] path length of the taught chain (arclength of the last vertex).
  double path_length() const { return vertices_.empty() ? 0.0 : vertices_.back().arclength_m; }
  /// Bytes of all submaps' encodings.
  std::size_t submap_bytes() const {
    std::size_t b = 0;
    for (const MapVertex& v : vertices_) b += v.submap.encoded_bytes();
    return b;
  }

  /// The vertex nearest to pose T_map_pose, among those within query.window_m of path length of
  /// vertex `hint`. Throws Error(kInvalidArgument) on an empty map, an unknown hint, a
  /// non-finite pose.
  int nearest_vertex_along_path(const SE2<double>& T_map_pose, int hint,
                                const NearestVertexQuery& query = {}) const {
    const double s0 = vertex(hint).arclength_m;
    ensure(query.window_m >= 0 && query.heading_weight_m >= 0, ErrorCode::kInvalidArgument,
           "nearest vertex: window and heading weight must be >= 0");
    // The hint's neighbours are always candidates, however far apart the policy placed them.
    double lo = s0 - query.window_m, hi = s0 + query.window_m;
    if (const auto p = previous(hint)) lo = std::min(lo, vertex(*p).arclength_m);
    if (const auto n = next(hint)) hi = std::max(hi, vertex(*n).arclength_m);
    return nearest(T_map_pose, lo, hi, query.heading_weight_m);
  }
  /// [m] distance from p to the taught path near vertex `around`: the polyline through the
  /// vertices up to `span` edges before and after it.
  double distance_to_path(const Eigen::Vector2d& p, int around, int span = 2) const {
    int first = around, last = around;
    for (int k = 0; k < span; ++k) {
      if (const auto q = previous(first)) first = *q;
      if (const auto n = next(last)) last = *n;
    }
    double best = (p - vertex(first).T_map_vertex.translation()).norm();
    for (int a = first; a != last;) {
      const int b = *next(a);
      const Eigen::Vector2d u = vertex(a).T_map_vertex.translation(), v = vertex(b).T_map_vertex.translation();
      const Eigen::Vector2d d = v - u;
      const double t = d.squaredNorm() > 0 ? std::clamp((p - u).dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
      best = std::min(best, (p - (u + t * d)).norm());
      a = b;
    }
    return best;
  }

  /// The vertex nearest to T_map_pose over the whole map (for a start without a known vertex).
  int nearest_vertex(const SE2<double>& T_map_pose, const NearestVertexQuery& query = {}) const {
    ensure(!vertices_.empty(), ErrorCode::kInvalidArgument, "nearest vertex: the map is empty");
    const double inf = std::numeric_limits<double>::infinity();
    return nearest(T_map_pose, -inf, inf, query.heading_weight_m);
  }

 private:
  static bool finite(const SE2<double>& T) {
    return T.translation().allFinite() && T.unit_complex().allFinite();
  }

  int nearest(const SE2<double>& T, double s_min, double s_max, double heading_weight_m) const {
    ensure(finite(T), ErrorCode::kInvalidArgument, "nearest vertex: the pose is not finite");
    int best = -1;
    double best_cost = std::numeric_limits<double>::infinity();
    for (const MapVertex& v : vertices_) {
      if (v.arclength_m < s_min || v.arclength_m > s_max) continue;
      const SE2<double> d = v.T_map_vertex.inverse() * T;
      const double a = heading_weight_m * d.angle();
      const double cost = (T.translation() - v.T_map_vertex.translation()).squaredNorm() + a * a;
      if (cost < best_cost) {
        best_cost = cost;
        best = v.id;
      }
    }
    return best;  // the window always holds the hint itself
  }

  std::string sensor_;
  std::map<std::string, std::string> attributes_;
  std::vector<MapVertex> vertices_;
  std::vector<MapEdge> edges_;
};

}  // namespace drtr
