// drtr/map/global_voxel_map.hpp: the baseline of the method's comparison (issue 6, point 5 (c)):
// one global voxel map fused from the whole teach instead of submaps.
//
//   (GV1) every teach frame's voxel submap S_k (voxel_submap.hpp V1, at the frame's radar pose
//         T_map_k) is placed by the teach odometry: voxel v lands at p = T_map_k x_v, in the global
//         voxel (i, j) = (round(-p_x / nu), round(p_y / nu)) of the map frame (the grid convention
//         of voxel_submap.hpp with the map origin as its radar);
//   (GV2) each global voxel holds the mean of everything that landed in it.
//   (GV3) crop(T_map_vertex, radius): the global voxels within radius of the vertex, carried into
//         the vertex's radar frame and snapped to its grid (voxels landing together averaged):
//         a submap cut from the global map, for localizing against it locally.
// to_submap() gives it as one VoxelSubmap centred on the map origin.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <unordered_map>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/map/voxel_submap.hpp"

namespace drtr {

class GlobalVoxelMap {
 public:
  explicit GlobalVoxelMap(double voxel_m = VoxelSubmapOptions{}.voxel_m) : voxel_m_(voxel_m) {
    ensure(std::isfinite(voxel_m) && voxel_m > 0, ErrorCode::kInvalidArgument, "global map: voxel size > 0");
  }
  double voxel_size() const { return voxel_m_; }
  std::size_t size() const { return cells_.size(); }

  /// (GV1)-(GV2): adds the submap seen from T_map_radar. Throws Error(kInvalidArgument) beyond
  /// 30 km from the origin (the grid's reach).
  void add(const VoxelSubmap& S, const SE2<double>& T_map_radar) {
    for (const Voxel& v : S.voxels()) {
      const Eigen::Vector2d p = T_map_radar * S.centre(v);
      const long i = std::lround(-p.x() / voxel_m_), j = std::lround(p.y() / voxel_m_);
      ensure(std::labs(i) <= 30000 && std::labs(j) <= 30000, ErrorCode::kInvalidArgument,
             "global map: a voxel beyond 30000 voxels of the origin");
      Cell& c = cells_[key(i, j)];
      c.sum += v.intensity;
      ++c.count;
    }
  }

  /// (GV3), voxels in (i, j) order.
  VoxelSubmap crop(const SE2<double>& T_map_vertex, double radius_m) const {
    ensure(std::isfinite(radius_m) && radius_m >= voxel_m_, ErrorCode::kInvalidArgument,
           "global map: the crop radius must be at least a voxel");
    const SE2<double> T_vertex_map = T_map_vertex.inverse();
    const int half = static_cast<int>(std::floor(radius_m / voxel_m_));
    std::unordered_map<std::uint64_t, Cell> cut;
    for (const auto& [k, c] : cells_) {
      const int i = static_cast<int>(k >> 32) - kOffset, j = static_cast<int>(k & 0xffffffffu) - kOffset;
      const Eigen::Vector2d p = T_vertex_map * Eigen::Vector2d(-i * voxel_m_, j * voxel_m_);
      if (p.squaredNorm() > radius_m * radius_m) continue;
      Cell& d = cut[key(std::lround(-p.x() / voxel_m_), std::lround(p.y() / voxel_m_))];
      d.sum += c.sum / c.count;
      ++d.count;
    }
    return to_voxels(cut, half);
  }

  /// The fused map as one submap around the map origin, voxels in (i, j) order.
  VoxelSubmap to_submap() const { return to_voxels(cells_, -1); }

 private:
  static constexpr int kOffset = 1 << 20;
  struct Cell {
    double sum = 0;
    int count = 0;
  };
  static std::uint64_t key(long i, long j) {
    return (static_cast<std::uint64_t>(i + kOffset) << 32) | static_cast<std::uint64_t>(j + kOffset);
  }

  // Means of the cells as a submap; half < 0: the smallest that holds them.
  VoxelSubmap to_voxels(const std::unordered_map<std::uint64_t, Cell>& cells, int half_in) const {
    std::vector<Voxel> voxels;
    voxels.reserve(cells.size());
    int half = std::max(0, half_in);
    for (const auto& [k, c] : cells) {
      const int i = static_cast<int>(k >> 32) - kOffset, j = static_cast<int>(k & 0xffffffffu) - kOffset;
      if (half_in < 0) half = std::max({half, std::abs(i), std::abs(j)});
      if (std::abs(i) > half || std::abs(j) > half) continue;
      voxels.push_back({static_cast<std::int16_t>(i), static_cast<std::int16_t>(j),
                        static_cast<float>(c.sum / c.count)});
    }
    std::sort(voxels.begin(), voxels.end(),
              [](const Voxel& a, const Voxel& b) { return a.i != b.i ? a.i < b.i : a.j < b.j; });
    return VoxelSubmap(voxel_m_, half, std::move(voxels));
  }

  double voxel_m_;
  std::unordered_map<std::uint64_t, Cell> cells_;
};

}  // namespace drtr
