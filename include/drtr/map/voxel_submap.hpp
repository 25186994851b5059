// drtr/map/voxel_submap.hpp: a submap of the topometric map (ALGORITHMS.md section 3): the DRO
// smoothed scan at the frame where it is created, smoothed further and down-sampled to a regular
// voxel grid of size nu, with a compact binary encoding.
//
// The grid is centred on the radar at the submap's scan: voxel (i, j), |i|, |j| <= half, covers the
// square of side nu centred at x = -i nu, y = j nu in that radar frame (x forward, y right: the
// orientation of core/cartesian_grid.hpp, index 0 at the radar). Its intensity is the mean of the
// smoothed scan over that square, taken on a regular k x k lattice of points inside it:
//   (V1) S(i, j) = (1 / k^2) sum_{a, b = 0..k-1} M(T_map_radar p_ab),
//        p_ab = (-i nu + (a + 1/2) nu / k - nu / 2, j nu + (b + 1/2) nu / k - nu / 2),
// which is the further smoothing (a box filter of width nu) and the down-sampling at once. Only
// voxels with S > min_intensity within `radius` of the radar are kept (sparse).
//
// Encoding (little-endian, 6 bytes per voxel plus a 36-byte header and an 8-byte checksum):
//   "DRTRVOX1" | u32 version (1) | f64 nu [m] | i32 half | u32 count | f32 scale | u32 reserved |
//   count x (i16 i, i16 j, u16 q) | u64 FNV-1a of all the bytes before it,
//   (V2) q = round(65535 S / scale), scale = max S, so S is stored to 1/65535 of the submap's
//        maximum; decoding gives q scale / 65535.
// decode() checks the magic, version, sizes, index ranges and the checksum, and names the problem.
// Cost: (V1) samples M on one rotated lattice per voxel row (SmoothedScan::map_lattice, no SE2
// product per sample); at 0.5 m voxels about 7.9 ms for RAS6 (0.1 m map), 10.7 ms for RAS3
// (0.05 m map; bench_map BM_VoxelSubmapCreate_*), memory-bound on the window.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/odometry/smoothed_scan.hpp"

namespace drtr {

struct VoxelSubmapOptions {
  /// [m] nu. 0.5 on every sensor: ALGORITHMS.md's off-road value. Its on-road 1.0 m samples the
  /// live image (blurred by 0.3 m, DRL) too sparsely for the thin lines of walls seen at grazing
  /// incidence: the corridor world's lateral estimate followed the lateral offset by 20 mm per
  /// metre (0.5 m: 2.5 mm), and the structured and corridor repeats are more precise with 0.5 m
  /// (README, the localization tables), at 3-4 times the bytes per submap and about 1 ms more
  /// Gauss-Newton per frame.
  double voxel_m = 0.5;
  double radius_m = 70.0;      ///< [m] voxels whose centre is farther from the radar are not kept
  int samples_per_side = 4;    ///< k of (V1), >= 1
  double min_intensity = 1e-4; ///< voxels at or below are dropped

  /// The default with voxels of nu metres.
  static VoxelSubmapOptions with_voxel(double nu) {
    VoxelSubmapOptions o;
    o.voxel_m = nu;
    return o;
  }
  void validate() const {
    ensure(std::isfinite(voxel_m) && voxel_m > 0 && std::isfinite(radius_m) && radius_m >= voxel_m &&
               radius_m / voxel_m <= 30000 && samples_per_side >= 1 && std::isfinite(min_intensity),
           ErrorCode::kInvalidArgument,
           "voxel submap: voxel size > 0, radius >= voxel size (at most 30000 voxels), "
           "samples_per_side >= 1, finite min_intensity");
  }
};

struct Voxel {
  std::int16_t i = 0;  ///< x = -i nu
  std::int16_t j = 0;  ///< y = j nu
  float intensity = 0;
};

class VoxelSubmap {
 public:
  static constexpr std::uint32_t kVersion = 1;
  static constexpr std::size_t kHeaderBytes = 36;

  VoxelSubmap() = default;

  /// From voxels computed elsewhere (a fused global map, say). Throws Error(kInvalidArgument) for
  /// a bad voxel size or half, an index outside the grid or a non-finite or negative intensity.
  VoxelSubmap(double voxel_m, int half, std::vector<Voxel> voxels)
      : voxel_m_(voxel_m), half_(half), voxels_(std::move(voxels)) {
    ensure(std::isfinite(voxel_m) && voxel_m > 0 && half >= 0 && half <= 30000, ErrorCode::kInvalidArgument,
           "voxel submap: voxel size > 0 and 0 <= half <= 30000");
    for (const Voxel& v : voxels_)
      ensure(std::abs(v.i) <= half && std::abs(v.j) <= half && std::isfinite(v.intensity) && v.intensity >= 0,
             ErrorCode::kInvalidArgument, "voxel submap: a voxel outside the grid or with a bad intensity");
  }

  /// (V1) from the smoothed scan `map` (in its map frame) seen from the radar at T_map_radar.
  template <typename Scalar>
  static VoxelSubmap from_smoothed_scan(const SmoothedScan<Scalar>& map,
                                        const SE2<double>& T_map_radar,
                                        const VoxelSubmapOptions& options = {}) {
    options.validate();
    ensure(T_map_radar.translation().allFinite() && T_map_radar.unit_complex().allFinite(),
           ErrorCode::kInvalidArgument, "voxel submap: the radar pose is not finite");
    VoxelSubmap s;
    s.voxel_m_ = options.voxel_m;
    s.half_ = static_cast<int>(std::floor(options.radius_m / options.voxel_m));
    const int k = options.samples_per_side;
    const double nu = options.voxel_m, step = nu / k;
    const double r2 = options.radius_m * options.radius_m;
    // (V1) voxel row i at a time: the points p_ab of its voxels j in [-jmax, jmax] (those within
    // the radius) form one (2 jmax + 1) k x k lattice, b + k (j + jmax) along the rows of
    // `samples`, a along its columns (so consecutive samples are neighbours in the map: cache
    // friendly at any heading); T_map_radar maps it to a lattice of the map frame, which
    // SmoothedScan::map_lattice samples. Voxel j is then the mean of its k x k block.
    const Eigen::Matrix2d R = T_map_radar.rotation_matrix();
    const Eigen::Vector2d step_a = R * Eigen::Vector2d(step, 0), step_b = R * Eigen::Vector2d(0, step);
    ImageX<Scalar> samples;
    for (int i = -s.half_; i <= s.half_; ++i) {
      const double cx = -i * nu;
      int jmax = -1;  // the voxels of row i within the radius: |j| <= jmax
      while (jmax + 1 <= s.half_ && cx * cx + ((jmax + 1) * nu) * ((jmax + 1) * nu) <= r2) ++jmax;
      if (jmax < 0) continue;
      const Eigen::Vector2d p00(cx + 0.5 * step - 0.5 * nu, -jmax * nu + 0.5 * step - 0.5 * nu);
      samples.resize((2 * jmax + 1) * k, k);
      map.map_lattice(T_map_radar * p00, step_b, step_a, samples);
      for (int j = -jmax; j <= jmax; ++j) {
        const double sum = samples.block((j + jmax) * k, 0, k, k).template cast<double>().sum();
        const double mean = sum / (k * k);
        if (mean > options.min_intensity)
          s.voxels_.push_back({static_cast<std::int16_t>(i), static_cast<std::int16_t>(j),
                               static_cast<float>(mean)});
      }
    }
    return s;
  }

  double voxel_size() const { return voxel_m_; }
  int half() const { return half_; }
  const std::vector<Voxel>& voxels() const { return voxels_; }
  /// [m] centre of a voxel in the submap's radar frame.
  Eigen::Vector2d centre(const Voxel& v) const { return Eigen::Vector2d(-v.i * voxel_m_, v.j * voxel_m_); }
  /// Bytes of encode().
  std::size_t encoded_bytes() const { return kHeaderBytes + 6 * voxels_.size() + 8; }

  /// (V2): the compact binary form.
  std::vector<std::uint8_t> encode() const {
    float scale = 0;
    for (const Voxel& v : voxels_) scale = std::max(scale, v.intensity);
    std::vector<std::uint8_t> out;
    out.reserve(encoded_bytes());
    for (int c = 0; c < 8; ++c) out.push_back(static_cast<std::uint8_t>(kMagic[c]));
    put(out, kVersion);
    put(out, voxel_m_);
    put(out, static_cast<std::int32_t>(half_));
    put(out, static_cast<std::uint32_t>(voxels_.size()));
    put(out, scale);
    put(out, std::uint32_t{0});
    for (const Voxel& v : voxels_) {
      put(out, v.i);
      put(out, v.j);
      const double q = scale > 0 ? std::round(65535.0 * v.intensity / scale) : 0.0;
      put(out, static_cast<std::uint16_t>(std::min(65535.0, std::max(0.0, q))));
    }
    put(out, fnv1a(out.data(), out.size()));
    return out;
  }

  /// Inverse of encode(); `what` names the source in errors (a file name, say).
  static VoxelSubmap decode(const std::vector<std::uint8_t>& bytes, const std::string& what = "submap") {
    ensure(bytes.size() >= kHeaderBytes + 8, ErrorCode::kTruncated,
           what + ": " + std::to_string(bytes.size()) + " bytes, shorter than a submap header");
    ensure(std::memcmp(bytes.data(), kMagic, 8) == 0, ErrorCode::kFormat, what + ": not a drtr voxel submap");
    std::size_t at = 8;
    const auto version = get<std::uint32_t>(bytes, at);
    ensure(version == kVersion, ErrorCode::kFormat,
           what + ": submap version " + std::to_string(version) + ", this build reads " +
               std::to_string(kVersion));
    VoxelSubmap s;
    s.voxel_m_ = get<double>(bytes, at);
    s.half_ = get<std::int32_t>(bytes, at);
    const auto count = get<std::uint32_t>(bytes, at);
    const auto scale = get<float>(bytes, at);
    get<std::uint32_t>(bytes, at);
    ensure(std::isfinite(s.voxel_m_) && s.voxel_m_ > 0 && s.half_ >= 0 && s.half_ <= 30000 &&
               std::isfinite(scale) && scale >= 0,
           ErrorCode::kFormat, what + ": implausible header (voxel size, half or scale)");
    ensure(bytes.size() == kHeaderBytes + 6 * static_cast<std::size_t>(count) + 8,
           bytes.size() < kHeaderBytes + 6 * static_cast<std::size_t>(count) + 8 ? ErrorCode::kTruncated
                                                                               : ErrorCode::kFormat,
           what + ": " + std::to_string(count) + " voxels need " +
               std::to_string(kHeaderBytes + 6 * static_cast<std::size_t>(count) + 8) +
               " bytes, the data has " + std::to_string(bytes.size()));
    std::uint64_t stored = 0;
    std::memcpy(&stored, bytes.data() + bytes.size() - 8, 8);
    ensure(stored == fnv1a(bytes.data(), bytes.size() - 8), ErrorCode::kFormat,
           what + ": checksum mismatch (the submap is corrupted)");
    s.voxels_.resize(count);
    for (Voxel& v : s.voxels_) {
      v.i = get<std::int16_t>(bytes, at);
      v.j = get<std::int16_t>(bytes, at);
      v.intensity = static_cast<float>(get<std::uint16_t>(bytes, at) * static_cast<double>(scale) / 65535.0);
      ensure(std::abs(v.i) <= s.half_ && std::abs(v.j) <= s.half_, ErrorCode::kFormat,
             what + ": voxel index outside the grid");
    }
    return s;
  }

 private:
  static constexpr char kMagic[9] = "DRTRVOX1";

  // Byte order: the host's (little-endian on every platform drtr targets: x86-64, ARM).
  template <typename T>
  static void put(std::vector<std::uint8_t>& out, T value) {
    std::uint8_t b[sizeof(T)];
    std::memcpy(b, &value, sizeof(T));
    for (std::uint8_t byte : b) out.push_back(byte);
  }
  template <typename T>
  static T get(const std::vector<std::uint8_t>& in, std::size_t& at) {
    T value;
    std::memcpy(&value, in.data() + at, sizeof(T));
    at += sizeof(T);
    return value;
  }
  static std::uint64_t fnv1a(const std::uint8_t* p, std::size_t n) {
    std::uint64_t h = 1469598103934665603ULL;
    for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ULL;
    return h;
  }

  double voxel_m_ = 1.0;
  int half_ = 0;
  std::vector<Voxel> voxels_;
};

}  // namespace drtr
