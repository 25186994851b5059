// tests/test_smoothed_scan.cpp: DRO's smoothed scan (local map) M of ALGORITHMS.md section 2
// (drtr/odometry/smoothed_scan.hpp, (S1)-(S8)): point returns land where (U1) puts them (zero and
// moving state, Doppler, a non-identity pose), the first insert sets M = I_cart, the EMA arithmetic
// with the lazy scale and its renormalisation, exact recentring, the 3x3 blur and its rescaling,
// the samplers' derivatives against finite differences, wrap-around across 2 pi, agreement with an
// independent polar-to-Cartesian conversion, the real Boreas-RT RAS6 frame (with the tile skipping
// checked against the unskipped per-pixel reference), and input validation.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "drtr/core/cartesian_grid.hpp"
#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/io/polar_png.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/smoothed_scan.hpp"
#include "drtr/odometry/undistortion.hpp"
#include "test_data.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kRows = 400;
constexpr int kBins = 160;
constexpr double kRangeRes = 0.25;  // [m] coarser than the 0.1 m map pixels: returns span pixels
constexpr double kOffset = -0.31;   // [m]
constexpr int kFirst = 16;
constexpr int kLast = 150;

double range_of(double m) { return (m + 0.5) * kRangeRes + kOffset; }

template <typename Scalar>
double tol() {
  return std::is_same<Scalar, float>::value ? 2e-5 : 1e-10;
}

// A synthetic preprocessed scan of zeros with window [kFirst, kLast].
template <typename Scalar>
drtr::PreprocessedScan<Scalar> blank_scan() {
  drtr::PreprocessedScan<Scalar> s;
  s.image = drtr::ImageX<Scalar>::Zero(kRows, kBins);
  s.first_bin = kFirst;
  s.last_bin = kLast;
  s.min_range_m = range_of(kFirst);
  s.max_range_m = range_of(kLast);
  return s;
}

// Uniform azimuths 2 pi n / N over one 0.25 s revolution, one Doppler coefficient for all rows.
template <typename Scalar>
std::vector<drtr::AzimuthConstants<Scalar>> uniform_azimuths(double doppler = 0.0) {
  std::vector<drtr::AzimuthConstants<Scalar>> a;
  for (int n = 0; n < kRows; ++n)
    a.push_back(drtr::AzimuthConstants<Scalar>::make(2 * kPi * n / kRows, 0.25 * n / kRows,
                                                     doppler));
  return a;
}

template <typename Scalar>
drtr::SmoothedScanOptions small_options(double radius = 40.0) {
  drtr::SmoothedScanOptions o;
  o.radius_m = radius;
  o.recentre_distance_m = std::min(20.0, radius / 2);
  return o;
}

// Smooth positive intensities in [0, 1] over the window (deterministic, seeded phases).
template <typename Scalar>
void fill_smooth(drtr::PreprocessedScan<Scalar>& s, double phase) {
  for (int n = 0; n < kRows; ++n)
    for (int m = kFirst; m <= kLast; ++m) {
      const double a = 2 * kPi * n / kRows;
      const double v = 0.5 + 0.25 * std::sin(3 * a + phase) * std::cos(0.07 * m - phase) +
                       0.2 * std::sin(0.11 * m + 2 * a + 0.5 * phase);
      s.image(n, m) = static_cast<Scalar>(std::min(1.0, std::max(0.0, v)));
    }
}

// Map point of window pixel (i, j): window_centre() + window_grid().point(i, j), in double.
template <typename Scalar>
Eigen::Vector2d pixel_point(const drtr::SmoothedScan<Scalar>& map, int i, int j) {
  const auto c = map.window_centre();
  const auto g = map.window_grid();
  const double res = static_cast<double>(g.resolution);
  return Eigen::Vector2d(static_cast<double>(c[0]) - (i - g.half) * res,
                         static_cast<double>(c[1]) + (j - g.half) * res);
}

// Intensity-weighted centroid [m] of M over a (2k+1)^2 neighbourhood of map point p.
template <typename Scalar>
Eigen::Vector2d centroid_near(const drtr::SmoothedScan<Scalar>& map, const drtr::ImageX<Scalar>& M,
                              const Eigen::Vector2d& p, int k, double* mass = nullptr) {
  const auto g = map.window_grid();
  const Eigen::Matrix<Scalar, 2, 1> rel = p.cast<Scalar>() - map.window_centre();
  const auto px = g.pixel(rel);
  const int ic = static_cast<int>(std::lround(static_cast<double>(px[0])));
  const int jc = static_cast<int>(std::lround(static_cast<double>(px[1])));
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  double w = 0;
  for (int i = ic - k; i <= ic + k; ++i)
    for (int j = jc - k; j <= jc + k; ++j) {
      if (i < 0 || j < 0 || i >= g.size() || j >= g.size()) continue;
      const double v = static_cast<double>(M(i, j));
      sum += v * pixel_point(map, i, j);
      w += v;
    }
  if (mass) *mass = w;
  return w > 0 ? Eigen::Vector2d(sum / w) : Eigen::Vector2d(1e9, 1e9);
}

// I_cart of a scan at zero motion and identity pose, written independently: angle by atan2,
// fractional row linear in angle, bilinear with wrap, 0 outside [first, last].
template <typename Scalar>
double reference_polar(const drtr::PreprocessedScan<Scalar>& s, const Eigen::Vector2d& p) {
  const double r = p.norm();
  double a = std::atan2(p.y(), p.x());
  if (a < 0) a += 2 * kPi;
  const double row = a / (2 * kPi) * kRows;
  const double col = (r - kOffset) / kRangeRes - 0.5;
  if (!(col >= s.first_bin && col <= s.last_bin) || r > s.max_range_m) return 0.0;
  int n0 = static_cast<int>(std::floor(row));
  const double f = row - n0;
  n0 %= kRows;
  const int n1 = (n0 + 1) % kRows;
  int m0 = std::min(static_cast<int>(std::floor(col)), s.last_bin - 1);
  const double g = col - m0;
  auto I = [&](int n, int m) { return static_cast<double>(s.image(n, m)); };
  return (1 - f) * ((1 - g) * I(n0, m0) + g * I(n0, m0 + 1)) +
         f * ((1 - g) * I(n1, m0) + g * I(n1, m0 + 1));
}

template <typename Scalar>
class SmoothedScanTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(SmoothedScanTest, Scalars);

// 1. Point-like returns at zero state and identity pose land at (r cos a, r sin a); the first
// insert sets M = I_cart whatever beta_ema.
TYPED_TEST(SmoothedScanTest, PointReturnsAtZeroState) {
  using Scalar = TypeParam;
  auto scan = blank_scan<Scalar>();
  const int returns[][2] = {{0, 60}, {57, 100}, {133, 40}, {201, 130}, {250, 120}, {333, 75}};
  for (const auto& rm : returns) scan.image(rm[0], rm[1]) = Scalar(1);
  drtr::Undistortion<Scalar> h(uniform_azimuths<Scalar>());
  drtr::SmoothedScan<Scalar> map(small_options<Scalar>());
  EXPECT_TRUE(map.empty());
  map.insert(scan, h, drtr::SE2<Scalar>(), kRangeRes, kOffset);
  EXPECT_FALSE(map.empty());
  EXPECT_EQ(map.inserted(), 1);
  const drtr::ImageX<Scalar> M = map.map_image();
  const double res = map.options().resolution_m;
  for (const auto& rm : returns) {
    const double a = 2 * kPi * rm[0] / kRows;
    const double r = range_of(rm[1]);
    const Eigen::Vector2d expected(r * std::cos(a), r * std::sin(a));
    double mass = 0;
    const Eigen::Vector2d c = centroid_near(map, M, expected, 10, &mass);
    EXPECT_GT(mass, 1.0);
    EXPECT_LE(std::abs(c.x() - expected.x()), 0.5 * res) << rm[0] << " " << rm[1];
    EXPECT_LE(std::abs(c.y() - expected.y()), 0.5 * res) << rm[0] << " " << rm[1];
  }
  // M = I_cart (not beta_ema I_cart), against the independent conversion; the row fraction of
  // (S3) is taken along the chord between beams, which differs from the angle fraction by
  // O(dalpha^2): a few 1e-3 at most on these one-pixel returns.
  double max_diff = 0;
  double peak = 0;
  for (int i = 0; i < M.rows(); ++i)
    for (int j = 0; j < M.cols(); ++j) {
      const double ref = reference_polar(scan, pixel_point(map, i, j));
      max_diff = std::max(max_diff, std::abs(static_cast<double>(M(i, j)) - ref));
      peak = std::max(peak, static_cast<double>(M(i, j)));
    }
  EXPECT_LT(max_diff, 1e-2);
  EXPECT_GT(peak, 0.5);
}

// 2. Moving state with Doppler and a non-identity pose: each return lands at T_map_scan h(pixel)
// of the literal (U1). A sensor without alternating chirps (one Doppler sign), so that adjacent
// rows are not sheared against each other and the centroid of a return is its location.
TYPED_TEST(SmoothedScanTest, MovingStateWithDoppler) {
  using Scalar = TypeParam;
  drtr::SensorParameters sensor = drtr::sensor_parameters<drtr::RAS3>();
  sensor.range_resolution = kRangeRes;
  sensor.range_offset = kOffset;
  sensor.bins = kBins;
  sensor.azimuths = kRows;
  auto image = drtr::ScanImage<Scalar>::zeros(sensor, kRows, kBins);
  for (int n = 0; n < kRows; ++n) image.time_us[n] = 1632182400000000 + 625 * n;
  drtr::DopplerOptions doppler;
  doppler.beta = 0.0505;
  doppler.constant_chirp_sign = -1.0;
  const auto azimuths = drtr::azimuth_constants<Scalar>(image, doppler);
  drtr::Undistortion<Scalar> h(azimuths);
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  const Vector2 v(Scalar(10), Scalar(1));
  const Scalar w = Scalar(0.5);
  h.set_state(v, w);
  const drtr::SE2<Scalar> T = drtr::SE2<Scalar>::from_xytheta(Scalar(3), Scalar(-2), Scalar(0.4));

  auto scan = blank_scan<Scalar>();
  const int returns[][2] = {{20, 60}, {97, 100}, {160, 40}, {230, 130}, {310, 80}, {380, 110}};
  for (const auto& rm : returns) scan.image(rm[0], rm[1]) = Scalar(1);
  drtr::SmoothedScan<Scalar> map(small_options<Scalar>());
  map.insert(scan, h, T, kRangeRes, kOffset);
  const drtr::ImageX<Scalar> M = map.map_image();
  const double res = map.options().resolution_m;
  for (const auto& rm : returns) {
    const auto& az = azimuths[static_cast<std::size_t>(rm[0])];
    const Scalar alpha = static_cast<Scalar>(2 * kPi * image.encoder[rm[0]] / sensor.encoder_size);
    const Vector2 q = drtr::undistort_point_without_gyro<Scalar>(
        v, w, az.tau, alpha, static_cast<Scalar>(range_of(rm[1])), az.doppler);
    const Eigen::Vector2d expected = (T * q).template cast<double>();
    double mass = 0;
    const Eigen::Vector2d c = centroid_near(map, M, expected, 12, &mass);
    EXPECT_GT(mass, 1.0);
    EXPECT_LE(std::abs(c.x() - expected.x()), 0.5 * res) << rm[0] << " " << rm[1];
    EXPECT_LE(std::abs(c.y() - expected.y()), 0.5 * res) << rm[0] << " " << rm[1];
    // The peak of I_cart is 1 exactly at h(pixel): M sampled there is close to it.
    EXPECT_GT(static_cast<double>(map.map_value(expected.cast<Scalar>())), 0.5);
  }
}

// 2b. Alternating chirps at speed: adjacent rows measure the same wall 2 beta d^T v apart (2.2 m at
// 22 m/s straight ahead). (S3)-(S4) read each row at its own measured range, so between two rows
// the wall stays one return at its true range; one bin for both rows would show it twice, 1.1 m
// either side, at half the value.
TYPED_TEST(SmoothedScanTest, AlternatingChirpsAreNotSmearedBetweenRows) {
  using Scalar = TypeParam;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  drtr::SensorParameters sensor = drtr::sensor_parameters<drtr::RAS6>();
  sensor.range_resolution = kRangeRes;
  sensor.range_offset = kOffset;
  sensor.bins = kBins;
  sensor.azimuths = kRows;
  ASSERT_TRUE(sensor.alternating_chirp);
  auto image = drtr::ScanImage<Scalar>::zeros(sensor, kRows, kBins);
  for (int n = 0; n < kRows; ++n) {
    image.time_us[n] = 1632182400000000 + 625 * n;
    image.up_chirp[n] = static_cast<std::uint8_t>(n % 2);
  }
  drtr::Undistortion<Scalar> h(drtr::azimuth_constants<Scalar>(image));
  h.set_state(Vector2(Scalar(22), Scalar(0)), Scalar(0));
  // A wall 20 m ahead over rows 4-12: each row's return at the bin of 20 m plus its shift.
  auto scan = blank_scan<Scalar>();
  std::vector<double> true_range(kRows, 0.0);
  for (int n = 4; n <= 12; ++n) {
    const auto& row = h.row(n);
    const double shift = static_cast<double>(row.direction.dot(row.position - row.offset));
    const int m = static_cast<int>(std::lround((20.0 + shift - kOffset) / kRangeRes - 0.5));
    scan.image(n, m) = Scalar(1);
    true_range[static_cast<std::size_t>(n)] = range_of(m) - shift;
  }
  ASSERT_GT(std::abs(true_range[4] - true_range[5]), 0.0);
  drtr::SmoothedScan<Scalar> map(small_options<Scalar>());
  map.insert(scan, h, drtr::SE2<Scalar>(), kRangeRes, kOffset);
  for (int n = 4; n < 12; ++n) {
    // The profile along the ray half-way between rows n and n + 1.
    const auto& a = h.row(n);
    const auto& b = h.row(n + 1);
    const Eigen::Vector2d e = (0.5 * (a.direction + b.direction)).template cast<double>().normalized();
    const Eigen::Vector2d p = (0.5 * (a.position + b.position)).template cast<double>();
    double mass = 0, first = 0, second = 0;
    for (double r = 16.0; r <= 24.0; r += 0.02) {
      const double value = static_cast<double>(map.map_value((p + r * e).cast<Scalar>()));
      mass += value;
      first += value * r;
      second += value * r * r;
    }
    ASSERT_GT(mass, 0.0) << "row " << n;
    const double mean = first / mass, spread = std::sqrt(std::max(second / mass - mean * mean, 0.0));
    const double expected = 0.5 * (true_range[static_cast<std::size_t>(n)] + true_range[static_cast<std::size_t>(n + 1)]);
    EXPECT_NEAR(mean, expected, 0.15) << "row " << n;
    EXPECT_LT(spread, 0.3) << "row " << n << ": the wall is smeared along the beam";
  }
}

// 3. (S1): A then B gives (1 - b) A + b B; untouched pixels decay by (1 - b) per insert; the lazy
// scale and its renormalisation (crossed once within 120 inserts) are invisible.
TYPED_TEST(SmoothedScanTest, EmaArithmetic) {
  using Scalar = TypeParam;
  auto A = blank_scan<Scalar>();
  auto B = blank_scan<Scalar>();
  fill_smooth(A, 0.3);
  fill_smooth(B, 1.9);
  drtr::Undistortion<Scalar> h(uniform_azimuths<Scalar>());
  const auto opt = small_options<Scalar>(30.0);
  const double b = opt.beta_ema;
  const drtr::SE2<Scalar> I;
  // Far enough from the origin that the 10 m discs at the origin and at P do not meet.
  const drtr::SE2<Scalar> P = drtr::SE2<Scalar>::from_xytheta(Scalar(0), Scalar(25), Scalar(0));

  drtr::SmoothedScan<Scalar> only_a(opt), only_b(opt), map(opt);
  only_a.insert(A, h, I, kRangeRes, kOffset);
  only_b.insert(B, h, I, kRangeRes, kOffset);
  map.insert(A, h, I, kRangeRes, kOffset);
  map.insert(B, h, I, kRangeRes, kOffset);
  const auto Ma = only_a.map_image(), Mb = only_b.map_image(), M = map.map_image();
  const double err = (M.template cast<double>() - ((1 - b) * Ma.template cast<double>() +
                                                   b * Mb.template cast<double>()))
                         .cwiseAbs()
                         .maxCoeff();
  EXPECT_LT(err, 10 * tol<Scalar>());
  EXPECT_GT(static_cast<double>(M.maxCoeff()), 0.5);

  // Now a small B (within 10 m) away from a small A, 120 times: the A disc decays by
  // (1 - b)^120, the B disc converges to B.
  auto small_a = A, small_b = B;
  small_a.image.rightCols(kBins - 40).setZero();
  small_b.image.rightCols(kBins - 40).setZero();
  drtr::SmoothedScan<Scalar> decay(opt), b_at_p(opt), only_small_a(opt);
  only_small_a.insert(small_a, h, I, kRangeRes, kOffset);
  decay.insert(small_a, h, I, kRangeRes, kOffset);
  b_at_p.insert(small_b, h, P, kRangeRes, kOffset);
  const auto A0 = decay.map_image();
  const int inserts = 120;
  for (int k = 0; k < inserts; ++k) decay.insert(small_b, h, P, kRangeRes, kOffset);
  EXPECT_EQ(decay.inserted(), inserts + 1);
  ASSERT_EQ((decay.window_centre() - b_at_p.window_centre()).norm(), Scalar(0));
  // The window recentred on P when B first came; compare A through map points.
  const double factor = std::pow(1 - b, inserts);
  const auto Mk = decay.map_image();
  const auto MbP = b_at_p.map_image();
  const double res = opt.resolution_m;
  double worst_a = 0, worst_b = 0, a_max = 0;
  const auto g = decay.window_grid();
  for (int i = 0; i < Mk.rows(); ++i)
    for (int j = 0; j < Mk.cols(); ++j) {
      const Eigen::Vector2d p = pixel_point(decay, i, j);
      // The pixel of A0 at the same map point (A0's window is centred on the origin).
      const int ia = static_cast<int>(std::lround(g.center() - p.x() / res));
      const int ja = static_cast<int>(std::lround(g.center() + p.y() / res));
      const bool in_a = ia >= 0 && ja >= 0 && ia < g.size() && ja < g.size();
      const double a0 = in_a ? static_cast<double>(A0(ia, ja)) : 0.0;
      const double mk = static_cast<double>(Mk(i, j));
      if (a0 > 0) {
        worst_a = std::max(worst_a, std::abs(mk / factor - a0));
        a_max = std::max(a_max, a0);
      } else {
        worst_b = std::max(worst_b, std::abs(mk - static_cast<double>(MbP(i, j))));
      }
    }
  EXPECT_GT(a_max, 0.5);
  const bool is_float = std::is_same<Scalar, float>::value;
  EXPECT_LT(worst_a, is_float ? 1e-3 : 1e-9);
  EXPECT_LT(worst_b, is_float ? 1e-5 : 1e-10);
  // Mbar decays the same way.
  const Eigen::Vector2d probe(6.0 * std::cos(1.0), 6.0 * std::sin(1.0));
  Scalar v0, vk;
  EXPECT_TRUE(only_small_a.sample(probe.cast<Scalar>(), v0));
  EXPECT_GT(static_cast<double>(v0), 0.1);
  EXPECT_TRUE(decay.sample(probe.cast<Scalar>(), vk));
  EXPECT_NEAR(static_cast<double>(vk) / factor, static_cast<double>(v0), is_float ? 1e-3 : 1e-9);

  // beta_ema = 1: every insert replaces M.
  drtr::SmoothedScanOptions one = opt;
  one.beta_ema = 1.0;
  drtr::SmoothedScan<Scalar> replace(one);
  replace.insert(A, h, I, kRangeRes, kOffset);
  replace.insert(B, h, I, kRangeRes, kOffset);
  EXPECT_LT((replace.map_image() - Mb).cwiseAbs().maxCoeff(), Scalar(tol<Scalar>()));
  EXPECT_LT((replace.blurred_image() - only_b.blurred_image()).cwiseAbs().maxCoeff(),
            Scalar(tol<Scalar>()));

  // reset() forgets everything.
  map.reset();
  EXPECT_TRUE(map.empty());
  EXPECT_EQ(map.map_image().cwiseAbs().maxCoeff(), Scalar(0));
  EXPECT_EQ(map.blurred_image().cwiseAbs().maxCoeff(), Scalar(0));
}

// (S1') and (S9): a pixel no scan covered before takes the new scan's value; the map remembers
// what was covered, through recentring, and reset() forgets it.
TYPED_TEST(SmoothedScanTest, UnseenPixelsTakeTheScanAndCoverageIsRemembered) {
  using Scalar = TypeParam;
  auto A = blank_scan<Scalar>();
  auto B = blank_scan<Scalar>();
  fill_smooth(A, 0.3);
  fill_smooth(B, 1.9);
  drtr::Undistortion<Scalar> h(uniform_azimuths<Scalar>());
  auto opt = small_options<Scalar>(60.0);
  const double b = opt.beta_ema, reach = A.max_range_m;
  const drtr::SE2<Scalar> I;
  const drtr::SE2<Scalar> P = drtr::SE2<Scalar>::from_xytheta(Scalar(0), Scalar(15), Scalar(0));
  auto reference = opt;
  reference.fill_unseen = false;
  drtr::SmoothedScan<Scalar> map(opt), ema(reference), only_a(opt), only_b(opt);
  for (auto* m : {&map, &ema}) {
    m->insert(A, h, I, kRangeRes, kOffset);
    m->insert(B, h, P, kRangeRes, kOffset);
  }
  only_a.insert(A, h, I, kRangeRes, kOffset);
  only_b.insert(B, h, P, kRangeRes, kOffset);
  // M at a map point: the nearest pixel of the map's window.
  auto value_at = [](const drtr::SmoothedScan<Scalar>& m, const Eigen::Vector2d& q) {
    const auto g = m.window_grid();
    const auto c = m.window_centre();
    const double res = static_cast<double>(g.resolution);
    const int i = static_cast<int>(std::lround(g.half - (q.x() - static_cast<double>(c[0])) / res));
    const int j = static_cast<int>(std::lround(g.half + (q.y() - static_cast<double>(c[1])) / res));
    return static_cast<double>(m.map_image()(i, j));
  };
  const Eigen::Vector2d origin_p(0.0, 15.0);
  int only_b_points = 0, both_points = 0;
  for (double x = -35; x <= 35; x += 1.3)
    for (double y = -20; y <= 50; y += 1.3) {
      const Eigen::Vector2d q(x, y);
      const double da = q.norm(), db = (q - origin_p).norm();
      const double mb = value_at(only_b, q), ma = value_at(only_a, q);
      if (db < reach - 1 && da > reach + 1 && da > 5 && db > 5) {
        ++only_b_points;
        EXPECT_NEAR(value_at(map, q), mb, 10 * tol<Scalar>()) << "first sight at " << x << ", " << y;
        EXPECT_NEAR(value_at(ema, q), b * mb, 10 * tol<Scalar>()) << "(S1) at " << x << ", " << y;
      } else if (db < reach - 1 && da < reach - 1 && da > 5 && db > 5) {
        ++both_points;
        EXPECT_NEAR(value_at(map, q), (1 - b) * ma + b * mb, 10 * tol<Scalar>());
      }
      const Eigen::Matrix<Scalar, 2, 1> qs = q.cast<Scalar>();
      if (da < reach - 0.3 || db < reach - 0.3) {
        EXPECT_TRUE(map.covered(qs)) << x << ", " << y;
      }
      if (da > reach + 0.3 && db > reach + 0.3) {
        EXPECT_FALSE(map.covered(qs)) << x << ", " << y;
      }
    }
  EXPECT_GT(only_b_points, 20);
  EXPECT_GT(both_points, 20);

  // Recentring moves the flags with the content: 30 m on, A's disc is still covered.
  using V2 = Eigen::Matrix<Scalar, 2, 1>;
  const drtr::SE2<Scalar> far = drtr::SE2<Scalar>::from_xytheta(Scalar(0), Scalar(30), Scalar(0));
  auto empty = blank_scan<Scalar>();
  map.insert(empty, h, far, kRangeRes, kOffset);
  ASSERT_NE(map.window_centre()[1], Scalar(0));
  EXPECT_TRUE(map.covered(V2(Scalar(0), Scalar(-20))));   // A's disc
  EXPECT_TRUE(map.covered(V2(Scalar(0), Scalar(60))));    // the new one
  EXPECT_FALSE(map.covered(V2(Scalar(35), Scalar(-20))));  // none, inside the window
  EXPECT_FALSE(map.covered(V2(Scalar(1000), Scalar(0))));  // outside the window
  map.reset();
  EXPECT_FALSE(map.covered(V2(Scalar(0), Scalar(0))));
}

// 4. Recentring: drive 60 m in steps (blank scans, so only decay and shifts act); content stays at
// the same map points, exactly, and exposed pixels are 0.
TYPED_TEST(SmoothedScanTest, RecentringKeepsContentAtMapPoints) {
  using Scalar = TypeParam;
  auto A = blank_scan<Scalar>();
  fill_smooth(A, 0.7);
  A.image.rightCols(kBins - 51).setZero();  // content within 12.4 m of the first origin
  const auto blank = blank_scan<Scalar>();
  drtr::Undistortion<Scalar> h(uniform_azimuths<Scalar>());
  drtr::SmoothedScanOptions opt;
  opt.radius_m = 25.0;
  opt.recentre_distance_m = 5.0;
  const double b = opt.beta_ema;
  const double res = opt.resolution_m;
  for (const Eigen::Vector2d& dir : {Eigen::Vector2d(1, 0), Eigen::Vector2d(-0.6, 0.8)}) {
    drtr::SmoothedScan<Scalar> map(opt);
    map.insert(A, h, drtr::SE2<Scalar>(), kRangeRes, kOffset);
    const auto M0 = map.map_image();
    const auto B0 = map.blurred_image();
    const auto g = map.window_grid();
    int recentred = 0;
    Eigen::Vector2d last_centre = map.window_centre().template cast<double>();
    for (int k = 1; k <= 30; ++k) {
      const Eigen::Vector2d origin = 2.0 * k * dir;
      map.insert(blank, h,
                 drtr::SE2<Scalar>::from_xytheta(static_cast<Scalar>(origin.x()),
                                                 static_cast<Scalar>(origin.y()), Scalar(0.1 * k)),
                 kRangeRes, kOffset);
      const Eigen::Vector2d centre = map.window_centre().template cast<double>();
      EXPECT_LE((centre - origin).norm(), opt.recentre_distance_m + 1e-3);
      if ((centre - last_centre).norm() > 0) ++recentred;
      last_centre = centre;
      // The centre stays on the lattice of the first insert (multiples of res here).
      EXPECT_NEAR(centre.x() / res, std::round(centre.x() / res), 1e-3);
      EXPECT_NEAR(centre.y() / res, std::round(centre.y() / res), 1e-3);
      if (k != 6 && k != 18 && k != 30) continue;
      const double decay = std::pow(1 - b, k);
      const auto M = map.map_image();
      const auto Bk = map.blurred_image();
      double worst = 0, worst_blur = 0, moved_mass = 0;
      for (int i = 0; i < M.rows(); ++i)
        for (int j = 0; j < M.cols(); ++j) {
          const Eigen::Vector2d p = pixel_point(map, i, j);
          const int i0 = static_cast<int>(std::lround(g.center() - p.x() / res));
          const int j0 = static_cast<int>(std::lround(g.center() + p.y() / res));
          const bool in0 = i0 >= 0 && j0 >= 0 && i0 < g.size() && j0 < g.size();
          const double e = in0 ? decay * static_cast<double>(M0(i0, j0)) : 0.0;  // exposed: 0
          const double eb = in0 ? decay * static_cast<double>(B0(i0, j0)) : 0.0;
          worst = std::max(worst, std::abs(static_cast<double>(M(i, j)) - e));
          worst_blur = std::max(worst_blur, std::abs(static_cast<double>(Bk(i, j)) - eb));
          moved_mass += e;
        }
      EXPECT_LT(worst, decay * 1e-5) << k;
      EXPECT_LT(worst_blur, decay * 1e-5) << k;
      if (k == 30) {
        EXPECT_EQ(moved_mass, 0.0);  // 60 m away: everything left the 25 m window
        EXPECT_EQ(M.cwiseAbs().maxCoeff(), Scalar(0));
        EXPECT_EQ(Bk.cwiseAbs().maxCoeff(), Scalar(0));
      } else if (k == 6) {
        EXPECT_GT(moved_mass, 1.0);
        // The samplers see the same map points.
        const Eigen::Vector2d p(7.0 * dir.x() + 1.0, 7.0 * dir.y() - 1.0);
        EXPECT_NEAR(static_cast<double>(map.map_value(p.cast<Scalar>())) / decay,
                    reference_polar(A, p), 0.02);
      }
    }
    EXPECT_GE(recentred, 5);
  }
}

// 5. Mbar = blur(M) rescaled to max M (independent loop); sample()'s gradient against central
// finite differences inside a cell; sample_smooth's gradient = interpolated central differences,
// its Hessian against finite differences of that gradient.
TYPED_TEST(SmoothedScanTest, BlurAndDerivatives) {
  using Scalar = TypeParam;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;
  auto A = blank_scan<Scalar>();
  for (int n = 0; n < kRows; ++n)
    for (int m = kFirst; m <= kLast; ++m)
      if ((n * 7 + m * 3) % 11 == 0)
        A.image(n, m) = static_cast<Scalar>(0.3 + 0.7 * ((n + m) % 5) / 4.0);
  drtr::Undistortion<Scalar> h(uniform_azimuths<Scalar>());
  drtr::SmoothedScan<Scalar> map(small_options<Scalar>());
  const auto T = drtr::SE2<Scalar>::from_xytheta(Scalar(1.23), Scalar(-0.7), Scalar(0.3));
  map.insert(A, h, T, kRangeRes, kOffset);
  const Eigen::MatrixXd M = map.map_image().template cast<double>();
  const Eigen::MatrixXd Mbar = map.blurred_image().template cast<double>();
  const int S = static_cast<int>(M.rows());
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(S, S);
  const double k3[3] = {0.25, 0.5, 0.25};
  for (int i = 0; i < S; ++i)
    for (int j = 0; j < S; ++j)
      for (int a = -1; a <= 1; ++a)
        for (int c = -1; c <= 1; ++c)
          if (i + a >= 0 && i + a < S && j + c >= 0 && j + c < S)
            G(i, j) += k3[a + 1] * k3[c + 1] * M(i + a, j + c);
  ASSERT_GT(G.maxCoeff(), 0.0);
  G *= M.maxCoeff() / G.maxCoeff();
  EXPECT_LT((Mbar - G).cwiseAbs().maxCoeff(), 10 * tol<Scalar>());
  EXPECT_NEAR(Mbar.maxCoeff(), M.maxCoeff(), 10 * tol<Scalar>());

  const double res = map.options().resolution_m;
  const auto grid = map.window_grid();
  // [m] steps that stay inside the cell (probes are >= 0.02 m from its edges).
  const double eps = std::is_same<Scalar, float>::value ? 1e-2 : 1e-6;
  const double gtol = std::is_same<Scalar, float>::value ? 2e-3 : 1e-7;
  auto mbar_at = [&](int i, int j) {
    return (i < 0 || j < 0 || i >= S || j >= S) ? 0.0 : Mbar(i, j);
  };
  int checked = 0;
  for (int t = 0; t < 400; ++t) {
    // Points inside cells (fractions in [0.2, 0.8]) near the content, 4..36 m from the origin.
    const double ang = 0.0157 * t * 3.7;
    const double r = 4.0 + 32.0 * ((t * 37) % 100) / 100.0;
    const Eigen::Vector2d raw(1.23 + r * std::cos(ang), -0.7 + r * std::sin(ang));
    const auto px = grid.pixel((raw.cast<Scalar>() - map.window_centre()).eval());
    const double fi = std::floor(static_cast<double>(px[0])) + 0.2 + 0.6 * ((t * 13) % 10) / 10.0;
    const double fj = std::floor(static_cast<double>(px[1])) + 0.2 + 0.6 * ((t * 7) % 10) / 10.0;
    const Eigen::Vector2d p =
        map.window_centre().template cast<double>() +
        Eigen::Vector2d(-(fi - grid.half) * res, (fj - grid.half) * res);
    Scalar value;
    Vector2 grad;
    ASSERT_TRUE(map.sample(p.cast<Scalar>(), value, &grad));
    // Independent bilinear value.
    const int i0 = static_cast<int>(std::floor(fi)), j0 = static_cast<int>(std::floor(fj));
    const double u = fi - i0, v = fj - j0;
    const double bil = (1 - u) * ((1 - v) * Mbar(i0, j0) + v * Mbar(i0, j0 + 1)) +
                       u * ((1 - v) * Mbar(i0 + 1, j0) + v * Mbar(i0 + 1, j0 + 1));
    EXPECT_NEAR(static_cast<double>(value), bil, 10 * tol<Scalar>());
    for (int d = 0; d < 2; ++d) {
      Eigen::Vector2d dp = Eigen::Vector2d::Zero();
      dp[d] = eps;
      Scalar vp, vm;
      map.sample((p + dp).cast<Scalar>(), vp);
      map.sample((p - dp).cast<Scalar>(), vm);
      const double fd = (static_cast<double>(vp) - static_cast<double>(vm)) / (2 * eps);
      EXPECT_NEAR(static_cast<double>(grad[d]), fd, gtol * std::max(1.0, std::abs(fd))) << t;
    }
    // sample_smooth: gradient = bilinear of central differences of Mbar (in x, y [1/m]).
    Scalar sv;
    Vector2 sg;
    Matrix2 H;
    ASSERT_TRUE(map.sample_smooth(p.cast<Scalar>(), sv, sg, H));
    EXPECT_EQ(sv, value);
    auto cd = [&](int i, int j) {
      return Eigen::Vector2d(-(mbar_at(i + 1, j) - mbar_at(i - 1, j)) / (2 * res),
                             (mbar_at(i, j + 1) - mbar_at(i, j - 1)) / (2 * res));
    };
    const Eigen::Vector2d expected_g = (1 - u) * ((1 - v) * cd(i0, j0) + v * cd(i0, j0 + 1)) +
                                       u * ((1 - v) * cd(i0 + 1, j0) + v * cd(i0 + 1, j0 + 1));
    EXPECT_LT((sg.template cast<double>() - expected_g).norm(),
              gtol * std::max(1.0, expected_g.norm()));
    Eigen::Matrix2d fdH;
    for (int d = 0; d < 2; ++d) {
      Eigen::Vector2d dp = Eigen::Vector2d::Zero();
      dp[d] = eps;
      Scalar s1;
      Vector2 gp, gm;
      Matrix2 h1;
      map.sample_smooth((p + dp).cast<Scalar>(), s1, gp, h1);
      map.sample_smooth((p - dp).cast<Scalar>(), s1, gm, h1);
      fdH.col(d) = (gp - gm).template cast<double>() / (2 * eps);
    }
    const Eigen::Matrix2d fdHs = 0.5 * (fdH + fdH.transpose());
    EXPECT_LT((H.template cast<double>() - fdHs).cwiseAbs().maxCoeff(),
              gtol * std::max(1.0, fdHs.cwiseAbs().maxCoeff()))
        << t << "\n" << H << "\n" << fdHs;
    EXPECT_EQ(H(0, 1), H(1, 0));
    if (grad.norm() > Scalar(0.5)) ++checked;
  }
  EXPECT_GT(checked, 50);  // most probes sit on content with real gradients

  // Outside the window: zeros and false.
  const Vector2 far(Scalar(1000), Scalar(0));
  Scalar value = Scalar(7);
  Vector2 grad(Scalar(1), Scalar(1)), sg(Scalar(1), Scalar(1));
  Matrix2 H = Matrix2::Ones();
  EXPECT_FALSE(map.sample(far, value, &grad));
  EXPECT_EQ(value, Scalar(0));
  EXPECT_EQ(grad.norm(), Scalar(0));
  EXPECT_FALSE(map.sample_smooth(far, value, sg, H));
  EXPECT_EQ(sg.norm(), Scalar(0));
  EXPECT_EQ(H.norm(), Scalar(0));
  EXPECT_EQ(map.map_value(far), Scalar(0));
}

// 6. Wrap-around: returns in the last and the first row show between them (across 2 pi).
TYPED_TEST(SmoothedScanTest, WrapAround) {
  using Scalar = TypeParam;
  drtr::Undistortion<Scalar> h(uniform_azimuths<Scalar>());
  const double dalpha = 2 * kPi / kRows;
  for (const bool both : {true, false}) {
    auto scan = blank_scan<Scalar>();
    for (int m = 55; m <= 75; ++m) {
      scan.image(0, m) = Scalar(1);
      if (both) scan.image(kRows - 1, m) = Scalar(1);
    }
    drtr::SmoothedScan<Scalar> map(small_options<Scalar>());
    map.insert(scan, h, drtr::SE2<Scalar>(), kRangeRes, kOffset);
    const auto M = map.map_image();
    int checked = 0;
    for (int i = 0; i < M.rows(); ++i)
      for (int j = 0; j < M.cols(); ++j) {
        const Eigen::Vector2d p = pixel_point(map, i, j);
        const double a = std::atan2(p.y(), p.x());  // in (-dalpha, 0): the wrap cell
        const double r = p.norm();
        if (!(a > -0.9 * dalpha && a < -0.1 * dalpha)) continue;
        if (!(r > range_of(58) && r < range_of(72))) continue;
        const double f = (a + dalpha) / dalpha;  // weight of row 0
        const double expected = both ? 1.0 : f;
        EXPECT_NEAR(static_cast<double>(M(i, j)), expected, both ? 1e-5 : 2e-3) << i << " " << j;
        ++checked;
      }
    EXPECT_GT(checked, 10);
  }
}

// 7. Agreement with drtr::polar_to_cartesian (core/cartesian_grid.hpp) on a smooth polar image
// at zero motion.
TYPED_TEST(SmoothedScanTest, AgreesWithBruteForceConversion) {
  using Scalar = TypeParam;
  drtr::SensorParameters sensor = drtr::sensor_parameters<drtr::RAS6>();
  sensor.range_resolution = kRangeRes;
  sensor.range_offset = kOffset;
  sensor.bins = kBins;
  auto image = drtr::ScanImage<Scalar>::zeros(sensor, kRows, kBins);
  auto scan = blank_scan<Scalar>();
  fill_smooth(scan, 2.4);
  image.intensity = scan.image;
  drtr::Undistortion<Scalar> h(uniform_azimuths<Scalar>());
  drtr::SmoothedScan<Scalar> map(small_options<Scalar>(30.0));
  map.insert(scan, h, drtr::SE2<Scalar>(), kRangeRes, kOffset);
  const auto M = map.map_image();
  const auto ref = drtr::polar_to_cartesian(image, map.window_grid(),
                                            static_cast<Scalar>(scan.max_range_m));
  ASSERT_EQ(ref.rows(), M.rows());
  double sum = 0, worst_inside = 0;
  int count = 0;
  for (int i = 0; i < M.rows(); ++i)
    for (int j = 0; j < M.cols(); ++j) {
      const double d = std::abs(static_cast<double>(M(i, j)) - static_cast<double>(ref(i, j)));
      const double r = pixel_point(map, i, j).norm();
      // Inside the first bin the reference blends with the zeros below the window; (S4) is 0.
      if (r < range_of(kFirst)) continue;
      sum += d;
      ++count;
      if (r > range_of(kFirst + 1) && r < range_of(kLast - 1))
        worst_inside = std::max(worst_inside, d);
    }
  EXPECT_LT(sum / count, 2e-4);
  EXPECT_LT(worst_inside, 2e-3);
  EXPECT_GT(static_cast<double>(M.maxCoeff()), 0.5);
}

// 8. The real Boreas-RT RAS6 frame: inserts; M non-negative, finite, max in (0, 1]; the skipping
// insert equals the unskipped per-pixel reference exactly; inserting the same scan again leaves M
// unchanged ((1 - b) I + b I = I).
TYPED_TEST(SmoothedScanTest, RealRas6Frame) {
  using Scalar = TypeParam;
  const drtr::ScanImagef raw = drtr::read_polar_png(drtr::test::real_ras6_frame());
  const drtr::ScanImage<Scalar> polar = raw.cast<Scalar>();
  const auto scan = drtr::preprocess_scan(polar);
  drtr::Undistortion<Scalar> h(drtr::azimuth_constants<Scalar>(polar));
  drtr::SmoothedScanOptions opt;
  opt.radius_m = 80.0;
  drtr::SmoothedScan<Scalar> map(opt);
  const auto T = drtr::SE2<Scalar>::from_xytheta(Scalar(0.42), Scalar(-0.17), Scalar(0.2));
  const double rr = polar.sensor.range_resolution, ro = polar.sensor.range_offset;
  map.insert(scan, h, T, rr, ro);
  const auto M = map.map_image();
  EXPECT_TRUE(M.allFinite());
  EXPECT_GE(static_cast<double>(M.minCoeff()), 0.0);
  EXPECT_GT(static_cast<double>(M.maxCoeff()), 0.0);
  EXPECT_LE(static_cast<double>(M.maxCoeff()), 1.0 + 1e-6);
  const auto Mbar = map.blurred_image();
  EXPECT_TRUE(Mbar.allFinite());
  EXPECT_GE(static_cast<double>(Mbar.minCoeff()), 0.0);
  EXPECT_NEAR(static_cast<double>(Mbar.maxCoeff()), static_cast<double>(M.maxCoeff()), 1e-6);

  drtr::detail::ScanToWindow<Scalar> reference;
  const auto centre = map.window_centre();
  const auto grid = map.window_grid();
  reference.prepare(scan, h, T, rr, ro, centre[0], centre[1], grid.resolution, grid.half);
  int mismatches = 0, nonzero = 0;
  for (int i = 0; i < M.rows(); i += 3)
    for (int j = 0; j < M.cols(); j += 3) {
      const Scalar expected = reference.value(i, j);
      if (expected != M(i, j)) ++mismatches;
      if (expected != Scalar(0)) ++nonzero;
    }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(nonzero, 1000);

  map.insert(scan, h, T, rr, ro);
  EXPECT_LT((map.map_image() - M).cwiseAbs().maxCoeff(), Scalar(10 * tol<Scalar>()));
}

// 9. Bad input: every error condition of insert() and every invalid option throws drtr::Error;
// a failed insert leaves the map as it was.
TYPED_TEST(SmoothedScanTest, BadInput) {
  using Scalar = TypeParam;
  auto bad_option = [](auto change) {
    drtr::SmoothedScanOptions o;
    o.radius_m = 10.0;
    o.recentre_distance_m = 2.0;
    change(o);
    try {
      drtr::SmoothedScan<Scalar> map(o);
    } catch (const drtr::Error& e) {
      EXPECT_EQ(e.code(), drtr::ErrorCode::kInvalidArgument);
      return std::string(e.what());
    }
    ADD_FAILURE() << "no error";
    return std::string();
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(bad_option([](auto& o) { o.resolution_m = 0; }).find("resolution_m"),
            std::string::npos);
  EXPECT_NE(bad_option([&](auto& o) { o.resolution_m = nan; }).find("resolution_m"),
            std::string::npos);
  EXPECT_NE(bad_option([](auto& o) { o.radius_m = -1; }).find("radius_m"), std::string::npos);
  EXPECT_NE(bad_option([](auto& o) { o.radius_m = 1e9; }).find("radius_m"), std::string::npos);
  EXPECT_NE(bad_option([](auto& o) { o.beta_ema = 0; }).find("beta_ema"), std::string::npos);
  EXPECT_NE(bad_option([](auto& o) { o.beta_ema = 1.5; }).find("beta_ema"), std::string::npos);
  EXPECT_NE(bad_option([](auto& o) { o.recentre_distance_m = -1; }).find("recentre_distance_m"),
            std::string::npos);
  EXPECT_NE(bad_option([](auto& o) { o.recentre_distance_m = 10; }).find("recentre_distance_m"),
            std::string::npos);

  drtr::SmoothedScanOptions o;
  o.radius_m = 10.0;
  o.recentre_distance_m = 2.0;
  drtr::SmoothedScan<Scalar> map(o);
  const auto good = blank_scan<Scalar>();
  drtr::Undistortion<Scalar> h(uniform_azimuths<Scalar>());
  const drtr::SE2<Scalar> I;
  auto throws = [&](const drtr::PreprocessedScan<Scalar>& s, const drtr::Undistortion<Scalar>& hh,
                    const drtr::SE2<Scalar>& T, double rr) {
    EXPECT_THROW(map.insert(s, hh, T, rr, kOffset), drtr::Error);
    EXPECT_TRUE(map.empty());
  };
  // Azimuth count mismatch.
  auto fewer = uniform_azimuths<Scalar>();
  fewer.pop_back();
  throws(good, drtr::Undistortion<Scalar>(fewer), I, kRangeRes);
  // Non-finite pose.
  const Scalar snan = std::numeric_limits<Scalar>::quiet_NaN();
  throws(good, h, drtr::SE2<Scalar>(Scalar(0), Eigen::Matrix<Scalar, 2, 1>(snan, Scalar(0))),
         kRangeRes);
  throws(good, h, drtr::SE2<Scalar>(snan, Eigen::Matrix<Scalar, 2, 1>::Zero()), kRangeRes);
  // Non-positive or non-finite range resolution.
  throws(good, h, I, 0.0);
  throws(good, h, I, -0.25);
  throws(good, h, I, nan);
  // Empty scan.
  throws(drtr::PreprocessedScan<Scalar>{}, h, I, kRangeRes);
  // Inconsistent scans.
  auto bad = good;
  bad.first_bin = 100;
  bad.last_bin = 90;
  throws(bad, h, I, kRangeRes);
  bad = good;
  bad.last_bin = kBins;
  throws(bad, h, I, kRangeRes);
  bad = good;
  bad.first_bin = -1;
  throws(bad, h, I, kRangeRes);
  bad = good;
  bad.max_range_m = nan;
  throws(bad, h, I, kRangeRes);
  bad = good;
  bad.image(3, 40) = snan;
  throws(bad, h, I, kRangeRes);
  // Still usable afterwards.
  EXPECT_NO_THROW(map.insert(good, h, I, kRangeRes, kOffset));
  EXPECT_EQ(map.inserted(), 1);
}

}  // namespace
