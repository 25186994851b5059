// The Doppler term of DRO (odometry/doppler_term.hpp): exact derivatives, the single-frame ego
// velocity on simulated RAS6 scans with known motion, the flag-to-sign mapping, the cases without
// Doppler information, the real Boreas-RT frame, and `drtr doppler`.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <type_traits>
#include <vector>

#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/io/polar_png.hpp"
#include "drtr/odometry/doppler_term.hpp"
#include "drtr/odometry/gyro_preintegration.hpp"
#include "drtr/odometry/odometry_problem.hpp"
#include "drtr/odometry/smoothed_scan.hpp"
#include "drtr/odometry/undistortion.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/sim/motion_state.hpp"
#include "drtr/sim/radar_model.hpp"
#include "drtr/sim/world_generator.hpp"
#include "test_data.hpp"

#ifdef DRTR_PROGRAM
#include <nlohmann/json.hpp>

#include "drtr/io/atomic_file.hpp"
#include "run_program.hpp"
#endif

namespace drtr {
namespace {

// The radar driving through the structured world from a point of its route with body velocity
// v [m/s] and yaw rate w [rad/s], both constant in the body frame: T(t) = T0 exp(t (v, w)).
sim::MotionFunction body_motion(const SE2d& T0, const Eigen::Vector2d& v, double w,
                                std::int64_t t0_us) {
  return [=](std::int64_t t_us) {
    const double dt = 1e-6 * static_cast<double>(t_us - t0_us);
    sim::MotionState s;
    s.time_us = t_us;
    s.T_world_radar = T0 * SE2d::exp(SE2d::Tangent(v.x() * dt, v.y() * dt, w * dt));
    s.velocity_radar = v;
    s.yaw_rate = w;
    return s;
  };
}

constexpr std::int64_t kStartUs = 1733239501859565LL;

// One simulated RAS6 scan of the structured world (seed 1) on its third route segment; the
// simulator stops at 80 m (the term uses 4-70 m) to keep the test fast. The single-frame error is
// scene-dependent (independent speckle in the two chirps): at 10 m/s forward it is 0.02-0.1 m/s
// over the route's segments 1-3 (0.04 m/s here), so 0.1 m/s is a tight bound, not a loose one.
ScanImagef simulated_scan(const Eigen::Vector2d& v, double w, std::uint32_t index) {
  const sim::World world = sim::make_world(sim::WorldKind::kStructured, 1);
  const Eigen::Vector2d a = world.route.at(2), b = world.route.at(3);
  const SE2d T0(std::atan2((b - a).y(), (b - a).x()), a + 0.4 * (b - a));
  sim::RadarModelOptions options;
  options.max_range = 80.0;
  sim::RadarSimulator radar(world, sensor_parameters<RAS6>(), options, 7);
  return radar.simulate_scan(kStartUs, body_motion(T0, v, w, kStartUs), index);
}

// The forward scan is used by several tests: simulate it once.
const ScanImagef& forward_scan() {
  static const ScanImagef scan = simulated_scan(Eigen::Vector2d(10.0, 0.0), 0.0, 0);
  return scan;
}

template <typename Scalar>
DopplerTerm<Scalar> term_of(const ScanImagef& raw, double up_chirp_sign = 1.0) {
  DopplerOptions doppler;
  doppler.up_chirp_sign = up_chirp_sign;
  return DopplerTerm<Scalar>(preprocess_scan(raw.cast<Scalar>()), raw, doppler);
}

// The term of the forward scan (devkit mapping), built once per Scalar.
template <typename Scalar>
const DopplerTerm<Scalar>& forward_term() {
  static const DopplerTerm<Scalar> term = term_of<Scalar>(forward_scan());
  return term;
}

// A RAS6 (or other) scan of zeros with increasing times and the real frame's chirp pattern.
ScanImagef empty_scan(const SensorParameters& sensor) {
  ScanImagef scan = ScanImagef::zeros(sensor, sensor.azimuths, sensor.bins);
  for (int n = 0; n < scan.azimuths(); ++n) {
    scan.time_us[n] = kStartUs + 625 * n;
    if (sensor.alternating_chirp) scan.up_chirp[n] = static_cast<std::uint8_t>(n % 2);
  }
  return scan;
}

// ---------------------------------------------------------------------------------------------
// Derivatives: dJ_D/du_n per row and dJ_D/dv against central finite differences.
template <typename Scalar>
void check_derivatives(Scalar h_u, Scalar h_v, double rel_tol, double floor) {
  const DopplerTerm<Scalar>& term = forward_term<Scalar>();
  ASSERT_TRUE(term.available()) << term.reason();
  const int N = term.azimuths();
  // A state away from the optimum (non-zero gradient) and off the integer shifts.
  const Eigen::Matrix<Scalar, 2, 1> v(Scalar(10.37), Scalar(-0.61));
  std::vector<Scalar> u(N), d_du(N);
  for (int n = 0; n < N; ++n) u[n] = term.directions()[n].dot(v);
  const Scalar J = term.evaluate(u.data(), d_du.data());
  EXPECT_GT(J, Scalar(0));
  EXPECT_EQ(J, term.evaluate(u.data()));

  int checked = 0;
  for (int n = 0; n < N; n += 7) {
    if (term.row_pixels(n) == 0) continue;
    // Per row, on the row's own value (the total's rounding would swamp a float difference).
    Scalar row_d = 0;
    const Scalar Jn = term.row_value(n, u[n], &row_d);
    EXPECT_GE(Jn, Scalar(0));
    EXPECT_EQ(row_d, d_du[n]) << "row " << n;
    const Scalar fd = (term.row_value(n, u[n] + h_u) - term.row_value(n, u[n] - h_u)) / (2 * h_u);
    const double scale = std::max(std::abs(static_cast<double>(fd)), floor * std::max(1.0, static_cast<double>(Jn)));
    EXPECT_NEAR(static_cast<double>(d_du[n]), static_cast<double>(fd), rel_tol * scale)
        << "row " << n;
    ++checked;
  }
  EXPECT_GT(checked, 30);
  if (std::is_same<Scalar, double>::value) {
    // The total too, through the per-row array.
    for (int n : {11, 101, 250, 333}) {
      std::vector<Scalar> up = u, down = u;
      up[n] += h_u;
      down[n] -= h_u;
      const double fd = (term.evaluate(up.data()) - term.evaluate(down.data())) / (2 * h_u);
      EXPECT_NEAR(d_du[n], fd, rel_tol * std::max(std::abs(fd), 1e-3)) << "row " << n;
    }
  }

  // (D6): the velocity overload agrees with the per-row one and its gradient with differences.
  Eigen::Matrix<Scalar, 2, 1> g;
  const Scalar Jv = term.evaluate(v, &g);
  EXPECT_NEAR(static_cast<double>(Jv), static_cast<double>(J), 1e-5 * static_cast<double>(J));
  for (int i = 0; i < 2; ++i) {
    Eigen::Matrix<Scalar, 2, 1> e = Eigen::Matrix<Scalar, 2, 1>::Zero();
    e[i] = h_v;
    const double fd =
        (static_cast<double>(term.evaluate(v + e)) - static_cast<double>(term.evaluate(v - e))) /
        (2 * static_cast<double>(h_v));
    EXPECT_NEAR(static_cast<double>(g[i]), fd, rel_tol * std::max(std::abs(fd), 1.0))
        << "component " << i;
  }
}

TEST(DopplerTerm, DerivativesMatchFiniteDifferencesDouble) {
  check_derivatives<double>(1e-5, 1e-5, 1e-5, 1e-3);
}

TEST(DopplerTerm, DerivativesMatchFiniteDifferencesFloat) {
  // Float: the absolute floor covers rows whose derivative nearly cancels between pixels.
  check_derivatives<float>(2e-3f, 2e-3f, 3e-2, 5e-2);
}

// The GP weights (D2): symmetric in the row and bin offsets, the slope weights antisymmetric in
// the bin offset, and with noise 0.6 the interpolation shrinks toward the prior mean 0.
// (O2)/(O3): J_D through each motion model, as the solve sees it (OdometryProblem without a map):
// its gradient in x against finite differences; the radial velocity is d_n^T v with the gyro and
// the constant twist (so dJ_D/dw = 0), e_n^T v with the chord.
TEST(OdometryProblem, DopplerGradientThroughEachMotionModel) {
  const ScanImagef& raw = forward_scan();
  const DopplerTerm<double>& term = forward_term<double>();
  ASSERT_TRUE(term.available()) << term.reason();
  const auto az = azimuth_constants<double>(raw);
  std::vector<GyroSample> gyro;
  for (std::int64_t t = raw.time_us.front() - 5000; t < raw.time_us.back() + 5000; t += 5000)
    gyro.push_back(GyroSample{t, 0.3});
  const CorrelationObjective<double> no_direct;
  for (const MotionModel model : {MotionModel::kWithoutGyro, MotionModel::kConstantTwist, MotionModel::kWithGyro}) {
    SCOPED_TRACE(static_cast<int>(model));
    Undistortion<double> h = model == MotionModel::kWithGyro
                                 ? Undistortion<double>(az, preintegrate_gyro<double>(gyro, 0.0, raw.time_us))
                                 : Undistortion<double>(az, model);
    OdometryProblem<double, SmoothedScan<double>> problem(h, no_direct, nullptr, SE2d(), &term, 1.0);
    ASSERT_TRUE(problem.has_doppler_term());
    EXPECT_EQ(problem.dimension(), model == MotionModel::kWithGyro ? 2 : 3);
    const Eigen::Vector3d x(10.37, -0.61, 0.3);  // off the optimum
    const ObjectiveDerivatives d = problem.gradient(x);
    EXPECT_NEAR(d.value, problem.value(x), 1e-9 * std::abs(d.value));
    ASSERT_GT(d.gradient.head<2>().norm(), 1e-3);
    const double step = 1e-4;
    for (int i = 0; i < problem.dimension(); ++i) {
      Eigen::Vector3d a = x, b = x;
      a[i] += step;
      b[i] -= step;
      const double fd = (problem.value(a) - problem.value(b)) / (2 * step);
      EXPECT_NEAR(d.gradient[i], fd, 1e-3 * std::max(std::abs(fd), 1e-2 * d.gradient.norm()))
          << "component " << i;
    }
    if (model == MotionModel::kWithoutGyro) {
      EXPECT_NE(d.gradient[2], 0.0);
    } else if (model == MotionModel::kConstantTwist) {
      EXPECT_EQ(d.gradient[2], 0.0);
    }
  }
}

TEST(DopplerTerm, GaussianProcessWeightsAreSymmetric) {
  const DopplerTerm<double>& term = forward_term<double>();
  const auto w = term.full_window_weights();
  const auto dw = term.full_window_weights(true);
  ASSERT_EQ(w.size(), 4u);        // rows -3, -1, 1, 3
  ASSERT_EQ(w[0].size(), 17u);    // bins -8..8
  double sum = 0;
  for (std::size_t a = 0; a < 4; ++a)
    for (std::size_t b = 0; b < 17; ++b) {
      EXPECT_NEAR(w[a][b], w[3 - a][16 - b], 1e-12);
      EXPECT_NEAR(w[a][b], w[a][16 - b], 1e-12);
      EXPECT_NEAR(dw[a][b], -dw[a][16 - b], 1e-12);
      sum += w[a][b];
    }
  EXPECT_GT(sum, 0.5);
  EXPECT_LT(sum, 1.0);
  // The nearest rows weigh most.
  EXPECT_GT(w[1][8], w[0][8]);
}

// ---------------------------------------------------------------------------------------------
// Single-frame velocity on simulated RAS6 scans (up_chirp = n % 2, devkit sign mapping).
void expect_velocity(const ScanImagef& scan, const Eigen::Vector2d& truth, double tolerance) {
  const DopplerTerm<float> term = term_of<float>(scan);
  ASSERT_TRUE(term.available()) << term.reason();
  const DopplerVelocity e = estimate_doppler_velocity(term);
  ASSERT_TRUE(e.ok) << e.reason;
  EXPECT_NEAR(e.velocity.x(), truth.x(), tolerance);
  EXPECT_NEAR(e.velocity.y(), truth.y(), tolerance);
  EXPECT_GT(e.objective, 0);
  EXPECT_GT(e.rows, 200);
  // The estimate maximises J_D locally.
  for (const Eigen::Vector2d& dv : {Eigen::Vector2d(0.05, 0), Eigen::Vector2d(0, 0.05)}) {
    EXPECT_LE(term.evaluate(Eigen::Vector2f((e.velocity + dv).cast<float>())), e.objective * 1.000001);
    EXPECT_LE(term.evaluate(Eigen::Vector2f((e.velocity - dv).cast<float>())), e.objective * 1.000001);
  }
}

TEST(DopplerVelocity, SimulatedForwardTenMetresPerSecond) {
  expect_velocity(forward_scan(), Eigen::Vector2d(10.0, 0.0), 0.1);
}

TEST(DopplerVelocity, SimulatedWithLateralComponent) {
  expect_velocity(simulated_scan(Eigen::Vector2d(9.0, 1.5), 0.0, 1), Eigen::Vector2d(9.0, 1.5),
                  0.1);
}

TEST(DopplerVelocity, SimulatedWithYawRate) {
  // 10 m/s while turning right at 0.4 rad/s (5.7 deg over the scan): the body velocity.
  expect_velocity(simulated_scan(Eigen::Vector2d(10.0, 0.0), 0.4, 2), Eigen::Vector2d(10.0, 0.0),
                  0.1);
}

TEST(DopplerVelocity, WrongSignMappingPointsBackwards) {
  const DopplerTerm<float> term = term_of<float>(forward_scan(), -1.0);
  ASSERT_TRUE(term.available());
  EXPECT_EQ(term.up_chirp_sign(), -1.0);
  const DopplerVelocity e = estimate_doppler_velocity(term);
  ASSERT_TRUE(e.ok) << e.reason;
  // Flipping every s_n flips every sigma_n: the same shifts explained by -v.
  EXPECT_NEAR(e.velocity.x(), -10.0, 0.1);
  EXPECT_NEAR(e.velocity.y(), 0.0, 0.1);
}

// ---------------------------------------------------------------------------------------------
// No Doppler information.
TEST(DopplerVelocity, Ras3HasNoAlternatingChirps) {
  const ScanImagef scan = empty_scan(sensor_parameters<RAS3>());
  const DopplerTerm<float> term = term_of<float>(scan);
  EXPECT_FALSE(term.available());
  EXPECT_NE(term.reason().find("RAS3 has no alternating chirps"), std::string::npos)
      << term.reason();
  std::vector<float> u(static_cast<std::size_t>(term.azimuths()), 1.0f),
      d(u.size(), 5.0f);
  EXPECT_EQ(term.evaluate(u.data(), d.data()), 0.0f);
  for (float x : d) EXPECT_EQ(x, 0.0f);
  Eigen::Vector2f g(1, 1);
  EXPECT_EQ(term.evaluate(Eigen::Vector2f(3, 1), &g), 0.0f);
  EXPECT_EQ(g, Eigen::Vector2f::Zero());
  const DopplerVelocity e = estimate_doppler_velocity(term);
  EXPECT_FALSE(e.ok);
  EXPECT_EQ(e.reason, term.reason());
  EXPECT_TRUE(e.velocity.allFinite());
}

TEST(DopplerVelocity, FlagsThatDoNotAlternate) {
  ScanImagef scan = empty_scan(sensor_parameters<RAS6>());
  scan.up_chirp.assign(scan.up_chirp.size(), 1);
  const DopplerTerm<float> term = term_of<float>(scan);
  EXPECT_FALSE(term.available());
  EXPECT_NE(term.reason().find("do not alternate"), std::string::npos) << term.reason();
}

TEST(DopplerVelocity, ScanWithoutReturns) {
  const DopplerTerm<double> term = term_of<double>(empty_scan(sensor_parameters<RAS6>()));
  ASSERT_TRUE(term.available());
  EXPECT_EQ(term.pixels(), 0);
  Eigen::Vector2d g;
  EXPECT_EQ(term.evaluate(Eigen::Vector2d(10, 0), &g), 0.0);
  EXPECT_EQ(g, Eigen::Vector2d::Zero());
  const DopplerVelocity e = estimate_doppler_velocity(term);
  EXPECT_FALSE(e.ok);
  EXPECT_NE(e.reason.find("too few returns"), std::string::npos) << e.reason;
  EXPECT_TRUE(e.velocity.allFinite());
  EXPECT_TRUE(std::isfinite(e.objective));
}

TEST(DopplerVelocity, RejectsOptionsOutOfTheirDomain) {
  const ScanImagef scan = empty_scan(sensor_parameters<RAS6>());
  const PreprocessedScan<float> pre = preprocess_scan(scan);
  DopplerTermOptions bad;
  bad.noise = 0;
  EXPECT_THROW(DopplerTerm<float>(pre, scan, DopplerOptions{}, bad), Error);
  DopplerOptions sign;
  sign.up_chirp_sign = 0.5;
  EXPECT_THROW(DopplerTerm<float>(pre, scan, sign), Error);
  const DopplerTerm<float> term(pre, scan);
  DopplerVelocityOptions o;
  o.fine_step_mps = 2.0;  // coarser than the coarse grid
  EXPECT_THROW(estimate_doppler_velocity(term, o), Error);
}

// ---------------------------------------------------------------------------------------------
// The real Boreas-RT RAS6 frame (nearly stationary, README of the data folder).
// Measured (devkit mapping, float): v = (0.033, -0.215) m/s. The tolerance of 0.05 m/s holds the
// estimator to that value (float and double differ by 2e-4 m/s) without claiming the frame's true
// velocity to that precision: the per-azimuth radial velocities scatter by about 0.8 m/s, i.e.
// about 0.06 m/s per component for the scan, and disjoint subsets of the azimuths give vx from
// -0.18 to +0.24 m/s (vy from -0.20 to -0.24): the frame cannot tell forward from backward.
// (D8): between two plain walls 4 m either side (every row's wall return crosses the 4 m edge
// of the window somewhere), driving at 10 m/s. Cutting the returns at the window's edge pulls the
// single-frame speed 2.8 % short (both chirps' cuts shift the row towards 0); the widened window
// with whole returns in the sum does not.
TEST(DopplerVelocity, WindowEdgesDoNotPullTowardsStandingStill) {
  sim::World world;
  world.seed = 5;
  world.walls.push_back(sim::Wall{Eigen::Vector2d(-100, -4), Eigen::Vector2d(300, -4), 1.0, false});
  world.walls.push_back(sim::Wall{Eigen::Vector2d(-100, 4), Eigen::Vector2d(300, 4), 1.0, false});
  world.min_corner = Eigen::Vector2d(-100, -50);
  world.max_corner = Eigen::Vector2d(300, 50);
  sim::RadarModelOptions options;
  options.max_range = 80.0;
  options.sub_rays = 3;
  sim::RadarSimulator radar(world, sensor_parameters<RAS6>(), options, 11);
  const double speed = 10.0;
  double error_reference = 0, error_widened = 0;
  const int scans = 3;
  for (int k = 0; k < scans; ++k) {
    const ScanImagef raw = radar.simulate_scan(
        kStartUs, body_motion(SE2d(0.0, Eigen::Vector2d(20.0 * k, 0.0)), Eigen::Vector2d(speed, 0.0),
                              0.0, kStartUs),
        static_cast<std::uint32_t>(k));
    const DopplerTerm<float> reference(preprocess_scan(raw), raw);
    DopplerTermOptions term_options;
    const PreprocessOptions wide =
        doppler_preprocess_options(PreprocessOptions{}, raw.sensor, kDopplerWindowMarginM, &term_options);
    EXPECT_NEAR(term_options.sum_min_range_m, raw.sensor.min_range, 1e-12);
    EXPECT_NEAR(wide.min_range_m, raw.sensor.min_range - kDopplerWindowMarginM, 1e-12);
    const DopplerTerm<float> widened(preprocess_scan(raw, wide), raw, DopplerOptions{}, term_options);
    const DopplerVelocity a = estimate_doppler_velocity(reference);
    const DopplerVelocity b = estimate_doppler_velocity(widened);
    ASSERT_TRUE(a.ok && b.ok) << a.reason << b.reason;
    error_reference += (a.velocity.x() / speed - 1) / scans;
    error_widened += (b.velocity.x() / speed - 1) / scans;
    EXPECT_LT(std::abs(b.velocity.y()), 0.15);  // one scan's lateral scatter
  }
  std::printf("two walls at 10 m/s: single-frame speed error %+.2f %% cut at the window, %+.2f %% "
              "with (D8)\n", 100 * error_reference, 100 * error_widened);
  EXPECT_LT(error_reference, -0.015);
  EXPECT_LT(std::abs(error_widened), 0.005);
  // Margin 0 is the reference: the options come back unchanged.
  DopplerTermOptions unchanged;
  EXPECT_EQ(doppler_preprocess_options(PreprocessOptions{}, sensor_parameters<RAS6>(), 0, &unchanged)
                .min_range_m,
            PreprocessOptions{}.min_range_m);
  EXPECT_LT(unchanged.sum_min_range_m, 0);
  EXPECT_THROW(doppler_preprocess_options(PreprocessOptions{}, sensor_parameters<RAS6>(), -1, &unchanged),
               Error);
}

TEST(DopplerVelocity, RealRas6FrameIsNearlyStationary) {
  const ScanImagef raw = read_polar_png(test::real_ras6_frame());
  const DopplerTerm<float> term = term_of<float>(raw);
  ASSERT_TRUE(term.available()) << term.reason();
  EXPECT_NEAR(term.beta(), 0.0505342, 1e-6);
  const DopplerVelocity e = estimate_doppler_velocity(term);
  ASSERT_TRUE(e.ok) << e.reason;
  ASSERT_TRUE(e.velocity.allFinite());
  EXPECT_EQ(e.rows, 400);
  EXPECT_LT(e.velocity.norm(), 0.5);
  EXPECT_NEAR(e.velocity.x(), 0.033, 0.05);
  EXPECT_NEAR(e.velocity.y(), -0.215, 0.05);
  // Double precision gives the same estimate.
  const DopplerVelocity e_double = estimate_doppler_velocity(term_of<double>(raw));
  ASSERT_TRUE(e_double.ok) << e_double.reason;
  EXPECT_NEAR(e_double.velocity.x(), e.velocity.x(), 2e-3);
  EXPECT_NEAR(e_double.velocity.y(), e.velocity.y(), 2e-3);
  // The other mapping explains the same shifts with the opposite velocity.
  const DopplerVelocity flipped = estimate_doppler_velocity(term_of<float>(raw, -1.0));
  ASSERT_TRUE(flipped.ok) << flipped.reason;
  EXPECT_NEAR(flipped.velocity.x(), -e.velocity.x(), 2e-3);
  EXPECT_NEAR(flipped.velocity.y(), -e.velocity.y(), 2e-3);
}

// The real frame's lateral -0.2 m/s (issue 16, point 7): a range offset between the chirps does
// it. Its returns are not spread evenly around the radar, so a shift common to all rows of one
// chirp fits best as a velocity towards where most returns are. Moving the up-chirp rows out by
// 1.5 bins (6.6 cm) leaves (0.02, -0.01) m/s: standing still. Rotating them by up to a row
// (0.9 deg) changes nothing. So the frame is consistent with a radar standing still whose up- and
// down-chirp ranges differ by 1.5 bins; one frame cannot tell that from a real 0.2 m/s sideways.
TEST(DopplerVelocity, RealRas6FramesLateralIsAChirpRangeOffset) {
  const ScanImagef raw = read_polar_png(test::real_ras6_frame());
  auto velocity = [](const ScanImagef& s) {
    DopplerTermOptions options;
    const PreprocessOptions wide =
        doppler_preprocess_options(PreprocessOptions{}, s.sensor, kDopplerWindowMarginM, &options);
    const DopplerVelocity e =
        estimate_doppler_velocity(DopplerTerm<float>(preprocess_scan(s, wide), s, DopplerOptions{}, options));
    EXPECT_TRUE(e.ok) << e.reason;
    return e.velocity;
  };
  const Eigen::Vector2d as_recorded = velocity(raw);
  EXPECT_NEAR(as_recorded.y(), -0.208, 0.02);
  auto up_rows_moved = [&](double bins) {
    ScanImagef s = raw;
    for (int n = 0; n < s.azimuths(); ++n) {
      if (!s.up_chirp[n]) continue;
      const Eigen::VectorXf row = s.intensity.row(n).transpose();
      for (int m = 0; m < s.bins(); ++m) {
        const double x = m - bins;
        const int j = static_cast<int>(std::floor(x));
        const float f = static_cast<float>(x - j);
        s.intensity(n, m) = j >= 0 && j + 1 < s.bins() ? (1 - f) * row[j] + f * row[j + 1] : 0.0f;
      }
    }
    return velocity(s);
  };
  const Eigen::Vector2d moved = up_rows_moved(1.5);
  std::printf("real RAS6 frame: v = (%+.3f, %+.3f) m/s as recorded, (%+.3f, %+.3f) with the up-chirp "
              "rows 1.5 bins further out\n",
              as_recorded.x(), as_recorded.y(), moved.x(), moved.y());
  EXPECT_LT(moved.norm(), 0.04);
  // The lateral component follows the offset: about -0.13 m/s per bin.
  EXPECT_LT(up_rows_moved(1.0).y(), up_rows_moved(2.0).y() - 0.1);
  ScanImagef rotated = raw;
  for (int n = 0; n < rotated.azimuths(); ++n)
    if (rotated.up_chirp[n]) rotated.angle[n] += static_cast<float>(0.9 * M_PI / 180);
  EXPECT_NEAR(velocity(rotated).y(), as_recorded.y(), 0.01);
}

// ---------------------------------------------------------------------------------------------
#ifdef DRTR_PROGRAM
using test::quote;
using test::run_drtr;

TEST(CliDoppler, PrintsTheRealFramesVelocityAsJson) {
  const auto r = run_drtr("doppler --json " + quote(test::real_ras6_frame()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["ok"], true);
  EXPECT_EQ(j["sensor"], "RAS6");
  EXPECT_EQ(j["file"], test::real_ras6_frame());
  ASSERT_EQ(j["velocity_mps"].size(), 2u);
  const double vx = j["velocity_mps"][0], vy = j["velocity_mps"][1];
  // The program preprocesses with the widened window of (D8), as the odometry does: (0.066,
  // -0.208) m/s, from 397 rows (3 rows have no whole return peaking inside 4-70 m).
  EXPECT_NEAR(vx, 0.066, 0.05);
  EXPECT_NEAR(vy, -0.208, 0.05);
  EXPECT_NEAR(j["speed_mps"].get<double>(), std::hypot(vx, vy), 1e-9);
  EXPECT_EQ(j["forward_speed_mps"].get<double>(), vx);
  EXPECT_NEAR(j["beta_s"].get<double>(), 0.0505342, 1e-6);
  EXPECT_EQ(j["up_chirp_sign"].get<double>(), 1.0);
  EXPECT_EQ(j["rows_used"], 397);
  EXPECT_GT(j["objective"].get<double>(), 0.0);

  const auto flipped = run_drtr("doppler --json --up-chirp-sign -1 " + quote(test::real_ras6_frame()));
  ASSERT_EQ(flipped.exit_code, 0) << flipped.err;
  const auto jf = nlohmann::json::parse(flipped.out);
  EXPECT_EQ(jf["up_chirp_sign"].get<double>(), -1.0);
  EXPECT_NEAR(jf["velocity_mps"][0].get<double>(), -vx, 2e-3);

  // Without --json: a human-readable summary.
  const auto text = run_drtr("doppler " + quote(test::real_ras6_frame()));
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_NE(text.out.find("velocity"), std::string::npos) << text.out;
}

TEST(CliDoppler, BadInputExitsWithOne) {
  test::ScratchDir dir("cli_doppler");
  const std::string text = dir.file("notes.png");
  write_file_atomically(text, std::string("this is not a png\n"));
  const auto bad = run_drtr("doppler " + quote(text));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("not a PNG file"), std::string::npos) << bad.err;
  EXPECT_TRUE(bad.out.empty()) << bad.out;

  const auto absent = run_drtr("doppler " + quote(dir.file("absent.png")));
  EXPECT_EQ(absent.exit_code, 1);
  EXPECT_NE(absent.err.find("cannot open"), std::string::npos) << absent.err;

  // A RAS3 scan: no alternating chirps.
  const std::string ras3 = dir.file("ras3.png");
  write_polar_png(ras3, empty_scan(sensor_parameters<RAS3>()));
  const auto r3 = run_drtr("doppler " + quote(ras3));
  EXPECT_EQ(r3.exit_code, 1);
  EXPECT_NE(r3.err.find("no alternating chirps"), std::string::npos) << r3.err;

  const auto sign = run_drtr("doppler --up-chirp-sign 2 " + quote(ras3));
  EXPECT_EQ(sign.exit_code, 1);
  EXPECT_NE(sign.err.find("--up-chirp-sign must be +1 or -1"), std::string::npos) << sign.err;
}

TEST(CliDoppler, Help) {
  const auto r = run_drtr("doppler --help");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("--up-chirp-sign"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--json"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--sensor"), std::string::npos) << r.out;
}
#endif

}  // namespace
}  // namespace drtr
