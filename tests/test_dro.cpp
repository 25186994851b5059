// tests/test_dro.cpp: DRO's correlation objective (C1)-(C4) and its maximisers (R1)-(R3), (N1)-(N3)
// of drtr/odometry/correlation_objective.hpp and odometry_solver.hpp, on an analytic map (a sum of
// Gaussian blobs whose value, gradient and Hessian are exact), so that the checks isolate the
// objective and the solvers from the smoothed scan: gradients against central finite differences
// in float and double, the Newton model's Hessian against finite differences of its gradient, the
// robust weights, and both solvers recovering a known motion with and without gyro.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/odometry/correlation_objective.hpp"
#include "drtr/odometry/gyro_preintegration.hpp"
#include "drtr/odometry/odometry_solver.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/undistortion.hpp"
#include "drtr/sim/random.hpp"

namespace {

constexpr double kRangeResolution = 0.05;  // [m]
constexpr double kRangeOffset = -0.1;      // [m]
constexpr int kRows = 64;
constexpr int kBins = 1400;  // 70 m
constexpr double kScanSeconds = 0.25;

// Mbar(p) = sum_k a_k exp(-|p - c_k|^2 / (2 s^2)) with exact derivatives; "inside" within 100 m.
template <typename Scalar>
struct BlobMap {
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;
  std::vector<Eigen::Vector2d> centres;
  std::vector<double> amplitudes;
  double sigma = 0.3;  // [m]

  void eval(const Vector2& p, double& value, Eigen::Vector2d& grad, Eigen::Matrix2d& hess) const {
    value = 0;
    grad.setZero();
    hess.setZero();
    const Eigen::Vector2d q = p.template cast<double>();
    const double s2 = sigma * sigma;
    for (std::size_t k = 0; k < centres.size(); ++k) {
      const Eigen::Vector2d d = q - centres[k];
      const double r2 = d.squaredNorm();
      if (r2 > 50 * s2) continue;
      const double g = amplitudes[k] * std::exp(-r2 / (2 * s2));
      value += g;
      grad += -g / s2 * d;
      hess += g / s2 * (d * d.transpose() / s2 - Eigen::Matrix2d::Identity());
    }
  }
  bool sample(const Vector2& p, Scalar& value, Vector2* gradient = nullptr) const {
    double v;
    Eigen::Vector2d g;
    Eigen::Matrix2d h;
    eval(p, v, g, h);
    value = static_cast<Scalar>(v);
    if (gradient) *gradient = g.cast<Scalar>();
    return p.template cast<double>().norm() < 100;
  }
  bool sample_smooth(const Vector2& p, Scalar& value, Vector2& gradient, Matrix2& hessian) const {
    double v;
    Eigen::Vector2d g;
    Eigen::Matrix2d h;
    eval(p, v, g, h);
    value = static_cast<Scalar>(v);
    gradient = g.cast<Scalar>();
    hessian = h.cast<Scalar>();
    return p.template cast<double>().norm() < 100;
  }
};

drtr::ScanImaged toy_scan() {
  drtr::SensorParameters sensor = drtr::sensor_parameters<drtr::RAS6>();
  sensor.range_resolution = kRangeResolution;
  sensor.range_offset = kRangeOffset;
  sensor.bins = kBins;
  sensor.azimuths = kRows;
  auto scan = drtr::ScanImaged::zeros(sensor, kRows, kBins);
  for (int n = 0; n < kRows; ++n) {
    scan.time_us[n] = 1'000'000 + static_cast<std::int64_t>(std::llround(n * kScanSeconds / kRows * 1e6));
    scan.angle[n] = 2 * M_PI * n / kRows;
    scan.up_chirp[n] = static_cast<std::uint8_t>(n % 2);
  }
  return scan;
}

// A preprocessed scan with `count` random pixels at 5-65 m, values in (0.2, 1].
template <typename Scalar>
drtr::PreprocessedScan<Scalar> random_pixels(int count, std::uint64_t seed) {
  drtr::sim::Rng rng(seed);
  drtr::PreprocessedScan<Scalar> pre;
  pre.image = drtr::ImageX<Scalar>::Zero(kRows, kBins);
  // Returns at least 2 m apart (at rest), so that the blobs of map_at_truth hardly overlap and
  // the optimum of J is the true state.
  std::vector<Eigen::Vector2d> points;
  while (static_cast<int>(points.size()) < count) {
    const int row = static_cast<int>(rng.uniform(0, kRows - 1e-9));
    const int bin = static_cast<int>(rng.uniform(100, 1300));
    const double a = 2 * M_PI * row / kRows, r = bin * kRangeResolution;
    const Eigen::Vector2d p(r * std::cos(a), r * std::sin(a));
    bool far = true;
    for (const auto& q : points) far = far && (p - q).norm() > 2.0;
    if (!far) continue;
    points.push_back(p);
    pre.image(row, bin) = static_cast<Scalar>(rng.uniform(0.2, 1.0));
  }
  for (int n = 0; n < kRows; ++n)
    for (int m = 0; m < kBins; ++m)
      if (pre.image(n, m) > 0) pre.pixels.push_back({n, m, pre.image(n, m)});
  pre.first_bin = 0;
  pre.last_bin = kBins - 1;
  return pre;
}

// The map made of the pixels' own positions at a true state: J is maximal there.
template <typename Scalar>
BlobMap<Scalar> map_at_truth(const drtr::PreprocessedScan<Scalar>& pre,
                             const drtr::Undistortion<Scalar>& h_true,
                             const drtr::SE2<Scalar>& T_map_scan) {
  BlobMap<Scalar> map;
  for (const auto& p : pre.pixels) {
    const Scalar r = static_cast<Scalar>((p.bin + 0.5) * kRangeResolution + kRangeOffset);
    map.centres.push_back((T_map_scan * h_true(p.row, r)).template cast<double>());
    map.amplitudes.push_back(1.0);
  }
  return map;
}

std::vector<drtr::GyroSample> constant_gyro(double rate) {
  std::vector<drtr::GyroSample> out;
  for (std::int64_t t = 900'000; t <= 1'400'000; t += 5000) out.push_back({t, rate});
  return out;
}

// A Problem made of the correlation objective alone, as OdometryProblem is without Doppler.
template <typename Scalar, typename Map>
struct DirectProblem {
  drtr::Undistortion<Scalar>& h;
  const drtr::CorrelationObjective<Scalar>& objective;
  const Map& map;
  drtr::SE2<Scalar> T;
  int dimension() const { return h.model() == drtr::MotionModel::kWithGyro ? 2 : 3; }
  void set(const Eigen::Vector3d& x) {
    h.set_state(Eigen::Matrix<Scalar, 2, 1>(static_cast<Scalar>(x[0]), static_cast<Scalar>(x[1])),
                static_cast<Scalar>(x[2]));
  }
  double value(const Eigen::Vector3d& x) {
    set(x);
    return objective.value(h, map, T);
  }
  drtr::ObjectiveDerivatives gradient(const Eigen::Vector3d& x) {
    set(x);
    return objective.gradient(h, map, T);
  }
  drtr::ObjectiveDerivatives smooth_model(const Eigen::Vector3d& x) {
    set(x);
    return objective.smooth_model(h, map, T);
  }
};

template <typename Scalar>
class CorrelationObjectiveTest : public ::testing::Test {};
using ScalarTypes = ::testing::Types<float, double>;
TYPED_TEST_SUITE(CorrelationObjectiveTest, ScalarTypes);

// (C1), (C2): the gradient is the derivative of the value, with and without gyro.
TYPED_TEST(CorrelationObjectiveTest, GradientMatchesFiniteDifferences) {
  using Scalar = TypeParam;
  const bool is_float = std::is_same_v<Scalar, float>;
  const drtr::ScanImaged scan = toy_scan();
  const auto pre = random_pixels<Scalar>(400, 7);
  const drtr::SE2<Scalar> T(Scalar(0.3), Eigen::Matrix<Scalar, 2, 1>(Scalar(2), Scalar(-1)));
  drtr::DopplerOptions dop;
  for (const drtr::MotionModel model : {drtr::MotionModel::kWithoutGyro, drtr::MotionModel::kConstantTwist,
                                        drtr::MotionModel::kWithGyro}) {
    const bool gyro = model == drtr::MotionModel::kWithGyro;
    SCOPED_TRACE(static_cast<int>(model));
    auto az = drtr::azimuth_constants<Scalar>(scan, dop);
    drtr::Undistortion<Scalar> h_true =
        gyro ? drtr::Undistortion<Scalar>(az, drtr::preintegrate_gyro<Scalar>(constant_gyro(0.4), 0.0, scan.time_us))
             : drtr::Undistortion<Scalar>(az, model);
    h_true.set_state(Eigen::Matrix<Scalar, 2, 1>(Scalar(8), Scalar(0.5)), Scalar(0.4));
    const BlobMap<Scalar> map = map_at_truth(pre, h_true, T);
    const drtr::CorrelationObjective<Scalar> objective(pre, kRangeResolution, kRangeOffset);
    drtr::Undistortion<Scalar> h = h_true;
    DirectProblem<Scalar, BlobMap<Scalar>> problem{h, objective, map, T};
    const Eigen::Vector3d x(8.3, 0.2, 0.35);  // off the optimum: a non-zero gradient
    const drtr::ObjectiveDerivatives d = problem.gradient(x);
    EXPECT_NEAR(d.value, problem.value(x), 1e-9 * std::abs(d.value));
    ASSERT_GT(d.gradient.head(problem.dimension()).norm(), 1.0);
    EXPECT_EQ(d.pixels_inside, static_cast<int>(pre.pixels.size()));
    const double step = is_float ? 2e-3 : 1e-6;
    for (int i = 0; i < problem.dimension(); ++i) {
      Eigen::Vector3d a = x, b = x;
      a[i] += step;
      b[i] -= step;
      const double fd = (problem.value(a) - problem.value(b)) / (2 * step);
      EXPECT_NEAR(d.gradient[i], fd, (is_float ? 2e-2 : 1e-6) * std::max(1.0, std::abs(fd)))
          << "component " << i;
    }
    if (gyro) {
      EXPECT_EQ(d.gradient[2], 0.0);
    }
  }
}

// (C3): the Newton Hessian is the derivative of the smooth model's gradient, exactly in v (h is
// affine in v) and up to the neglected curvature of h in w (a few percent here); for the chord and
// the constant twist.
void check_smooth_hessian(drtr::MotionModel model) {
  const drtr::ScanImaged scan = toy_scan();
  const auto pre = random_pixels<double>(400, 11);
  const drtr::SE2<double> T(0.1, Eigen::Vector2d(-3, 1));
  auto az = drtr::azimuth_constants<double>(scan, {});
  drtr::Undistortion<double> h(az, model);
  h.set_state(Eigen::Vector2d(5, -0.4), 0.2);
  const BlobMap<double> map = map_at_truth(pre, h, T);
  const drtr::CorrelationObjective<double> objective(pre, kRangeResolution, kRangeOffset);
  DirectProblem<double, BlobMap<double>> problem{h, objective, map, T};
  const Eigen::Vector3d x(5.2, -0.3, 0.23);
  const drtr::ObjectiveDerivatives d = problem.smooth_model(x);
  // The smooth model of an exact map has the exact gradient.
  const drtr::ObjectiveDerivatives g = problem.gradient(x);
  EXPECT_LT((d.gradient - g.gradient).norm(), 1e-9 * g.gradient.norm());
  const double step = 1e-5;
  Eigen::Matrix3d fd;
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d a = x, b = x;
    a[i] += step;
    b[i] -= step;
    fd.col(i) = (problem.smooth_model(a).gradient - problem.smooth_model(b).gradient) / (2 * step);
  }
  const double scale = fd.cwiseAbs().maxCoeff();
  EXPECT_LT((d.hessian.topLeftCorner<2, 2>() - fd.topLeftCorner<2, 2>()).cwiseAbs().maxCoeff(),
            1e-5 * scale)
      << d.hessian << "\n\n" << fd;
  EXPECT_LT((d.hessian - fd).cwiseAbs().maxCoeff(), 0.05 * scale) << d.hessian << "\n\n" << fd;
  EXPECT_NEAR(d.hessian(0, 2), d.hessian(2, 0), 1e-12 * scale);
}

TEST(CorrelationObjective, SmoothHessianMatchesFiniteDifferencesOfItsGradient) {
  for (const drtr::MotionModel model : {drtr::MotionModel::kWithoutGyro, drtr::MotionModel::kConstantTwist}) {
    SCOPED_TRACE(static_cast<int>(model));
    check_smooth_hessian(model);
  }
}

// (C4): the robust weights of the degraded mode, pixel by pixel.
TEST(CorrelationObjective, DegradedWeightsFollowTheFormula) {
  const drtr::ScanImaged scan = toy_scan();
  const auto pre = random_pixels<double>(50, 3);
  auto az = drtr::azimuth_constants<double>(scan, {});
  drtr::Undistortion<double> h(az);
  h.set_state(Eigen::Vector2d(3, 0), 0.0);
  BlobMap<double> map = map_at_truth(pre, h, drtr::SE2<double>());
  for (double& a : map.amplitudes) a = 1.7;  // |Mbar - I| spans (0, 1] and beyond
  drtr::CorrelationObjective<double> objective(pre, kRangeResolution, kRangeOffset);
  const double unweighted = objective.value(h, map, drtr::SE2<double>());
  objective.set_degraded_weights(h, map, drtr::SE2<double>(), 6.0);
  ASSERT_TRUE(objective.weighted());
  double expected = 0;
  for (const auto& p : pre.pixels) {
    const double r = (p.bin + 0.5) * kRangeResolution + kRangeOffset;
    double m = 0;
    map.sample(h(p.row, r), m);
    const double w = std::pow(1.0 - std::min(std::abs(m - p.value), 1.0), 6.0);
    expected += w * std::pow(m * p.value, 3);
  }
  EXPECT_NEAR(objective.value(h, map, drtr::SE2<double>()), expected, 1e-9 * expected);
  EXPECT_LT(expected, unweighted);
  objective.clear_weights();
  EXPECT_NEAR(objective.value(h, map, drtr::SE2<double>()), unweighted, 1e-12 * unweighted);
  EXPECT_THROW(objective.set_degraded_weights(h, map, drtr::SE2<double>(), -1.0), drtr::Error);
}

TEST(CorrelationObjective, RejectsInconsistentInput) {
  const auto pre = random_pixels<double>(20, 5);
  EXPECT_THROW(drtr::CorrelationObjective<double>(pre, 0.0, 0.0), drtr::Error);
  EXPECT_THROW(drtr::CorrelationObjective<double>(pre, std::nan(""), 0.0), drtr::Error);
  drtr::CorrelationObjective<double> objective(pre, kRangeResolution, kRangeOffset);
  drtr::ScanImaged scan = toy_scan();
  scan.intensity = drtr::ImageX<double>::Zero(8, kBins);
  scan.time_us.resize(8);
  scan.angle.resize(8);
  scan.up_chirp.resize(8);
  drtr::Undistortion<double> h(drtr::azimuth_constants<double>(scan, {}));
  BlobMap<double> map;
  EXPECT_THROW(objective.value(h, map, drtr::SE2<double>()), drtr::Error);  // 8 rows vs 64
}

// Both solvers recover the true motion from a wrong start, with and without gyro; Newton needs
// far fewer objective evaluations than the reference.
TEST(OdometrySolver, BothSolversRecoverTheMotion) {
  const drtr::ScanImaged scan = toy_scan();
  const auto pre = random_pixels<double>(600, 21);
  const drtr::SE2<double> T(-0.4, Eigen::Vector2d(10, 4));
  for (const bool gyro : {false, true}) {
    SCOPED_TRACE(gyro ? "with gyro" : "without gyro");
    auto az = drtr::azimuth_constants<double>(scan, {});
    drtr::Undistortion<double> h =
        gyro ? drtr::Undistortion<double>(az, drtr::preintegrate_gyro<double>(constant_gyro(-0.3), 0.0, scan.time_us))
             : drtr::Undistortion<double>(az);
    const Eigen::Vector3d truth(9.0, -0.6, gyro ? 0.0 : -0.3);
    h.set_state(truth.head<2>(), truth[2]);
    const BlobMap<double> map = map_at_truth(pre, h, T);
    const drtr::CorrelationObjective<double> objective(pre, kRangeResolution, kRangeOffset);
    DirectProblem<double, BlobMap<double>> problem{h, objective, map, T};
    const Eigen::Vector3d x0 = truth + Eigen::Vector3d(0.5, -0.3, gyro ? 0.0 : 0.05);

    const drtr::SolverSummary newton = drtr::solve_newton(problem, x0);
    EXPECT_EQ(newton.status, drtr::SolverStatus::kConverged);
    EXPECT_LT((newton.x - truth).head<2>().norm(), 2e-3);
    EXPECT_LT(std::abs(newton.x[2] - truth[2]), 2e-4);
    EXPECT_GT(newton.value, newton.initial_value);

    // The reference's normalised step moves all components by the same length, and dJ/dw
    // (lever arm r tau) dwarfs dJ/dv, so without gyro it needs far more than its 250 iterations
    // from a 0.5 m/s error; with a larger budget it stops (relative tolerance) within 5 cm/s.
    drtr::GradientAscentOptions ascent_options;
    ascent_options.max_iterations = gyro ? 250 : 5000;
    const drtr::SolverSummary ascent = drtr::solve_gradient_ascent(problem, x0, ascent_options);
    EXPECT_NE(ascent.status, drtr::SolverStatus::kNumericalFailure);
    EXPECT_LT((ascent.x - truth).head<2>().norm(), 5e-2)
        << drtr::to_string(ascent.status) << ", " << ascent.iterations << " iterations";
    EXPECT_GE(newton.value, ascent.value * (1 - 1e-6));
    EXPECT_LT(newton.evaluations, ascent.evaluations);
  }
}

// A concave quadratic with known optimum, a flat function and a NaN, for the status logic.
struct QuadraticProblem {
  int dim = 3;
  Eigen::Vector3d optimum = Eigen::Vector3d(1, -2, 0.5);
  bool flat = false;
  bool nan_after_start = false;
  int calls = 0;
  int dimension() const { return dim; }
  drtr::ObjectiveDerivatives eval(const Eigen::Vector3d& x) {
    drtr::ObjectiveDerivatives d;
    ++calls;
    if (flat) return d;
    const Eigen::Vector3d e = (x - optimum).cwiseProduct(Eigen::Vector3d(1, 4, 9));
    d.value = -0.5 * (x - optimum).dot(e);
    d.gradient = -e;
    d.hessian = Eigen::Vector3d(-1, -4, -9).asDiagonal();
    if (dim == 2) {
      d.gradient[2] = 0;
      d.hessian.row(2).setZero();
      d.hessian.col(2).setZero();
    }
    if (nan_after_start && calls > 1) d.value = std::numeric_limits<double>::quiet_NaN();
    return d;
  }
  double value(const Eigen::Vector3d& x) { return eval(x).value; }
  drtr::ObjectiveDerivatives gradient(const Eigen::Vector3d& x) { return eval(x); }
  drtr::ObjectiveDerivatives smooth_model(const Eigen::Vector3d& x) { return eval(x); }
};

TEST(OdometrySolver, StatusesAndOptions) {
  QuadraticProblem q;
  const drtr::SolverSummary n = drtr::solve_newton(q, Eigen::Vector3d::Zero());
  EXPECT_EQ(n.status, drtr::SolverStatus::kConverged);
  EXPECT_LT((n.x - q.optimum).norm(), 1e-9);
  EXPECT_LE(n.iterations, 3);
  const drtr::SolverSummary a = drtr::solve_gradient_ascent(q, Eigen::Vector3d::Zero());
  EXPECT_LT((a.x - q.optimum).norm(), 1e-3);

  QuadraticProblem q2;
  q2.dim = 2;
  const drtr::SolverSummary n2 = drtr::solve_newton(q2, Eigen::Vector3d(0, 0, 7));
  EXPECT_EQ(n2.x[2], 0.0);  // entries beyond dimension() stay 0
  EXPECT_LT((n2.x.head<2>() - q2.optimum.head<2>()).norm(), 1e-9);

  drtr::GradientAscentOptions few;
  few.max_iterations = 3;
  EXPECT_EQ(drtr::solve_gradient_ascent(q, Eigen::Vector3d::Zero(), few).status,
            drtr::SolverStatus::kMaxIterations);

  QuadraticProblem flat;
  flat.flat = true;
  EXPECT_EQ(drtr::solve_newton(flat, Eigen::Vector3d::Zero()).status, drtr::SolverStatus::kNoProgress);
  EXPECT_EQ(drtr::solve_gradient_ascent(flat, Eigen::Vector3d::Zero()).status,
            drtr::SolverStatus::kNoProgress);

  QuadraticProblem nan;
  nan.nan_after_start = true;
  const drtr::SolverSummary nn = drtr::solve_newton(nan, Eigen::Vector3d::Zero());
  EXPECT_EQ(nn.status, drtr::SolverStatus::kNumericalFailure);
  EXPECT_TRUE(nn.x.allFinite());
  nan.calls = 0;
  EXPECT_EQ(drtr::solve_gradient_ascent(nan, Eigen::Vector3d::Zero()).status,
            drtr::SolverStatus::kNumericalFailure);

  drtr::NewtonOptions bad;
  bad.max_iterations = 0;
  EXPECT_THROW(drtr::solve_newton(q, Eigen::Vector3d::Zero(), bad), drtr::Error);
  drtr::GradientAscentOptions bad_ascent;
  bad_ascent.initial_step = -1;
  EXPECT_THROW(drtr::solve_gradient_ascent(q, Eigen::Vector3d::Zero(), bad_ascent), drtr::Error);
}

// A narrow peak in the yaw rate whose smooth model is far too flat (as DRO's is a scan away from
// the optimum): the Newton step is clipped to max_step and overshoots the peak. Damping alone
// leaves the clipped component at its limit, so the retries repeated the overshoot and the solve
// ended at x0 (kNoProgress); (N2) halves the limit on each rejection: 0.2, 0.1, then 0.05 lands on
// the peak.
struct NarrowPeakProblem {
  double peak = 0.04, width = 0.02;  // [rad/s]
  int dimension() const { return 3; }
  drtr::ObjectiveDerivatives smooth_model(const Eigen::Vector3d& x) {
    drtr::ObjectiveDerivatives d;
    const double e = x[2] - peak;
    const double bump = std::exp(-e * e / (2 * width * width));
    d.value = bump - 0.5 * (x[0] * x[0] + x[1] * x[1]);
    d.gradient = Eigen::Vector3d(-x[0], -x[1], -e / (width * width) * bump);
    d.hessian = Eigen::Vector3d(-1, -1, -1).asDiagonal();  // the too-flat model
    return d;
  }
  double value(const Eigen::Vector3d& x) { return smooth_model(x).value; }
  drtr::ObjectiveDerivatives gradient(const Eigen::Vector3d& x) { return smooth_model(x); }
};

TEST(OdometrySolver, ARejectedClippedStepIsShortenedNotRepeated) {
  NarrowPeakProblem p;
  const drtr::SolverSummary s = drtr::solve_newton(p, Eigen::Vector3d::Zero());
  EXPECT_NE(s.status, drtr::SolverStatus::kNoProgress);
  EXPECT_GE(s.iterations, 1);
  EXPECT_GT(s.value, s.initial_value + 0.5);  // J(x0) = exp(-2) = 0.14, the peak 1
  EXPECT_NEAR(s.x[2], p.peak, 0.015);
  EXPECT_EQ(s.x.head<2>(), Eigen::Vector2d::Zero());
}

}  // namespace
