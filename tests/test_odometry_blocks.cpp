// tests/test_odometry_blocks.cpp: the small DRO building blocks of ALGORITHMS.md section 2:
// gyro preintegration (exact over the piecewise-linear signal, A_n, relative poses, coverage
// reports), the stationary gyro-bias estimator, and the undistortion operator h with its analytic
// Jacobians (float and double, against central finite differences) and a forward-simulated
// round trip of static points.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/gyro_sample.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/odometry/gyro_bias.hpp"
#include "drtr/odometry/gyro_preintegration.hpp"
#include "drtr/odometry/undistortion.hpp"
#include "drtr/sim/gyro_model.hpp"
#include "drtr/sim/motion_state.hpp"
#include "drtr/sim/random.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr std::int64_t kT0 = 1632182400000000;  // [us] a plausible UTC epoch (2021-09-21)
const double kBeta = drtr::DopplerConstants::beta(drtr::RAS6::kDopplerKappa);

// max |actual - expected| <= tol * max(1, max |expected|), reported with both matrices.
template <typename A, typename B>
::testing::AssertionResult near(const Eigen::MatrixBase<A>& actual,
                                const Eigen::MatrixBase<B>& expected, double tol) {
  const Eigen::MatrixXd a = actual.template cast<double>();
  const Eigen::MatrixXd e = expected.template cast<double>();
  if (a.rows() != e.rows() || a.cols() != e.cols()) return ::testing::AssertionFailure() << "size";
  const double scale = std::max(1.0, e.cwiseAbs().maxCoeff());
  const double error = (a - e).cwiseAbs().maxCoeff();
  if (error <= tol * scale && std::isfinite(error)) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "max error " << error << " > " << tol * scale
                                       << "\nactual:\n" << a << "\nexpected:\n" << e;
}

Eigen::Matrix2d rotation(double theta) {
  Eigen::Matrix2d r;
  r << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  return r;
}

// Samples of rate(t_s) at `rate_hz` over [begin, end] [us], t_s = (t - kT0) seconds.
template <typename F>
std::vector<drtr::GyroSample> sample_signal(F rate, std::int64_t begin, std::int64_t end,
                                            std::int64_t period_us) {
  std::vector<drtr::GyroSample> out;
  for (std::int64_t t = begin; t <= end; t += period_us)
    out.push_back({t, rate(static_cast<double>(t - kT0) * 1e-6)});
  return out;
}

// 400 azimuth times starting at `start`, spacings 624, 625, 626 us in turn (not on the sample
// grid).
std::vector<std::int64_t> azimuth_times(std::int64_t start, int count = 400) {
  std::vector<std::int64_t> t(static_cast<std::size_t>(count));
  t[0] = start;
  for (int n = 1; n < count; ++n) t[static_cast<std::size_t>(n)] = t[n - 1] + 624 + n % 3;
  return t;
}

// Independent reference for the piecewise-linear integral: linear interpolation between samples
// (flat outside), integrated by the midpoint rule on 1 us cells. Sample times are whole
// microseconds, so no cell straddles a kink and the rule is exact up to rounding.
double reference_integral(const std::vector<drtr::GyroSample>& s, double bias, std::int64_t a,
                          std::int64_t b) {
  auto rate = [&](double t) {
    if (t <= static_cast<double>(s.front().time_us)) return s.front().yaw_rate - bias;
    if (t >= static_cast<double>(s.back().time_us)) return s.back().yaw_rate - bias;
    std::size_t j = 0;
    while (static_cast<double>(s[j + 1].time_us) < t) ++j;
    const double u = (t - static_cast<double>(s[j].time_us)) /
                     static_cast<double>(s[j + 1].time_us - s[j].time_us);
    return s[j].yaw_rate + u * (s[j + 1].yaw_rate - s[j].yaw_rate) - bias;
  };
  double sum = 0;
  for (std::int64_t t = a; t < b; ++t) sum += rate(static_cast<double>(t) + 0.5) * 1e-6;
  return sum;
}

// integral_{0}^{T} R(theta(tau)) dtau by composite Simpson with `steps` (even) pieces.
template <typename Theta>
Eigen::Matrix2d simpson_rotation_integral(Theta theta, double T, int steps) {
  const double h = T / steps;
  Eigen::Matrix2d sum = rotation(theta(0.0)) + rotation(theta(T));
  for (int i = 1; i < steps; ++i) sum += (i % 2 ? 4.0 : 2.0) * rotation(theta(i * h));
  return sum * h / 3;
}

Eigen::Matrix2d constant_rate_A(double w, double t) {
  Eigen::Matrix2d a;
  a << std::sin(w * t), -(1 - std::cos(w * t)), 1 - std::cos(w * t), std::sin(w * t);
  return a / w;
}

// ---------------------------------------------------------------------------------------------
// Gyro preintegration

TEST(GyroPreintegration, ExactOnLinearRamp) {
  // w(t) = a + b t: theta(t_1, t) = (a - bias)(t - t_1) + b/2 (t^2 - t_1^2).
  const double a = 0.3, b = -1.2, bias = 0.01;
  const auto samples = sample_signal([&](double t) { return a + b * t; }, kT0, kT0 + 400000, 5000);
  const auto times = azimuth_times(kT0 + 37123);
  const auto pre = drtr::preintegrate_gyro<double>(samples, bias, times);
  EXPECT_EQ(pre.coverage.status, drtr::GyroStatus::kOk) << pre.coverage.message();
  EXPECT_EQ(pre.coverage.non_finite_skipped, 0);
  const double t1 = static_cast<double>(times[0] - kT0) * 1e-6;
  double worst = 0;
  for (std::size_t n = 0; n < times.size(); ++n) {
    const double t = static_cast<double>(times[n] - kT0) * 1e-6;
    const double expected = (a - bias) * (t - t1) + b / 2 * (t * t - t1 * t1);
    worst = std::max(worst, std::abs(pre.theta[n] - expected));
    EXPECT_NEAR(pre.tau[n], t - t1, 1e-12);
  }
  EXPECT_LT(worst, 1e-12);
}

TEST(GyroPreintegration, HandComputedPiecewiseLinear) {
  // Bias-corrected knots (0 ms, 0.5), (10 ms, 2.5), (30 ms, -1.5), (40 ms, -1.5): the rate is 1.5
  // at 5 ms, 0.5 at 20 ms, -1.5 at 35 ms, so theta(5->20 ms) = 0.005 * 4/2 + 0.01 * 3/2 = 0.025
  // and theta(5->35 ms) = 0.025 + 0.01 * (-1)/2 + 0.005 * (-3)/2 = 0.0125.
  const std::vector<drtr::GyroSample> samples = {
      {kT0, 1.0}, {kT0 + 10000, 3.0}, {kT0 + 30000, -1.0}, {kT0 + 40000, -1.0}};
  const std::vector<std::int64_t> times = {kT0 + 5000, kT0 + 20000, kT0 + 35000};
  const auto pre = drtr::preintegrate_gyro<double>(samples, 0.5, times);
  EXPECT_EQ(pre.coverage.status, drtr::GyroStatus::kOk);
  EXPECT_NEAR(pre.theta[0], 0.0, 1e-15);
  EXPECT_NEAR(pre.theta[1], 0.025, 1e-15);
  EXPECT_NEAR(pre.theta[2], 0.0125, 1e-15);
}

TEST(GyroPreintegration, ExactOnRandomPiecewiseLinearSignal) {
  drtr::sim::Rng rng(7);
  std::vector<drtr::GyroSample> samples;
  std::int64_t t = kT0 - 3000;
  while (t < kT0 + 300000) {
    samples.push_back({t, rng.uniform(-1.5, 1.5)});
    t += rng.uniform_int(1000, 9000);  // irregular spacing, all below max_gap_us
  }
  const double bias = -0.02;
  const auto times = azimuth_times(kT0 + 1234);
  const auto pre = drtr::preintegrate_gyro<double>(samples, bias, times);
  EXPECT_EQ(pre.coverage.status, drtr::GyroStatus::kOk) << pre.coverage.message();
  for (std::size_t n : {std::size_t(1), std::size_t(57), std::size_t(200), std::size_t(399)})
    EXPECT_NEAR(pre.theta[n], reference_integral(samples, bias, times[0], times[n]), 1e-11)
        << "azimuth " << n;
  // The Simpson relative-pose integral on the same signal: theta must agree exactly.
  const drtr::GyroSignal signal(samples, bias, times[0], times.back());
  EXPECT_NEAR(signal.angle(times.back()) - signal.angle(times[0]), pre.theta.back(), 1e-14);
}

TEST(GyroPreintegration, RotationIntegralAgainstQuadrature) {
  // w(t) = 0.5 + 8 t on [0, 0.25] s (up to 2.5 rad/s): theta quadratic, R(theta) far from linear.
  const double a = 0.5, b = 8.0;
  const auto samples = sample_signal([&](double t) { return a + b * t; }, kT0, kT0 + 260000, 5000);
  const auto times = azimuth_times(kT0);
  const auto pre = drtr::preintegrate_gyro<double>(samples, 0.0, times);
  // Trapezoid bound: T h^2 / 12 max |theta'' + theta'^2| = 0.25 * 626e-6^2 / 12 * 14.25 < 1.2e-7.
  for (std::size_t n : {std::size_t(1), std::size_t(100), std::size_t(399)}) {
    const double T = pre.tau[n];
    const auto theta = [&](double tau) { return a * tau + b / 2 * tau * tau; };
    const Eigen::Matrix2d reference = simpson_rotation_integral(theta, T, 20000);
    EXPECT_TRUE(near(pre.A[n], reference, 1.2e-7)) << "azimuth " << n;
  }
  // Between arbitrary times (G4): Simpson pieces of at most 1 ms, far more accurate.
  const drtr::GyroSignal signal(samples, 0.0, kT0 + 12345, kT0 + 250000);
  const Eigen::Matrix2d A = signal.rotation_integral(kT0 + 12345, kT0 + 237777);
  const double s0 = 0.012345, T = 0.237777 - 0.012345;
  const auto theta_from_s0 = [&](double tau) {
    const double s = s0 + tau;
    return a * (s - s0) + b / 2 * (s * s - s0 * s0);
  };
  EXPECT_TRUE(near(A, simpson_rotation_integral(theta_from_s0, T, 20000), 1e-11));
}

TEST(GyroPreintegration, ConstantRateMatchesClosedForm) {
  const double w = 0.8, bias = 0.003;
  const auto samples = sample_signal([&](double) { return w + bias; }, kT0, kT0 + 600000, 5000);
  const auto times = azimuth_times(kT0 + 10000);
  const auto pre = drtr::preintegrate_gyro<double>(samples, bias, times);
  for (std::size_t n = 0; n < times.size(); n += 57) {
    EXPECT_NEAR(pre.theta[n], w * pre.tau[n], 1e-13);
    // Trapezoid bound T h^2 w^2 / 12 < 6e-9.
    EXPECT_TRUE(near(pre.A[n], constant_rate_A(w, pre.tau[n]), 1e-8)) << "azimuth " << n;
  }
  // Float: the integrals run in double and only the results are rounded.
  const auto pre_f = drtr::preintegrate_gyro<float>(samples, bias, times);
  EXPECT_NEAR(pre_f.theta.back(), w * pre.tau.back(), 1e-7);
  EXPECT_TRUE(near(pre_f.A.back(), constant_rate_A(w, pre.tau.back()), 1e-7));

  // (G4) from one scan start to the next, 250 ms: closed form up to Simpson's error.
  const Eigen::Vector2d v(10.0, 0.5);
  const auto rel = drtr::relative_pose_with_gyro<double>(samples, bias, kT0 + 10000,
                                                         kT0 + 260000, v);
  EXPECT_EQ(rel.coverage.status, drtr::GyroStatus::kOk);
  EXPECT_NEAR(rel.T_a_b.angle(), w * 0.25, 1e-13);
  EXPECT_TRUE(near(rel.T_a_b.translation(), constant_rate_A(w, 0.25) * v, 1e-12));
  // ... and it equals the preintegrated pose of the last azimuth over the same interval.
  const auto rel_scan = drtr::relative_pose_with_gyro<double>(samples, bias, times[0],
                                                              times.back(), v);
  EXPECT_NEAR(rel_scan.T_a_b.angle(), pre.theta.back(), 1e-13);
  // (the trapezoid's 6e-9 s error on A_n, times |v| = 10 m/s).
  EXPECT_TRUE(near(rel_scan.T_a_b.translation(), pre.A.back() * v, 1e-7));
}

// Central differences [J_v | J_w] of a yaw-rate motion model pose(v, w) in the right-perturbation
// convention.
template <typename PoseOf>
Eigen::Matrix<double, 3, 3> pose_finite_differences(const PoseOf& pose, const Eigen::Vector2d& v, double w,
                                                    double h) {
  Eigen::Matrix<double, 3, 3> fd;
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[i] = h;
    fd.col(i) = pose(v + d.head<2>(), w + d[2]).minus(pose(v - d.head<2>(), w - d[2])) / (2 * h);
  }
  return fd;
}

TEST(GyroPreintegration, RelativePoseJacobians) {
  const auto samples =
      sample_signal([](double t) { return 0.4 - 2.0 * t; }, kT0, kT0 + 300000, 5000);
  const drtr::GyroSignal signal(samples, 0.01, kT0 + 1000, kT0 + 251000);
  const Eigen::Vector2d v(7.0, -0.8);
  const double w = 0.6, h = 1e-6;
  Eigen::Matrix<double, 3, 2> J_v;
  drtr::relative_pose_with_gyro<double>(signal, kT0 + 1000, kT0 + 251000, v, &J_v);
  Eigen::Matrix<double, 3, 2> J_v_without;
  Eigen::Vector3d J_w_without;
  drtr::relative_pose_without_gyro<double>(v, w, kT0, kT0 + 250000, &J_v_without, &J_w_without);
  const auto with_gyro = [&](const Eigen::Vector2d& vv, double) {
    return drtr::relative_pose_with_gyro<double>(signal, kT0 + 1000, kT0 + 251000, vv);
  };
  const auto without_gyro = [](const Eigen::Vector2d& vv, double ww) {
    return drtr::relative_pose_without_gyro<double>(vv, ww, kT0, kT0 + 250000);
  };
  const Eigen::Matrix<double, 3, 3> fd_without = pose_finite_differences(without_gyro, v, w, h);
  EXPECT_TRUE(near(J_v, pose_finite_differences(with_gyro, v, w, h).leftCols<2>().eval(), 1e-8));
  EXPECT_TRUE(near(J_v_without, fd_without.leftCols<2>().eval(), 1e-8));
  EXPECT_TRUE(near(J_w_without, fd_without.col(2).eval(), 1e-8));
  // (G5) itself: rotation w dt, translation v dt in the start frame.
  const drtr::SE2d T = drtr::relative_pose_without_gyro<double>(v, w, kT0, kT0 + 250000);
  EXPECT_NEAR(T.angle(), w * 0.25, 1e-15);
  EXPECT_TRUE(near(T.translation(), v * 0.25, 1e-15));
}

// (G6): the arc of a body velocity constant in the rotating frame. Its Jacobians against finite
// differences, and the motion itself against (G4) with a gyro that reads the same constant rate
// (the integral of R(w t) v over the scan, here by the preintegration's quadrature).
TEST(GyroPreintegration, ConstantTwistIsTheConstantRateGyroMotion) {
  const Eigen::Vector2d v(21.0, 1.1);
  const double w = 0.4, h = 1e-6;
  Eigen::Matrix<double, 3, 2> J_v;
  Eigen::Vector3d J_w;
  const drtr::SE2d T = drtr::relative_pose_constant_twist<double>(v, w, kT0, kT0 + 250000, &J_v, &J_w);
  const Eigen::Matrix<double, 3, 3> fd = pose_finite_differences(
      [](const Eigen::Vector2d& vv, double ww) {
        return drtr::relative_pose_constant_twist<double>(vv, ww, kT0, kT0 + 250000);
      },
      v, w, h);
  EXPECT_TRUE(near(J_v, fd.leftCols<2>().eval(), 1e-8));
  EXPECT_TRUE(near(J_w, fd.col(2).eval(), 1e-8));
  const auto samples = sample_signal([&](double) { return w; }, kT0 - 5000, kT0 + 300000, 5000);
  const drtr::GyroSignal signal(samples, 0.0, kT0, kT0 + 250000);
  const drtr::SE2d G = drtr::relative_pose_with_gyro<double>(signal, kT0, kT0 + 250000, v);
  EXPECT_NEAR(T.angle(), G.angle(), 1e-12);
  EXPECT_LT((T.translation() - G.translation()).norm(), 1e-9);
  // The chord (G5) ends at the same angle but leaves the arc: 5.25 m of travel turning by 0.1 rad.
  const drtr::SE2d C = drtr::relative_pose_without_gyro<double>(v, w, kT0, kT0 + 250000);
  EXPECT_GT((C.translation() - T.translation()).norm(), 0.2);
  // Backwards in time: the inverse.
  const drtr::SE2d B = drtr::relative_pose_constant_twist<double>(v, w, kT0 + 250000, kT0);
  EXPECT_LT((B * T).log().norm(), 1e-12);
}

TEST(GyroPreintegration, NonFiniteSamplesAreSkippedAndReported) {
  auto samples = sample_signal([](double t) { return 0.2 + t; }, kT0, kT0 + 300000, 5000);
  const auto times = azimuth_times(kT0 + 2000);
  auto without = samples;
  without.erase(without.begin() + 20);
  samples[20].yaw_rate = std::numeric_limits<double>::quiet_NaN();
  // Move the sample so that removing it changes the integral: the skipped one must not leak in.
  samples[21].yaw_rate += 0.5;
  without[20].yaw_rate += 0.5;
  const auto pre = drtr::preintegrate_gyro<double>(samples, 0.0, times);
  const auto ref = drtr::preintegrate_gyro<double>(without, 0.0, times);
  EXPECT_EQ(pre.coverage.status, drtr::GyroStatus::kPatched) << pre.coverage.message();
  EXPECT_TRUE(pre.coverage.usable());
  EXPECT_EQ(pre.coverage.non_finite_skipped, 1);
  EXPECT_EQ(pre.coverage.longest_gap_us, 10000);
  for (std::size_t n = 0; n < times.size(); ++n) ASSERT_EQ(pre.theta[n], ref.theta[n]);
  // Infinity too; and NaN samples outside the bracketing samples are not counted.
  samples[20].yaw_rate = std::numeric_limits<double>::infinity();
  samples.back().yaw_rate = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(drtr::preintegrate_gyro<double>(samples, 0.0, times).coverage.non_finite_skipped, 1);
}

TEST(GyroPreintegration, GapsAndMissingCoverageAreFlagged) {
  const auto full = sample_signal([](double) { return 0.5; }, kT0, kT0 + 300000, 5000);
  const auto times = azimuth_times(kT0 + 2000);  // to kT0 + 251 ms

  // A 60 ms hole in the middle.
  std::vector<drtr::GyroSample> holed;
  for (const auto& s : full)
    if (s.time_us <= kT0 + 100000 || s.time_us >= kT0 + 160000) holed.push_back(s);
  const auto gap = drtr::preintegrate_gyro<double>(holed, 0.0, times);
  EXPECT_EQ(gap.coverage.status, drtr::GyroStatus::kGap) << gap.coverage.message();
  EXPECT_FALSE(gap.coverage.usable());
  EXPECT_EQ(gap.coverage.longest_gap_us, 60000);
  try {
    drtr::ensure_usable(gap.coverage, "scan 12");
    ADD_FAILURE() << "ensure_usable accepted a gap";
  } catch (const drtr::Error& e) {
    EXPECT_EQ(e.code(), drtr::ErrorCode::kMissing);
    EXPECT_NE(std::string(e.what()).find("scan 12"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("gap"), std::string::npos) << e.what();
  }

  // Samples stop 81 ms before the scan ends: flat extrapolation, reported, and a gap.
  std::vector<drtr::GyroSample> early(full.begin(), full.begin() + 35);  // last at 170 ms
  const auto cut = drtr::preintegrate_gyro<double>(early, 0.1, times);
  EXPECT_EQ(cut.coverage.status, drtr::GyroStatus::kGap);
  EXPECT_EQ(cut.coverage.extrapolated_after_us, times.back() - (kT0 + 170000));
  EXPECT_EQ(cut.coverage.extrapolated_before_us, 0);
  // Flat at the last rate (0.5 - 0.1): theta is still (0.4) tau.
  EXPECT_NEAR(cut.theta.back(), 0.4 * cut.tau.back(), 1e-13);

  // Samples only inside the scan, missing its first 3 ms and last 4 ms: usable, reported.
  std::vector<drtr::GyroSample> inside;
  for (const auto& s : full)
    if (s.time_us >= kT0 + 5000 && s.time_us <= kT0 + 250000) inside.push_back(s);
  const auto patched = drtr::preintegrate_gyro<double>(inside, 0.0, times);
  EXPECT_EQ(patched.coverage.status, drtr::GyroStatus::kPatched) << patched.coverage.message();
  EXPECT_EQ(patched.coverage.extrapolated_before_us, 3000);
  EXPECT_EQ(patched.coverage.extrapolated_after_us, times.back() - (kT0 + 250000));

  // One lone sample a second away supports nothing, however short the interval.
  const std::vector<drtr::GyroSample> far = {{kT0 + 2000000, 0.5}};
  EXPECT_EQ(drtr::preintegrate_gyro<double>(far, 0.0, times).coverage.status,
            drtr::GyroStatus::kGap);

  // No samples, or none finite: kNoSamples, and the rate is 0 - bias.
  const auto none = drtr::preintegrate_gyro<double>({}, 0.01, times);
  EXPECT_EQ(none.coverage.status, drtr::GyroStatus::kNoSamples);
  EXPECT_FALSE(none.coverage.usable());
  EXPECT_NEAR(none.theta.back(), -0.01 * none.tau.back(), 1e-15);
  const std::vector<drtr::GyroSample> nans = {
      {kT0, std::nan("")}, {kT0 + 100000, std::nan("")}, {kT0 + 300000, std::nan("")}};
  EXPECT_EQ(drtr::preintegrate_gyro<double>(nans, 0.0, times).coverage.status,
            drtr::GyroStatus::kNoSamples);
}

TEST(GyroPreintegration, BadInputThrows) {
  auto samples = sample_signal([](double) { return 0.5; }, kT0, kT0 + 300000, 5000);
  const auto times = azimuth_times(kT0 + 2000);
  auto code_of = [](auto&& f) {
    try {
      f();
    } catch (const drtr::Error& e) {
      return static_cast<int>(e.code());
    }
    return -1;
  };
  const int inconsistent = static_cast<int>(drtr::ErrorCode::kInconsistent);
  auto repeated = samples;
  repeated[10].time_us = repeated[9].time_us;
  EXPECT_EQ(code_of([&] { drtr::preintegrate_gyro<double>(repeated, 0.0, times); }), inconsistent);
  auto swapped = samples;
  std::swap(swapped[30].time_us, swapped[31].time_us);
  EXPECT_EQ(code_of([&] { drtr::preintegrate_gyro<double>(swapped, 0.0, times); }), inconsistent);
  auto bad_times = times;
  bad_times[100] = bad_times[99];
  EXPECT_EQ(code_of([&] { drtr::preintegrate_gyro<double>(samples, 0.0, bad_times); }),
            inconsistent);
  EXPECT_EQ(code_of([&] { drtr::relative_pose_with_gyro<double>(samples, 0.0, kT0 + 10, kT0,
                                                                Eigen::Vector2d::Zero()); }),
            inconsistent);
  EXPECT_EQ(code_of([&] { drtr::preintegrate_gyro<double>(samples, std::nan(""), times); }),
            static_cast<int>(drtr::ErrorCode::kInvalidArgument));
  EXPECT_EQ(code_of([&] { drtr::preintegrate_gyro<double>(samples, 0.0, {}); }),
            static_cast<int>(drtr::ErrorCode::kInvalidArgument));
}

// ---------------------------------------------------------------------------------------------
// Gyro bias

// Gyro samples of a drive that stands still for `stationary_s` seconds and then turns, split into
// 250 ms scans, with the speed the odometry would report for each scan.
struct BiasDrive {
  std::vector<std::vector<drtr::GyroSample>> scans;
  std::vector<double> speeds;
};

BiasDrive make_bias_drive(double stationary_s, double total_s, double bias, std::uint64_t seed) {
  const std::int64_t still_until = kT0 + static_cast<std::int64_t>(stationary_s * 1e6);
  const drtr::sim::MotionFunction motion = [&](std::int64_t t) {
    drtr::sim::MotionState s;
    s.time_us = t;
    s.yaw_rate =
        t < still_until ? 0.0 : 0.3 * std::sin(static_cast<double>(t - still_until) * 1e-6);
    return s;
  };
  drtr::sim::GyroModelOptions gyro;
  gyro.bias = bias;
  gyro.seed = seed;
  const auto samples =
      drtr::sim::simulate_gyro(motion, kT0, kT0 + static_cast<std::int64_t>(total_s * 1e6), gyro);
  BiasDrive drive;
  drtr::sim::Rng rng(seed + 1000);
  const std::int64_t period = 250000;
  for (std::int64_t start = kT0; start + period <= samples.back().time_us + 1; start += period) {
    std::vector<drtr::GyroSample> scan;
    for (const auto& s : samples)
      if (s.time_us >= start && s.time_us < start + period) scan.push_back(s);
    drive.scans.push_back(scan);
    drive.speeds.push_back(start + period <= still_until ? rng.uniform(0.0, 0.02)
                                                         : 5.0 + rng.uniform(-0.5, 0.5));
  }
  return drive;
}

TEST(GyroBias, RecoversBiasAfterStationaryStart) {
  const double bias = 0.002;  // gyro_model.hpp's default, with its default noise (1.4e-3 rad/s)
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const BiasDrive drive = make_bias_drive(3.0, 10.0, bias, seed);
    drtr::GyroBiasEstimator estimator;
    std::size_t k = 0;
    for (; k < 12; ++k) estimator.add_scan(drive.scans[k], drive.speeds[k]);  // the first 3 s
    ASSERT_TRUE(estimator.initialised())
        << "seed " << seed << ", " << estimator.init_time() << " s";
    EXPECT_NEAR(estimator.bias(), bias, 0.1 * bias) << "seed " << seed;
    // Moving (and turning): the bias must not change at all.
    const double after_still = estimator.bias();
    const int used = estimator.used_scans();
    for (; k < drive.scans.size(); ++k)
      EXPECT_EQ(estimator.add_scan(drive.scans[k], drive.speeds[k]), 0);
    EXPECT_EQ(estimator.bias(), after_still);
    EXPECT_EQ(estimator.used_scans(), used);
    EXPECT_EQ(estimator.discarded_scans(), 1) << "the guard scan before moving off";
    // corrected() removes it.
    EXPECT_EQ(estimator.corrected(0.01), 0.01 - after_still);
    EXPECT_EQ(estimator.corrected(drive.scans[0])[3].yaw_rate,
              drive.scans[0][3].yaw_rate - after_still);
  }
}

TEST(GyroBias, NeedsARunOfStationaryScansAndAGuard) {
  const auto scan = [](std::int64_t start, double rate) {
    std::vector<drtr::GyroSample> s;
    for (int i = 0; i < 50; ++i) s.push_back({start + i * 5000, rate});
    return s;
  };
  drtr::GyroBiasEstimator::Options options;
  options.initial_bias = 0.123;
  drtr::GyroBiasEstimator estimator(options);
  EXPECT_EQ(estimator.bias(), 0.123);
  // Two stationary scans, then motion: a run too short, nothing used.
  EXPECT_EQ(estimator.add_scan(scan(0, 0.01), 0.0), 0);
  EXPECT_EQ(estimator.add_scan(scan(250000, 0.01), 0.01), 0);
  EXPECT_EQ(estimator.add_scan(scan(500000, 0.5), 2.0), 0);
  EXPECT_EQ(estimator.used_scans(), 0);
  EXPECT_EQ(estimator.discarded_scans(), 2);
  // A NaN speed (failed solve) counts as moving; so does a speed at the threshold.
  EXPECT_EQ(estimator.add_scan(scan(750000, 0.01), 0.0), 0);
  EXPECT_EQ(estimator.add_scan(scan(1000000, 0.01), std::nan("")), 0);
  EXPECT_EQ(estimator.add_scan(scan(1250000, 0.01), 0.05), 0);
  EXPECT_EQ(estimator.stationary_run(), 0);
  // A long stop: the third scan releases two (one held back as the guard), and so on. Noise-free
  // rate 0.01 for 2 s initialises to 0.01.
  std::int64_t t = 2000000;
  int used = 0;
  for (int k = 0; k < 10; ++k, t += 250000) used += estimator.add_scan(scan(t, 0.01), 0.0);
  EXPECT_EQ(used, 9);
  EXPECT_TRUE(estimator.initialised());
  EXPECT_NEAR(estimator.bias(), 0.01, 1e-15);
  // (B4): one more used scan of mean 0.03 moves the estimate by alpha (0.01) of the difference;
  // the NaN sample is skipped, not averaged.
  auto with_nan = scan(t, 0.03);
  with_nan[7].yaw_rate = std::nan("");
  EXPECT_EQ(estimator.add_scan(with_nan, 0.0), 1);  // releases the previous (0.01) scan
  EXPECT_NEAR(estimator.bias(), 0.01, 1e-15);
  EXPECT_EQ(estimator.add_scan(scan(t + 250000, 0.03), 0.0), 1);  // releases with_nan
  EXPECT_NEAR(estimator.bias(), 0.99 * 0.01 + 0.01 * 0.03, 1e-15);
  EXPECT_EQ(estimator.non_finite_skipped(), 1);
  estimator.reset();
  EXPECT_FALSE(estimator.initialised());
  EXPECT_EQ(estimator.bias(), 0.123);
}

TEST(GyroBias, RejectsBadOptions) {
  drtr::GyroBiasEstimator::Options o;
  o.ema_alpha = 0;
  EXPECT_THROW(drtr::GyroBiasEstimator{o}, drtr::Error);
  o = {};
  o.min_run = 0;
  EXPECT_THROW(drtr::GyroBiasEstimator{o}, drtr::Error);
  o = {};
  o.init_duration = -1;
  EXPECT_THROW(drtr::GyroBiasEstimator{o}, drtr::Error);
}

// ---------------------------------------------------------------------------------------------
// Undistortion

template <typename Scalar>
struct UndistortionTolerances;
template <>
struct UndistortionTolerances<float> {
  static constexpr float kStepV = 0.5f;    // [m/s] h is affine in v: no truncation error
  static constexpr float kStepW = 0.05f;   // [rad/s]
  static constexpr double kJacobian = 2e-3;
  static constexpr double kFastVsLiteral = 2e-6;  // relative to max(1, |h|)
  static constexpr double kRoundTrip = 2e-4;      // [m]
};
template <>
struct UndistortionTolerances<double> {
  static constexpr double kStepV = 1e-3;
  static constexpr double kStepW = 1e-5;
  static constexpr double kJacobian = 1e-7;
  static constexpr double kFastVsLiteral = 1e-13;
  static constexpr double kRoundTrip = 1e-6;
};

template <typename Scalar>
class UndistortionTest : public ::testing::Test {};
using ScalarTypes = ::testing::Types<float, double>;
TYPED_TEST_SUITE(UndistortionTest, ScalarTypes);

// A RAS6-like scan layout: 400 azimuths over 250 ms, alternating chirps (row 0 down, as on the
// real frame), and the gyro preintegration of a ramp w(t) = 0.3 + 2 t rad/s.
template <typename Scalar>
struct TestScan {
  std::vector<std::int64_t> times;
  std::vector<drtr::AzimuthConstants<Scalar>> azimuths;
  drtr::GyroPreintegration<Scalar> gyro;
  std::vector<drtr::GyroSample> samples;
};

template <typename Scalar>
TestScan<Scalar> make_test_scan() {
  TestScan<Scalar> s;
  s.times = azimuth_times(kT0, 400);
  for (std::size_t n = 0; n < s.times.size(); ++n) {
    const double sign = n % 2 ? 1.0 : -1.0;
    s.azimuths.push_back(drtr::AzimuthConstants<Scalar>::make(
        2 * kPi * static_cast<double>(n) / 400, static_cast<double>(s.times[n] - kT0) * 1e-6,
        sign * kBeta));
  }
  s.samples = sample_signal([](double t) { return 0.3 + 2.0 * t; }, kT0 - 5000, kT0 + 300000, 5000);
  s.gyro = drtr::preintegrate_gyro<Scalar>(s.samples, 0.0, s.times);
  return s;
}

TYPED_TEST(UndistortionTest, FastPathMatchesLiteralFormula) {
  using Scalar = TypeParam;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  const auto scan = make_test_scan<Scalar>();
  drtr::Undistortion<Scalar> with_gyro(scan.azimuths, scan.gyro);
  drtr::Undistortion<Scalar> without_gyro(scan.azimuths);
  EXPECT_EQ(with_gyro.model(), drtr::MotionModel::kWithGyro);
  EXPECT_EQ(without_gyro.model(), drtr::MotionModel::kWithoutGyro);
  const Vector2 v(Scalar(9.5), Scalar(-1.25));
  const Scalar w = Scalar(0.7);
  with_gyro.set_state(v);
  without_gyro.set_state(v, w);
  const double tol = UndistortionTolerances<Scalar>::kFastVsLiteral;
  for (int n = 0; n < 400; n += 13) {
    const auto& a = scan.azimuths[static_cast<std::size_t>(n)];
    const Scalar alpha = static_cast<Scalar>(2 * kPi * n / 400);
    for (Scalar r : {Scalar(4.1), Scalar(37.3), Scalar(69.9)}) {
      const Vector2 lit_g = drtr::undistort_point_with_gyro<Scalar>(
          v, scan.gyro.theta[static_cast<std::size_t>(n)], scan.gyro.A[static_cast<std::size_t>(n)],
          alpha, r, a.doppler);
      const Vector2 lit =
          drtr::undistort_point_without_gyro<Scalar>(v, w, a.tau, alpha, r, a.doppler);
      ASSERT_TRUE(near(with_gyro(n, r), lit_g, tol)) << "with gyro, azimuth " << n << ", r " << r;
      ASSERT_TRUE(near(without_gyro(n, r), lit, tol)) << "without gyro, azimuth " << n;
    }
    // The row's pose is the azimuth's pose in the scan-start frame.
    const auto& row = without_gyro.row(n);
    EXPECT_NEAR(static_cast<double>(row.pose().angle()), static_cast<double>(w * a.tau), 1e-6);
    EXPECT_TRUE(near(row.position, a.tau * v, tol));
  }
}

TYPED_TEST(UndistortionTest, JacobiansAgainstFiniteDifferences) {
  using Scalar = TypeParam;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;
  using Tol = UndistortionTolerances<Scalar>;
  const auto scan = make_test_scan<Scalar>();
  drtr::Undistortion<Scalar> with_gyro(scan.azimuths, scan.gyro);
  drtr::Undistortion<Scalar> without_gyro(scan.azimuths);
  const std::vector<Vector2> velocities = {Vector2(Scalar(9.5), Scalar(-1.25)),
                                           Vector2(Scalar(-3), Scalar(0.5)), Vector2::Zero()};
  for (const Vector2& v : velocities) {
    for (Scalar w : {Scalar(0.7), Scalar(-1.9), Scalar(0)}) {
      with_gyro.set_state(v);
      without_gyro.set_state(v, w);
      // Up- and down-chirp rows (odd and even), early and late in the scan.
      for (int n : {1, 2, 137, 250, 398, 399}) {
        const auto& a = scan.azimuths[static_cast<std::size_t>(n)];
        const auto nz = static_cast<std::size_t>(n);
        const Scalar alpha = static_cast<Scalar>(2 * kPi * n / 400);
        for (Scalar r : {Scalar(4.1), Scalar(69.9)}) {
          Matrix2 J_g, J;
          Vector2 J_w, J_w_g;
          with_gyro(n, r, &J_g, &J_w_g);
          without_gyro(n, r, &J, &J_w);
          Matrix2 fd_g, fd;
          for (int i = 0; i < 2; ++i) {
            Vector2 d = Vector2::Zero();
            d[i] = Tol::kStepV;
            fd_g.col(i) = (drtr::undistort_point_with_gyro<Scalar>(v + d, scan.gyro.theta[nz],
                                                                    scan.gyro.A[nz], alpha, r,
                                                                    a.doppler) -
                           drtr::undistort_point_with_gyro<Scalar>(v - d, scan.gyro.theta[nz],
                                                                    scan.gyro.A[nz], alpha, r,
                                                                    a.doppler)) /
                          (2 * Tol::kStepV);
            fd.col(i) = (drtr::undistort_point_without_gyro<Scalar>(v + d, w, a.tau, alpha, r,
                                                                     a.doppler) -
                         drtr::undistort_point_without_gyro<Scalar>(v - d, w, a.tau, alpha, r,
                                                                     a.doppler)) /
                        (2 * Tol::kStepV);
          }
          const Vector2 fd_w =
              (drtr::undistort_point_without_gyro<Scalar>(v, w + Tol::kStepW, a.tau, alpha, r,
                                                          a.doppler) -
               drtr::undistort_point_without_gyro<Scalar>(v, w - Tol::kStepW, a.tau, alpha, r,
                                                          a.doppler)) /
              (2 * Tol::kStepW);
          ASSERT_TRUE(near(J_g, fd_g, Tol::kJacobian)) << "dh/dv with gyro, azimuth " << n;
          ASSERT_TRUE(near(J, fd, Tol::kJacobian)) << "dh/dv without gyro, azimuth " << n;
          ASSERT_TRUE(near(J_w, fd_w, Tol::kJacobian))
              << "dh/dw, azimuth " << n << ", r " << r << ", w " << w;
          EXPECT_TRUE(J_w_g.isZero()) << "no yaw-rate state with gyro";
        }
      }
    }
  }
}

// The constant twist (U6)/(U7): the fast rows against the literal arc (double, through se2.hpp's
// exp), and dh/dv, dh/dw against finite differences of it, on up- and down-chirp rows early and
// late in the scan, turning both ways, straight, and past the series' range (w tau up to 0.6).
TYPED_TEST(UndistortionTest, ConstantTwistMatchesTheArcAndItsJacobians) {
  using Scalar = TypeParam;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;
  const auto scan = make_test_scan<Scalar>();
  drtr::Undistortion<Scalar> twist(scan.azimuths, drtr::MotionModel::kConstantTwist);
  EXPECT_EQ(twist.model(), drtr::MotionModel::kConstantTwist);
  const double tol = UndistortionTolerances<Scalar>::kFastVsLiteral * 10;
  const double jac_tol = std::is_same_v<Scalar, float> ? 2e-3 : 1e-6;
  const double hv = 1e-4, hw = 1e-6;
  for (const Eigen::Vector2d& v : {Eigen::Vector2d(22.0, 1.1), Eigen::Vector2d(-3.0, 0.5)}) {
    for (double w : {0.4, -1.9, 0.0, 2.4}) {
      twist.set_state(v.cast<Scalar>(), static_cast<Scalar>(w));
      for (int n : {1, 2, 137, 250, 398, 399}) {
        const auto& a = scan.azimuths[static_cast<std::size_t>(n)];
        const double alpha = 2 * kPi * n / 400, tau = static_cast<double>(a.tau);
        const double c = static_cast<double>(a.doppler);
        for (double r : {4.1, 69.9}) {
          const auto lit = [&](const Eigen::Vector2d& vv, double ww) {
            return drtr::undistort_point_constant_twist(vv, ww, tau, alpha, r, c);
          };
          Matrix2 J;
          Vector2 J_w;
          const Vector2 p = twist(n, static_cast<Scalar>(r), &J, &J_w);
          ASSERT_LT((p.template cast<double>() - lit(v, w)).norm(), tol * std::max(1.0, r))
              << "azimuth " << n << ", w " << w;
          Eigen::Matrix2d fd;
          for (int i = 0; i < 2; ++i) {
            Eigen::Vector2d d = Eigen::Vector2d::Zero();
            d[i] = hv;
            fd.col(i) = (lit(v + d, w) - lit(v - d, w)) / (2 * hv);
          }
          const Eigen::Vector2d fd_w = (lit(v, w + hw) - lit(v, w - hw)) / (2 * hw);
          ASSERT_TRUE(near(J.template cast<double>().eval(), fd, jac_tol)) << "dh/dv, azimuth " << n;
          ASSERT_TRUE(near(J_w.template cast<double>().eval(), fd_w, jac_tol * std::max(1.0, r)))
              << "dh/dw, azimuth " << n << ", r " << r << ", w " << w;
        }
        // The Doppler term's velocity is the body velocity itself.
        EXPECT_TRUE(near(twist.row(n).velocity, v.cast<Scalar>().eval(), 1e-6));
      }
    }
  }
  EXPECT_THROW(drtr::Undistortion<Scalar>(scan.azimuths, drtr::MotionModel::kWithGyro), drtr::Error);
}

TYPED_TEST(UndistortionTest, DopplerSignConventions) {
  using Scalar = TypeParam;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  const double tol = 1e-5;
  // Moving straight ahead at 10 m/s, no rotation, point 50 m dead ahead, observed at tau = 0.
  // An up-chirp azimuth (s = +1) measures it at 50 + beta * 10 [m], a down-chirp one at
  // 50 - beta * 10; h removes the shift.
  const Scalar beta = static_cast<Scalar>(kBeta);
  std::vector<drtr::AzimuthConstants<Scalar>> az = {
      drtr::AzimuthConstants<Scalar>::make(0.0, 0.0, kBeta),
      drtr::AzimuthConstants<Scalar>::make(0.0, 0.0, -kBeta),
      drtr::AzimuthConstants<Scalar>::make(kPi / 2, 0.0, kBeta),  // abeam: no radial velocity
      drtr::AzimuthConstants<Scalar>::make(kPi, 0.0, kBeta)};     // behind: receding
  drtr::Undistortion<Scalar> h(az);
  h.set_state(Vector2(Scalar(10), Scalar(0)), Scalar(0));
  EXPECT_TRUE(near(h(0, Scalar(50) + beta * 10), Vector2(Scalar(50), Scalar(0)), tol));
  EXPECT_TRUE(near(h(1, Scalar(50) - beta * 10), Vector2(Scalar(50), Scalar(0)), tol));
  EXPECT_TRUE(near(h(2, Scalar(50)), Vector2(Scalar(0), Scalar(50)), tol));
  EXPECT_TRUE(near(h(3, Scalar(50) - beta * 10), Vector2(Scalar(-50), Scalar(0)), tol));
  // Without gyro the Doppler velocity is R(theta_n)^T v: after a quarter turn right (w tau =
  // pi/2) the start-frame velocity (10, 0) points along the radar's -y, so the beam at alpha =
  // -pi/2 closes at 10 m/s and an up-chirp measures +beta * 10.
  std::vector<drtr::AzimuthConstants<Scalar>> late = {
      drtr::AzimuthConstants<Scalar>::make(-kPi / 2, 0.25, kBeta)};
  drtr::Undistortion<Scalar> h_late(late);
  h_late.set_state(Vector2(Scalar(10), Scalar(0)), static_cast<Scalar>(2 * kPi));
  EXPECT_TRUE(near(h_late.row(0).velocity, Vector2(Scalar(0), Scalar(-10)), tol));
  // Radar at (2.5, 0) heading +y (start frame); beam -pi/2 in its frame is start-frame +x.
  EXPECT_TRUE(near(h_late(0, Scalar(20) + beta * 10), Vector2(Scalar(22.5), Scalar(0)), tol));
  // With gyro the Doppler velocity is v itself (body frame), whatever theta_n.
  drtr::GyroPreintegration<Scalar> g;
  g.tau = {Scalar(0.25)};
  g.theta = {static_cast<Scalar>(kPi / 2)};
  g.A = {Eigen::Matrix<Scalar, 2, 2>::Zero()};
  drtr::Undistortion<Scalar> h_gyro(late, g);
  h_gyro.set_state(Vector2(Scalar(0), Scalar(-10)));
  EXPECT_TRUE(near(h_gyro.row(0).velocity, Vector2(Scalar(0), Scalar(-10)), tol));
  EXPECT_TRUE(near(h_gyro(0, Scalar(20) + beta * 10), Vector2(Scalar(20), Scalar(0)), tol));

  // Chirp flags to signs (DopplerOptions).
  auto scan = drtr::ScanImage<Scalar>::zeros(drtr::sensor_parameters<drtr::RAS6>(), 4, 8);
  for (int n = 0; n < 4; ++n) scan.time_us[static_cast<std::size_t>(n)] = kT0 + n * 625;
  scan.up_chirp = {0, 1, 0, 1};
  const auto devkit = drtr::azimuth_constants<Scalar>(scan);
  EXPECT_NEAR(devkit[0].doppler, -kBeta, 1e-7);
  EXPECT_NEAR(devkit[1].doppler, kBeta, 1e-7);
  EXPECT_NEAR(devkit[3].tau, 3 * 625e-6, 1e-9);
  EXPECT_NEAR(devkit[1].direction[1], std::sin(2 * kPi / 4), 1e-6);
  drtr::DopplerOptions dro_mapping;
  dro_mapping.up_chirp_sign = -1;
  EXPECT_NEAR(drtr::azimuth_constants<Scalar>(scan, dro_mapping)[1].doppler, -kBeta, 1e-7);
  drtr::DopplerOptions off;
  off.beta = 0.0;
  EXPECT_EQ(drtr::azimuth_constants<Scalar>(scan, off)[1].doppler, Scalar(0));
  auto ras3 = drtr::ScanImage<Scalar>::zeros(drtr::sensor_parameters<drtr::RAS3>(), 2, 8);
  ras3.time_us = {kT0, kT0 + 625};
  ras3.up_chirp = {0, 1};  // ignored: no alternating chirps
  drtr::DopplerOptions negative;
  negative.constant_chirp_sign = -1;
  const auto c3 = drtr::azimuth_constants<Scalar>(ras3, negative);
  EXPECT_NEAR(c3[0].doppler, -kBeta, 1e-7);  // RAS3's kappa is 0.944 too
  EXPECT_NEAR(c3[1].doppler, -kBeta, 1e-7);
  drtr::DopplerOptions bad;
  bad.up_chirp_sign = 0.5;
  EXPECT_THROW(drtr::azimuth_constants<Scalar>(scan, bad), drtr::Error);
  scan.time_us[2] = scan.time_us[1];
  EXPECT_THROW(drtr::azimuth_constants<Scalar>(scan), drtr::Error);
  // A preintegration of the wrong size.
  EXPECT_THROW(drtr::Undistortion<Scalar>(devkit, g), drtr::Error);
}

// Wraps to (-pi, pi].
double wrap(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}

TYPED_TEST(UndistortionTest, StaticPointRoundTripWithoutGyro) {
  // Forward simulation: the radar starts at the scan-start origin, moves at v (start frame) and
  // turns at w; its beam sweeps alpha(tau) = alpha_0 + 2 pi tau / 0.25 s. A static point P is
  // seen when the beam crosses its bearing; the measured range carries the Doppler shift
  // s beta d^T v_n. h of that measurement must give P back.
  using Scalar = TypeParam;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  const Eigen::Vector2d v(9.0, 0.8);
  const double w = 0.6, alpha0 = 0.3, period = 0.25;
  const std::vector<Eigen::Vector2d> points = {{30, 5},  {-12, 40}, {-60, -3},
                                               {5, -25}, {4, 1},    {50, 48}};
  int checked = 0;
  for (const Eigen::Vector2d& P : points) {
    // Bearing minus beam angle, wrapped; it falls by 2 pi per revolution, so it crosses zero
    // once (from + to -) away from the wrap.
    auto mismatch = [&](double tau) {
      const Eigen::Vector2d q = rotation(w * tau).transpose() * (P - v * tau);
      return wrap(std::atan2(q[1], q[0]) - (alpha0 + 2 * kPi * tau / period));
    };
    double lo = -1, hi = -1;
    const int steps = 4000;
    for (int i = 0; i < steps; ++i) {
      const double a = period * i / steps, b = period * (i + 1) / steps;
      const double fa = mismatch(a), fb = mismatch(b);
      if (fa >= 0 && fb < 0 && fa - fb < 1) {
        lo = a;
        hi = b;
        break;
      }
    }
    if (lo < 0) continue;  // seen in the next revolution only
    for (int i = 0; i < 200; ++i) {
      const double mid = (lo + hi) / 2;
      (mismatch(mid) >= 0 ? lo : hi) = mid;
    }
    const double tau = (lo + hi) / 2;
    const double alpha = alpha0 + 2 * kPi * tau / period;
    const Eigen::Vector2d q = rotation(w * tau).transpose() * (P - v * tau);
    const Eigen::Vector2d d(std::cos(alpha), std::sin(alpha));
    ASSERT_NEAR((q.normalized() - d).norm(), 0.0, 1e-12);
    const Eigen::Vector2d v_n = rotation(w * tau).transpose() * v;
    for (double s : {1.0, -1.0}) {
      const double r_measured = q.norm() + s * kBeta * d.dot(v_n);
      drtr::Undistortion<Scalar> h({drtr::AzimuthConstants<Scalar>::make(alpha, tau, s * kBeta)});
      h.set_state(v.cast<Scalar>(), static_cast<Scalar>(w));
      const Vector2 p = h(0, static_cast<Scalar>(r_measured));
      EXPECT_LT((p.template cast<double>() - P).norm(), UndistortionTolerances<Scalar>::kRoundTrip)
          << "point " << P.transpose() << ", s " << s << ", tau " << tau;
      ++checked;
    }
  }
  EXPECT_GE(checked, 8);
}

TYPED_TEST(UndistortionTest, StaticPointRoundTripWithGyro) {
  // The radar turns at the ramp w(t) = 0.3 + 2 t [rad/s] of make_test_scan and moves at body
  // velocity v (constant in the rotating radar frame). Its true pose at azimuth n comes from the
  // exact theta and a fine Simpson integral; a static point on azimuth n's beam at true range
  // rho is measured at rho + s_n beta d_n^T v. h (preintegrated gyro, trapezoid A_n) maps it
  // back to the point.
  using Scalar = TypeParam;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  const auto scan = make_test_scan<Scalar>();
  const Eigen::Vector2d v(8.0, -0.5);
  drtr::Undistortion<Scalar> h(scan.azimuths, scan.gyro);
  h.set_state(v.cast<Scalar>());
  for (int n : {1, 2, 99, 200, 333, 399}) {
    const auto nz = static_cast<std::size_t>(n);
    const double tau = static_cast<double>(scan.times[nz] - kT0) * 1e-6;
    const auto theta = [](double t) { return 0.3 * t + t * t; };  // integral of 0.3 + 2 t
    const Eigen::Matrix2d A = simpson_rotation_integral(theta, tau, 20000);
    const double alpha = 2 * kPi * n / 400;
    const Eigen::Vector2d d(std::cos(alpha), std::sin(alpha));
    const double s = n % 2 ? 1.0 : -1.0;
    for (double rho : {4.5, 33.0, 69.0}) {
      const Eigen::Vector2d P = rotation(theta(tau)) * (rho * d) + A * v;
      const double r_measured = rho + s * kBeta * d.dot(v);
      const Vector2 p = h(n, static_cast<Scalar>(r_measured));
      EXPECT_LT((p.template cast<double>() - P).norm(), UndistortionTolerances<Scalar>::kRoundTrip)
          << "azimuth " << n << ", range " << rho;
    }
  }
}

}  // namespace
