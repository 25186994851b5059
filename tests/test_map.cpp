// tests/test_map.cpp: teach's building blocks (ALGORITHMS.md section 3): the similarity score
// (SIM1)-(SIM2) of drtr/map/similarity.hpp and the submap policies (POL1)-(POL2) of
// drtr/map/submap_policy.hpp, on synthetic images and pose streams.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/map/similarity.hpp"
#include "drtr/map/submap_policy.hpp"
#include "drtr/map/voxel_submap.hpp"
#include "drtr/io/polar_png.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/smoothed_scan.hpp"
#include "drtr/odometry/undistortion.hpp"
#include "test_data.hpp"
#include "drtr/sim/random.hpp"

namespace drtr {
namespace {

constexpr double kRes = 0.1;  // [m/px]
constexpr int kHalf = 200;    // 40.1 m square

// A smoothed-scan-like image seen from a radar at pose T_w_radar: Gaussian blobs (sigma 0.3 m)
// at fixed world points (a street-like scene: two walls of blobs and scattered ones).
ImageX<double> render(const std::vector<Eigen::Vector2d>& world_points, const SE2d& T_w_radar) {
  ImageX<double> image = ImageX<double>::Zero(2 * kHalf + 1, 2 * kHalf + 1);
  const SE2d T_radar_w = T_w_radar.inverse();
  const double s = 0.3;
  for (const Eigen::Vector2d& pw : world_points) {
    const Eigen::Vector2d p = T_radar_w * pw;
    const double r = kHalf - p.x() / kRes, c = kHalf + p.y() / kRes;
    for (int i = static_cast<int>(r) - 10; i <= static_cast<int>(r) + 10; ++i)
      for (int j = static_cast<int>(c) - 10; j <= static_cast<int>(c) + 10; ++j) {
        if (i < 0 || j < 0 || i > 2 * kHalf || j > 2 * kHalf) continue;
        const Eigen::Vector2d q(-(i - kHalf) * kRes, (j - kHalf) * kRes);
        image(i, j) += std::exp(-(q - p).squaredNorm() / (2 * s * s));
      }
  }
  return image;
}

std::vector<Eigen::Vector2d> scene() {
  sim::Rng rng(3);
  std::vector<Eigen::Vector2d> points;
  for (double x = -18; x <= 18; x += 1.1) {
    points.emplace_back(x, -6 + rng.uniform(-0.2, 0.2));
    points.emplace_back(x, 7 + rng.uniform(-0.2, 0.2));
  }
  for (int k = 0; k < 40; ++k) points.emplace_back(rng.uniform(-17, 17), rng.uniform(-17, 17));
  return points;
}

TEST(Similarity, IdenticalImageScoresOne) {
  const ImageX<double> m = render(scene(), SE2d());
  EXPECT_NEAR(similarity_score(m, m, SE2d(), kRes), 1.0, 1e-12);
  SimilarityOptions full;
  full.half_resolution = false;
  EXPECT_NEAR(similarity_score(m, m, SE2d(), kRes, full), 1.0, 1e-12);
  const ImageX<float> f = m.cast<float>();
  EXPECT_NEAR(similarity_score(f, f, SE2f(), kRes), 1.0, 1e-6);
}

// The radar moves away from the scene's first viewpoint: the image seen there (M_j) compared with
// the first one (M_i) at the identity pose, i.e. as if the odometry said "no motion".
TEST(Similarity, FallsMonotonicallyWithShiftAndRotation) {
  const auto points = scene();
  const ImageX<double> m_i = render(points, SE2d());
  double previous = 1.0 + 1e-12;
  for (double d : {0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.6}) {
    const double s = similarity_score(m_i, render(points, SE2d(0.0, Eigen::Vector2d(d, 0.5 * d))), SE2d(), kRes);
    EXPECT_LT(s, previous) << "shift " << d;
    previous = s;
  }
  EXPECT_LT(previous, 0.3);
  previous = 1.0 + 1e-12;
  for (double deg : {0.0, 0.5, 1.0, 2.0, 4.0, 8.0}) {
    const double s = similarity_score(m_i, render(points, SE2d(deg * M_PI / 180, Eigen::Vector2d::Zero())), SE2d(), kRes);
    EXPECT_LT(s, previous) << "rotation " << deg;
    previous = s;
  }
  EXPECT_LT(previous, 0.3);
}

// With the true relative pose the score comes back up: (SIM1) compares the images where the
// odometry says they overlap.
TEST(Similarity, TheOdometryPoseRealignsTheImages) {
  const auto points = scene();
  const ImageX<double> m_i = render(points, SE2d());
  const SE2d T_i_j(0.05, Eigen::Vector2d(1.2, -0.4));
  const ImageX<double> m_j = render(points, T_i_j);
  const double aligned = similarity_score(m_i, m_j, T_i_j, kRes);
  const double unaligned = similarity_score(m_i, m_j, SE2d(), kRes);
  EXPECT_GT(aligned, 0.9);
  EXPECT_LT(unaligned, 0.5 * aligned);
}

TEST(Similarity, ScaleInvarianceAndDocumentedSymmetry) {
  const auto points = scene();
  const ImageX<double> m_i = render(points, SE2d());
  const SE2d T_i_j(0.1, Eigen::Vector2d(0.7, 0.3));
  const ImageX<double> m_j = render(points, SE2d(0.1, Eigen::Vector2d(0.9, 0.2)));  // T off by ~0.2 m
  const double s = similarity_score(m_i, m_j, T_i_j, kRes);
  EXPECT_NEAR(similarity_score(ImageX<double>(3.5 * m_i), ImageX<double>(3.5 * m_j), T_i_j, kRes), s,
              1e-12 * s);
  // s_ij sum M_i^2 = s_ji sum M_j^2 (the numerator is symmetric), up to the bilinear resampling.
  SimilarityOptions full;
  full.half_resolution = false;
  const double s_ij = similarity_score(m_i, m_j, T_i_j, kRes, full);
  const double s_ji = similarity_score(m_j, m_i, T_i_j.inverse(), kRes, full);
  EXPECT_NEAR(s_ij * m_i.squaredNorm(), s_ji * m_j.squaredNorm(), 0.02 * s_ij * m_i.squaredNorm());
}

TEST(Similarity, RejectsBadInput) {
  const ImageX<double> m = render(scene(), SE2d());
  EXPECT_THROW(similarity_score(ImageX<double>(ImageX<double>::Zero(4, 5)), m, SE2d(), kRes), Error);
  EXPECT_THROW(similarity_score(ImageX<double>(ImageX<double>::Zero(4, 4)), m, SE2d(), kRes), Error);
  EXPECT_THROW(similarity_score(m, m, SE2d(), 0.0), Error);
  EXPECT_THROW(similarity_score(m, m, SE2d(std::nan(""), Eigen::Vector2d::Zero()), kRes), Error);
  ImageX<double> bad = m;
  bad(3, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(similarity_score(m, bad, SE2d(), kRes), Error);
  const ImageX<double> zero = ImageX<double>::Zero(m.rows(), m.cols());
  EXPECT_THROW(similarity_score(zero, m, SE2d(), kRes), Error);
  EXPECT_EQ(similarity_score(m, zero, SE2d(), kRes), 0.0);
}

// (POL2) on synthetic pose streams: a straight drive at 0.4 m per frame creates a submap every
// 4th frame (1.6 m >= 1.5 m); turning on the spot at 7 deg per frame, every 5th (35 deg >= 30).
TEST(SubmapPolicy, DistancePolicyOnPoseStreams) {
  const DistancePolicy policy;
  auto run = [&](const SE2d& step, int frames) {
    std::vector<int> created;
    SE2d T_submap_current;
    for (int k = 1; k <= frames; ++k) {
      T_submap_current = T_submap_current * step;
      if (policy.should_create(T_submap_current)) {
        created.push_back(k);
        T_submap_current = SE2d();
      }
    }
    return created;
  };
  EXPECT_EQ(run(SE2d(0.0, Eigen::Vector2d(0.4, 0.0)), 12), (std::vector<int>{4, 8, 12}));
  EXPECT_EQ(run(SE2d(7 * M_PI / 180, Eigen::Vector2d::Zero()), 10), (std::vector<int>{5, 10}));
  EXPECT_FALSE(policy.should_create(SE2d(0.5, Eigen::Vector2d(1.0, 1.0))));  // 1.41 m, 28.6 deg
  EXPECT_TRUE(policy.should_create(SE2d(0.0, Eigen::Vector2d(std::nan(""), 0.0))));
  EXPECT_THROW(DistancePolicy(DistancePolicy::Options{0.0, 30.0}), Error);
  EXPECT_THROW(DistancePolicy(DistancePolicy::Options{1.5, -1.0}), Error);
}

// (POL1) on a synthetic stream: the score falls as the radar leaves the active submap and is
// reset by each new one; a submap is due exactly when s < tau.
TEST(SubmapPolicy, SimilarityPolicyOnAScoreStream) {
  const SimilarityPolicy policy;  // tau 0.95
  const auto points = scene();
  std::vector<int> created;
  ImageX<double> active = render(points, SE2d());
  SE2d T_w_active;
  for (int k = 1; k <= 20; ++k) {
    const SE2d T_w_k(0.0, Eigen::Vector2d(0.05 * k, 0.0));
    // The odometry is "no motion" here, so the score measures how far the view has moved.
    const double s = similarity_score(active, render(points, T_w_k), SE2d(), kRes);
    if (policy.should_create(s)) {
      created.push_back(k);
      active = render(points, T_w_k);
      T_w_active = T_w_k;
    }
  }
  ASSERT_GE(created.size(), 2u);
  const int spacing = created[1] - created[0];
  for (std::size_t i = 1; i < created.size(); ++i) EXPECT_EQ(created[i] - created[i - 1], spacing);
  EXPECT_TRUE(policy.should_create(0.9499));
  EXPECT_FALSE(policy.should_create(0.95));
  EXPECT_TRUE(policy.should_create(std::nan("")));
  EXPECT_THROW(SimilarityPolicy(SimilarityPolicy::Options{0.0}), Error);
  EXPECT_THROW(SimilarityPolicy(SimilarityPolicy::Options{1.5}), Error);
}

// The real RAS6 frame inserted into a local map at the identity: the map every voxel test reads.
const SmoothedScanf& real_map() {
  static const SmoothedScanf map = [] {
    const ScanImagef scan = read_polar_png(test::real_ras6_frame());
    const PreprocessedScan<float> pre = preprocess_scan(scan);
    SmoothedScanf m;
    m.insert(pre, Undistortion<float>(azimuth_constants<float>(scan)), SE2f(),
             scan.sensor.range_resolution, scan.sensor.range_offset);
    return m;
  }();
  return map;
}

// (V1): each voxel is the mean of the smoothed scan over its square; compared with the mean of
// the map's own 0.1 m pixels strictly inside the square (an independent discretisation of the
// same mean).
TEST(VoxelSubmap, VoxelsAreMeansOfTheSmoothedScanOverTheirSquares) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  const SmoothedScanf& map = real_map();
  const VoxelSubmap s = VoxelSubmap::from_smoothed_scan(map, SE2d(), VoxelSubmapOptions::on_road());
  ASSERT_GT(s.voxels().size(), 500u);
  const ImageX<float> m = map.map_image();
  const CartesianGrid<float> grid = map.window_grid();
  const Eigen::Vector2f c = map.window_centre();
  double worst = 0;
  for (std::size_t n = 0; n < s.voxels().size(); n += 37) {
    const Voxel& v = s.voxels()[n];
    const Eigen::Vector2d centre = s.centre(v);
    EXPECT_LE(centre.norm(), 70.0 + 1e-9);
    EXPECT_GT(v.intensity, 0.0f);
    EXPECT_LE(v.intensity, 1.0f);
    double sum = 0;
    int count = 0;
    for (int i = 0; i < m.rows(); ++i)
      for (int j = 0; j < m.cols(); ++j) {
        const Eigen::Vector2d p = (c + grid.point(static_cast<float>(i), static_cast<float>(j))).cast<double>();
        if (std::abs(p.x() - centre.x()) < 0.5 && std::abs(p.y() - centre.y()) < 0.5) {
          sum += m(i, j);
          ++count;
        }
      }
    ASSERT_EQ(count, 81);  // pixel centres on the square's edges (+-0.5 m) are left out
    worst = std::max(worst, std::abs(sum / count - v.intensity));
  }
  EXPECT_LT(worst, 0.03);
  // Off-road voxels are half the size: more of them, and the same integral of the map (mean x
  // area summed over the voxels) up to the voxels dropped at the disc's edge.
  const VoxelSubmap fine = VoxelSubmap::from_smoothed_scan(map, SE2d(), VoxelSubmapOptions::off_road());
  EXPECT_GT(fine.voxels().size(), 2 * s.voxels().size());
  double coarse_integral = 0, fine_integral = 0;
  for (const Voxel& v : s.voxels()) coarse_integral += v.intensity * 1.0;
  for (const Voxel& v : fine.voxels()) fine_integral += v.intensity * 0.25;
  EXPECT_NEAR(fine_integral, coarse_integral, 0.03 * coarse_integral);
}

// A radar 5 m further forward (a whole number of voxels) sees the same voxels, 5 rows on.
TEST(VoxelSubmap, TheGridFollowsTheRadarPose) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  const VoxelSubmap at_origin = VoxelSubmap::from_smoothed_scan(real_map(), SE2d());
  const VoxelSubmap ahead = VoxelSubmap::from_smoothed_scan(real_map(), SE2d(0.0, Eigen::Vector2d(5, 0)));
  std::map<std::pair<int, int>, float> by_index;
  for (const Voxel& v : at_origin.voxels()) by_index[{v.i, v.j}] = v.intensity;
  int matched = 0;
  for (const Voxel& v : ahead.voxels()) {
    const auto it = by_index.find({v.i - 5, v.j});  // x = -i nu: 5 m forward is i - 5
    if (it == by_index.end()) continue;
    EXPECT_NEAR(v.intensity, it->second, 1e-6f);
    ++matched;
  }
  EXPECT_GT(matched, 400);
}

TEST(VoxelSubmap, EncodingRoundTripsAndReportsItsBytes) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  const VoxelSubmap s = VoxelSubmap::from_smoothed_scan(real_map(), SE2d());
  const std::vector<std::uint8_t> bytes = s.encode();
  EXPECT_EQ(bytes.size(), s.encoded_bytes());
  EXPECT_EQ(bytes.size(), VoxelSubmap::kHeaderBytes + 6 * s.voxels().size() + 8);
  const VoxelSubmap back = VoxelSubmap::decode(bytes);
  ASSERT_EQ(back.voxels().size(), s.voxels().size());
  EXPECT_EQ(back.voxel_size(), s.voxel_size());
  EXPECT_EQ(back.half(), s.half());
  float scale = 0;
  for (const Voxel& v : s.voxels()) scale = std::max(scale, v.intensity);
  for (std::size_t n = 0; n < s.voxels().size(); ++n) {
    EXPECT_EQ(back.voxels()[n].i, s.voxels()[n].i);
    EXPECT_EQ(back.voxels()[n].j, s.voxels()[n].j);
    EXPECT_NEAR(back.voxels()[n].intensity, s.voxels()[n].intensity, 0.5 * scale / 65535 + 1e-7);
  }
  EXPECT_EQ(back.encode(), bytes);  // decoding is exact on what was stored
}

TEST(VoxelSubmap, DamagedBytesAreRefusedWithTheirProblem) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  const std::vector<std::uint8_t> good = VoxelSubmap::from_smoothed_scan(real_map(), SE2d()).encode();
  auto refused = [](std::vector<std::uint8_t> bytes, ErrorCode code, const std::string& part) {
    try {
      VoxelSubmap::decode(bytes, "sub.bin");
      ADD_FAILURE() << "accepted: " << part;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), code) << e.what();
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("sub.bin"), std::string::npos) << e.what();
    }
  };
  refused({}, ErrorCode::kTruncated, "shorter than a submap header");
  refused(std::vector<std::uint8_t>(good.begin(), good.begin() + 47), ErrorCode::kTruncated, "bytes");
  refused(std::vector<std::uint8_t>(good.begin(), good.end() - 1), ErrorCode::kTruncated, "voxels need");
  auto bad_magic = good;
  bad_magic[0] = 'X';
  refused(bad_magic, ErrorCode::kFormat, "not a drtr voxel submap");
  auto bad_version = good;
  bad_version[8] = 2;
  refused(bad_version, ErrorCode::kFormat, "version 2");
  auto flipped = good;
  flipped[good.size() / 2] ^= 0x10;
  refused(flipped, ErrorCode::kFormat, "checksum");
  auto longer = good;
  longer.push_back(0);
  refused(longer, ErrorCode::kFormat, "voxels need");
  VoxelSubmapOptions bad;
  bad.voxel_m = 0;
  EXPECT_THROW(VoxelSubmap::from_smoothed_scan(real_map(), SE2d(), bad), Error);
  EXPECT_THROW(VoxelSubmap::from_smoothed_scan(real_map(), SE2d(std::nan(""), Eigen::Vector2d::Zero())), Error);
}

}  // namespace
}  // namespace drtr
