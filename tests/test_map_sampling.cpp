// The fast paths of teach's per-frame work against their literal definitions: the lattice
// sampling of the smoothed scan behind (V1) (SmoothedScan::map_lattice, VoxelSubmap), the
// grid-aligned map patch of (SIM2) (SmoothedScan::map_patch), the shifted-block numerator of
// (SIM1) for a pure translation, and the block-sum (SIM2) blur.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <vector>

#include "drtr/core/se2.hpp"
#include "drtr/io/polar_png.hpp"
#include "drtr/map/similarity.hpp"
#include "drtr/map/voxel_submap.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/smoothed_scan.hpp"
#include "drtr/odometry/undistortion.hpp"
#include "drtr/sim/random.hpp"
#include "test_data.hpp"

namespace drtr {
namespace {

// The real RAS6 frame inserted at a pose off the lattice (rotated, fractional offset), so the
// window centre and the scan are not aligned with the map axes.
const SmoothedScanf& real_map() {
  static const SmoothedScanf map = [] {
    const ScanImagef scan = read_polar_png(test::real_ras6_frame());
    const PreprocessedScan<float> pre = preprocess_scan(scan);
    SmoothedScanf m;
    m.insert(pre, Undistortion<float>(azimuth_constants<float>(scan)), SE2f(0.3f, Eigen::Vector2f(12.34f, -5.67f)),
             scan.sensor.range_resolution, scan.sensor.range_offset);
    return m;
  }();
  return map;
}

// M bilinear at map point p computed in double from map_image(): the reference without float
// rounding of the point (0 outside the window).
double exact_value(const SmoothedScanf& map, const ImageX<float>& m, const Eigen::Vector2d& p) {
  const double half = 0.5 * static_cast<double>(m.rows() - 1), res = map.options().resolution_m;
  const Eigen::Vector2d c = map.window_centre().cast<double>();
  const double fi = half - (p.x() - c.x()) / res, fj = half + (p.y() - c.y()) / res;
  if (!(fi >= 0 && fj >= 0 && fi <= 2 * half && fj <= 2 * half)) return 0.0;
  const int i0 = std::min(static_cast<int>(fi), static_cast<int>(m.rows()) - 2);
  const int j0 = std::min(static_cast<int>(fj), static_cast<int>(m.cols()) - 2);
  const double u = fi - i0, v = fj - j0;
  return (1 - u) * ((1 - v) * m(i0, j0) + v * m(i0, j0 + 1)) + u * ((1 - v) * m(i0 + 1, j0) + v * m(i0 + 1, j0 + 1));
}

// (V1) literally: every voxel within the radius, the mean of its k x k samples M(T p_ab), by
// map_value() on T p_ab rounded to float (as the per-sample implementation did) or exactly.
std::vector<Voxel> literal_voxels(const SmoothedScanf& map, const SE2d& T_map_radar, const VoxelSubmapOptions& o,
                                  bool exact) {
  const ImageX<float> m = exact ? map.map_image() : ImageX<float>();
  std::vector<Voxel> out;
  const int half = static_cast<int>(std::floor(o.radius_m / o.voxel_m));
  const int k = o.samples_per_side;
  const double nu = o.voxel_m, step = nu / k;
  for (int i = -half; i <= half; ++i)
    for (int j = -half; j <= half; ++j) {
      const double cx = -i * nu, cy = j * nu;
      if (cx * cx + cy * cy > o.radius_m * o.radius_m) continue;
      double sum = 0;
      for (int a = 0; a < k; ++a)
        for (int b = 0; b < k; ++b) {
          const Eigen::Vector2d p(cx + (a + 0.5) * step - 0.5 * nu, cy + (b + 0.5) * step - 0.5 * nu);
          sum += exact ? exact_value(map, m, T_map_radar * p) : map.map_value((T_map_radar * p).cast<float>());
        }
      out.push_back({static_cast<std::int16_t>(i), static_cast<std::int16_t>(j), static_cast<float>(sum / (k * k))});
    }
  return out;
}

TEST(MapSampling, LatticeEqualsMapValueAtItsPoints) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  const SmoothedScanf& map = real_map();
  sim::Rng rng(11);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::Vector2d origin(rng.uniform(-60, 60), rng.uniform(-60, 60));
    const double th = rng.uniform(-M_PI, M_PI);
    const Eigen::Vector2d dr = 0.23 * Eigen::Vector2d(std::cos(th), std::sin(th));
    const Eigen::Vector2d dc = 0.31 * Eigen::Vector2d(-std::sin(th), std::cos(th));
    ImageX<float> out(400, 300);
    map.map_lattice(origin, dr, dc, out);
    double worst = 0, peak = 0;
    int nonzero = 0;
    for (int c = 0; c < out.cols(); ++c)
      for (int r = 0; r < out.rows(); ++r) {
        const float ref = map.map_value((origin + r * dr + c * dc).cast<float>());
        worst = std::max(worst, std::abs(static_cast<double>(out(r, c)) - ref));
        peak = std::max(peak, static_cast<double>(std::abs(ref)));
        nonzero += ref != 0;
      }
    EXPECT_GT(nonzero, 100) << trial;
    // map_value rounds the point to float (~1e-5 px at 100 m); the lattice does not.
    EXPECT_LE(worst, 1e-4 * peak) << trial;
  }
  // Points beyond the window are 0.
  ImageX<float> far(3, 3);
  map.map_lattice(Eigen::Vector2d(1e4, 0), Eigen::Vector2d(0.1, 0), Eigen::Vector2d(0, 0.1), far);
  EXPECT_EQ(far.cwiseAbs().maxCoeff(), 0.0f);
}

TEST(MapSampling, VoxelSubmapEqualsTheLiteralDefinition) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  const SmoothedScanf& map = real_map();
  sim::Rng rng(5);
  std::vector<SE2d> poses{SE2d(), SE2d(0.3, Eigen::Vector2d(12.34, -5.67))};
  for (int n = 0; n < 3; ++n)
    poses.emplace_back(rng.uniform(-M_PI, M_PI), Eigen::Vector2d(rng.uniform(-20, 20), rng.uniform(-20, 20)));
  // Against the exact reference to float rounding; against the float-rounded points of the
  // per-sample form up to that rounding (~1e-5 px per sample at 100 m, times M's slope).
  for (const bool exact : {true, false})
    for (const VoxelSubmapOptions& o : {VoxelSubmapOptions::on_road(), VoxelSubmapOptions::off_road()})
      for (const SE2d& T : poses) {
        const VoxelSubmap s = VoxelSubmap::from_smoothed_scan(map, T, o);
        const std::vector<Voxel> all = literal_voxels(map, T, o, exact);
        const double tolerance = exact ? 5e-6 : 5e-5;
        float peak = 0;
        for (const Voxel& v : all) peak = std::max(peak, v.intensity);
        ASSERT_GT(peak, 0.1f);
        // The same voxels in the same order (i, then j); only those at the threshold may differ.
        std::size_t at = 0;
        double worst = 0;
        for (const Voxel& v : all) {
          const bool kept = at < s.voxels().size() && s.voxels()[at].i == v.i && s.voxels()[at].j == v.j;
          if (kept) worst = std::max(worst, static_cast<double>(std::abs(s.voxels()[at++].intensity - v.intensity)));
          if (kept != (v.intensity > o.min_intensity)) {
            EXPECT_LT(std::abs(v.intensity - o.min_intensity), tolerance * peak) << "voxel " << v.i << ", " << v.j;
          }
        }
        EXPECT_EQ(at, s.voxels().size());
        EXPECT_GT(s.voxels().size(), 500u);
        EXPECT_LE(worst, tolerance * peak) << "nu " << o.voxel_m << (exact ? " exact" : " map_value");
      }
}

// SmoothedScan::map_patch against its definition on map_image(): the factor x factor means.
TEST(MapSampling, MapPatchIsTheMeanOfItsWindowPixels) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  const SmoothedScanf& map = real_map();
  const ImageX<float> m = map.map_image();
  const long size = m.rows(), wh = (size - 1) / 2;
  const double res = map.options().resolution_m;
  for (int factor : {1, 2, 3})
    for (const Eigen::Vector2f& p : {Eigen::Vector2f(12.3f, -5.6f), Eigen::Vector2f(140.0f, 20.0f),
                                     Eigen::Vector2f(-130.0f, -150.0f), Eigen::Vector2f(400.0f, 0.0f)}) {
      const int half = 120;
      Eigen::Vector2f centre;
      const ImageX<float> patch = map.map_patch(p, half, factor, &centre);
      ASSERT_EQ(patch.rows(), 2 * half + 1);
      // Window index of patch pixel (0, 0)'s first window pixel.
      const Eigen::Vector2f w = map.window_centre();
      const long i0 = std::lround(wh - (centre.x() - w.x()) / res - 0.5 * (factor - 1)) - factor * half;
      const long j0 = std::lround(wh + (centre.y() - w.y()) / res - 0.5 * (factor - 1)) - factor * half;
      EXPECT_LE(std::abs(centre.x() - p.x()), 0.5 * factor * res + 1e-4);
      double worst = 0;
      for (int c = 0; c < patch.cols(); ++c)
        for (int r = 0; r < patch.rows(); ++r) {
          double sum = 0;
          for (int a = 0; a < factor; ++a)
            for (int b = 0; b < factor; ++b) {
              const long i = i0 + factor * r + a, j = j0 + factor * c + b;
              if (i >= 0 && j >= 0 && i < size && j < size) sum += m(i, j);
            }
          worst = std::max(worst, std::abs(sum / (factor * factor) - patch(r, c)));
        }
      EXPECT_LE(worst, 1e-6) << "factor " << factor << " at " << p.transpose();
    }
}

// (SIM2) blur: the block-sum form against the per-pixel definition with zero padding.
TEST(MapSampling, BinomialBlurIsTheZeroPaddedKernel) {
  sim::Rng rng(2);
  for (int n : {1, 2, 7, 50}) {
    ImageX<double> m(n, n + 3);
    for (int c = 0; c < m.cols(); ++c)
      for (int r = 0; r < m.rows(); ++r) m(r, c) = rng.uniform(0, 1);
    const ImageX<double> out = detail::binomial_blur3(m);
    const double k[3] = {1, 2, 1};
    for (int c = 0; c < m.cols(); ++c)
      for (int r = 0; r < m.rows(); ++r) {
        double v = 0;
        for (int a = -1; a <= 1; ++a)
          for (int b = -1; b <= 1; ++b)
            if (r + a >= 0 && r + a < m.rows() && c + b >= 0 && c + b < m.cols())
              v += k[a + 1] * k[b + 1] * m(r + a, c + b) / 16;
        EXPECT_NEAR(out(r, c), v, 1e-14);
      }
  }
}

// (SIM1) for a pure translation: the shifted block products equal the per-pixel general path
// (forced through detail::similarity_numerator_general and through a 1e-12 rad rotation), for
// whole, half and arbitrary fractional pixel shifts, and shifts partly or wholly off the image.
TEST(MapSampling, TranslationScoreEqualsTheGeneralPath) {
  DRTR_REQUIRE_FILE(test::real_ras6_frame());
  const SmoothedScanf& map = real_map();
  Eigen::Vector2f ci, cj;
  const double res = map.options().resolution_m;
  const auto M_i = SimilarityImage<float>::from_reduced(map.map_patch(Eigen::Vector2f(12.3f, -5.6f), 175, 2, &ci), 2 * res);
  const auto M_j = SimilarityImage<float>::from_reduced(map.map_patch(Eigen::Vector2f(14.1f, -4.9f), 175, 2, &cj), 2 * res);
  sim::Rng rng(9);
  std::vector<Eigen::Vector2f> shifts{cj - ci, Eigen::Vector2f::Zero(), Eigen::Vector2f(0.1f, -0.3f),
                                      Eigen::Vector2f(-20.0f, 35.0f), Eigen::Vector2f(69.9f, -69.7f),
                                      Eigen::Vector2f(75.0f, 0.0f), Eigen::Vector2f(0.0f, -200.0f)};
  for (int n = 0; n < 8; ++n) shifts.emplace_back(rng.uniform(-40, 40), rng.uniform(-40, 40));
  for (const Eigen::Vector2f& t : shifts) {
    const SE2f T(0.0f, t);
    const double fast = similarity_score(M_i, M_j, T);
    const double general = detail::similarity_numerator_general(M_i, M_j, T) / M_i.energy;
    const SE2d Td(1e-12, t.cast<double>());
    SimilarityImage<double> Di{M_i.pixels.cast<double>(), M_i.resolution_m, M_i.centre, M_i.energy};
    SimilarityImage<double> Dj{M_j.pixels.cast<double>(), M_j.resolution_m, M_j.centre, M_j.energy};
    const double rotated = similarity_score(Di, Dj, Td);
    const double translated = similarity_score(Di, Dj, SE2d(0.0, t.cast<double>()));
    EXPECT_NEAR(fast, general, 1e-5 * std::max(std::abs(general), 1e-3)) << t.transpose();
    EXPECT_NEAR(translated, rotated, 1e-9 * std::max(std::abs(rotated), 1e-3)) << t.transpose();
    if (std::abs(t.x()) > 71 || std::abs(t.y()) > 71) {
      EXPECT_EQ(fast, 0.0) << t.transpose();
    }
  }
  EXPECT_NEAR(similarity_score(M_i, M_i, SE2f()), 1.0, 1e-12);
  EXPECT_GT(similarity_score(M_i, M_j, SE2f(0.0f, cj - ci)), 0.5);
}

}  // namespace
}  // namespace drtr
