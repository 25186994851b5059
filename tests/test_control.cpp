// tests/test_control.cpp: the path tracker of ALGORITHMS.md section 5: the unicycle model's step and
// Jacobians, the reference path's queries, and the MPC in closed loop with a noise-free plant (the
// same model and lag, control period 0.1 s, the first input applied, the applied input measured).
#include "drtr/control/mpc_tracker.hpp"
#include "drtr/control/reference_path.hpp"
#include "drtr/control/unicycle_model.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include "expect_error.hpp"

namespace drtr {
namespace {

using test::expect_error;

constexpr double kPi = 3.14159265358979323846;
constexpr double kControlPeriod = 0.1;  // [s]
constexpr double kWindow = 10.0;        // [m] the projection window the caller passes

// ---------------------------------------------------------------------------------------------
// UnicycleModel

TEST(UnicycleModel, JacobiansMatchCentralDifferences) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  const double h = 1e-6;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d x(5 * U(rng), 5 * U(rng), 3 * U(rng));
    const UnicycleInput u{1.5 * U(rng), 0.5 * U(rng)};
    const double w_prev = 0.5 * U(rng), dt = 0.1 + 0.2 * (U(rng) + 1);
    Eigen::Matrix3d Jx;
    Eigen::Matrix<double, 3, 2> Ju;
    Eigen::Vector3d Jw;
    unicycle_step(x, u, w_prev, dt, 0.4, &Jx, &Ju, &Jw);
    const auto f = [&](const Eigen::Vector3d& xs, UnicycleInput us, double wp) {
      return unicycle_step(xs, us, wp, dt, 0.4);
    };
    const auto expect_near = [](const Eigen::Vector3d& analytic, const Eigen::Vector3d& numeric, const char* what) {
      for (int r = 0; r < 3; ++r) {
        EXPECT_NEAR(analytic[r], numeric[r], 1e-6 * std::max(1.0, std::abs(numeric[r]))) << what << " row " << r;
      }
    };
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector3d e = h * Eigen::Vector3d::Unit(c);
      expect_near(Jx.col(c), (f(x + e, u, w_prev) - f(x - e, u, w_prev)) / (2 * h), "d/dstate");
    }
    expect_near(Ju.col(0), (f(x, {u.v + h, u.w}, w_prev) - f(x, {u.v - h, u.w}, w_prev)) / (2 * h), "d/dv");
    expect_near(Ju.col(1), (f(x, {u.v, u.w + h}, w_prev) - f(x, {u.v, u.w - h}, w_prev)) / (2 * h), "d/dw");
    expect_near(Jw, (f(x, u, w_prev + h) - f(x, u, w_prev - h)) / (2 * h), "d/dw_prev");
  }
}

TEST(UnicycleModel, ConstantInputFollowsTheExactArc) {
  const double v = 1.2, w = 0.4, dt = 0.25;
  const Eigen::Vector3d x0(1.0, -2.0, 0.3);
  // (MPC2) is Simpson's rule on the exact heading: per step |error| <= dt^5 / 2880 max|d^4/dt^4 v cos|
  // = v w^4 dt^5 / 2880 in each coordinate, and the errors of the steps add (the heading is exact)
  const double per_step = std::sqrt(2.0) * v * std::pow(w, 4) * std::pow(dt, 5) / 2880.0;
  Eigen::Vector3d x = x0;
  double last_error = 0;
  for (int k = 1; k <= 40; ++k) {
    x = unicycle_step(x, {v, w}, w, dt);  // w_prev = w: no lag transient
    const double T = k * dt;
    const Eigen::Vector3d exact(x0[0] + v / w * (std::sin(x0[2] + w * T) - std::sin(x0[2])),
                                x0[1] - v / w * (std::cos(x0[2] + w * T) - std::cos(x0[2])), x0[2] + w * T);
    last_error = (x - exact).norm();
    ASSERT_LT(last_error, k * per_step + 1e-14) << "step " << k;
    ASSERT_NEAR(x[2], exact[2], 1e-14);
  }
  EXPECT_LT(last_error, 1e-6);
  // fourth order: half the step, a sixteenth of the error per unit time
  Eigen::Vector3d y = x0;
  for (int k = 1; k <= 80; ++k) y = unicycle_step(y, {v, w}, w, dt / 2);
  const double T = 40 * dt;
  const Eigen::Vector3d exact(x0[0] + v / w * (std::sin(x0[2] + w * T) - std::sin(x0[2])),
                              x0[1] - v / w * (std::cos(x0[2] + w * T) - std::cos(x0[2])), x0[2] + w * T);
  EXPECT_NEAR((y - exact).norm() / last_error, 1.0 / 16.0, 0.01);
  // w = 0: a straight line, exactly
  const Eigen::Vector3d z = unicycle_step(x0, {2.0, 0.0}, 0.0, 0.5);
  EXPECT_NEAR(z[0], x0[0] + std::cos(x0[2]), 1e-15);
  EXPECT_NEAR(z[1], x0[1] + std::sin(x0[2]), 1e-15);
  EXPECT_EQ(z[2], x0[2]);
}

TEST(UnicycleModel, YawRateLagsByTheBlendOfThePreviousCommand) {
  const Eigen::Vector3d x0 = Eigen::Vector3d::Zero();
  // (MPC1): from a previous command of 0, the first step turns at 0.6 w only
  EXPECT_NEAR(unicycle_step(x0, {1.0, 0.5}, 0.0, 0.25)[2], 0.6 * 0.5 * 0.25, 1e-15);
  EXPECT_NEAR(unicycle_step(x0, {1.0, 0.5}, 0.5, 0.25)[2], 0.5 * 0.25, 1e-15);
  EXPECT_NEAR(unicycle_step(x0, {1.0, 0.5}, -0.5, 0.25)[2], (0.4 * -0.5 + 0.6 * 0.5) * 0.25, 1e-15);
  EXPECT_NEAR(unicycle_step(x0, {1.0, 0.5}, 0.0, 0.25, 0.0)[2], 0.5 * 0.25, 1e-15);  // no lag
  // the lagged turn ends less far round: a smaller y after the step
  EXPECT_LT(unicycle_step(x0, {1.0, 0.5}, 0.0, 0.25)[1], unicycle_step(x0, {1.0, 0.5}, 0.5, 0.25)[1]);
  // two steps of the same command from rest: only the first lags
  const Eigen::Vector3d x1 = unicycle_step(x0, {1.0, 0.5}, 0.0, 0.25);
  EXPECT_NEAR(unicycle_step(x1, {1.0, 0.5}, 0.5, 0.25)[2], (0.3 + 0.5) * 0.25, 1e-15);
}

// ---------------------------------------------------------------------------------------------
// ReferencePath

std::vector<SE2d> straight_poses(double length, double spacing = 0.1, double y = 0) {
  std::vector<SE2d> poses;
  const int n = static_cast<int>(std::round(length / spacing));
  for (int i = 0; i <= n; ++i) poses.push_back(SE2d::from_xytheta(i * spacing, y, 0.0));
  return poses;
}

/// An arc of radius R [m] around (0, R) (counter-clockwise, from the origin heading +x) or around
/// (0, -R) (clockwise), over `angle` [rad], a pose every `spacing` [m].
std::vector<SE2d> arc_poses(double R, double angle, bool counter_clockwise = true, double spacing = 0.1) {
  std::vector<SE2d> poses;
  const int n = static_cast<int>(std::round(R * angle / spacing));
  const double sign = counter_clockwise ? 1.0 : -1.0;
  for (int i = 0; i <= n; ++i) {
    const double a = angle * i / n;
    poses.push_back(SE2d::from_xytheta(R * std::sin(a), sign * R * (1 - std::cos(a)), sign * a));
  }
  return poses;
}

TEST(ReferencePath, LengthPoseAtAndMerging) {
  const std::vector<SE2d> poses = {SE2d::from_xytheta(0, 0, 0), SE2d::from_xytheta(0.0005, 0, 0),
                                   SE2d::from_xytheta(1, 0, 0), SE2d::from_xytheta(1, 2, kPi / 2)};
  const ReferencePath path(poses);
  EXPECT_FALSE(path.empty());
  EXPECT_EQ(path.size(), 3u);  // the second pose is within 1 mm of the first
  EXPECT_NEAR(path.length(), 3.0, 1e-12);
  EXPECT_TRUE(ReferencePath().empty());
  EXPECT_EQ(ReferencePath().length(), 0.0);

  SE2d T = path.pose_at(0.5);
  EXPECT_NEAR(T.x(), 0.5, 1e-12);
  EXPECT_NEAR(T.y(), 0.0, 1e-12);
  EXPECT_NEAR(T.angle(), 0.0, 1e-12);
  T = path.pose_at(2.0);  // halfway up the second segment, heading halfway to pi/2
  EXPECT_NEAR(T.x(), 1.0, 1e-12);
  EXPECT_NEAR(T.y(), 1.0, 1e-12);
  EXPECT_NEAR(T.angle(), kPi / 4, 1e-12);
  EXPECT_NEAR(path.pose_at(-5).x(), 0.0, 1e-12);  // clamped
  EXPECT_NEAR(path.pose_at(50).y(), 2.0, 1e-12);

  // headings interpolate along the shorter way, across +-pi
  const ReferencePath back({SE2d::from_xytheta(0, 0, kPi - 0.1), SE2d::from_xytheta(-1, 0, -kPi + 0.1)});
  EXPECT_NEAR(std::abs(back.pose_at(0.5).angle()), kPi, 1e-12);
  EXPECT_NEAR(back.pose_at(0.25).angle(), kPi - 0.05, 1e-12);
}

TEST(ReferencePath, ProjectAndLateralErrorSign) {
  const ReferencePath path(straight_poses(20.0));
  EXPECT_NEAR(path.project(Eigen::Vector2d(7.33, 2.0)), 7.33, 1e-12);
  EXPECT_NEAR(path.project(Eigen::Vector2d(-3, 1)), 0.0, 1e-12);
  EXPECT_NEAR(path.project(Eigen::Vector2d(30, 1)), 20.0, 1e-12);
  EXPECT_NEAR(path.project(Eigen::Vector2d(7.33, 2.0), 2.0, 1.0), 3.0, 1e-12);  // window [1, 3]
  // +y of the path pose is positive
  EXPECT_NEAR(path.lateral_error(Eigen::Vector2d(5, 0.5)), 0.5, 1e-12);
  EXPECT_NEAR(path.lateral_error(Eigen::Vector2d(5, -0.25)), -0.25, 1e-12);
  EXPECT_NEAR(path.lateral_error_at(Eigen::Vector2d(5, -0.25), 5.0), -0.25, 1e-12);  // at a known s
  EXPECT_NEAR(path.lateral_error_at(Eigen::Vector2d(5, -0.25), 4.0), -0.25, 1e-12);  // a straight segment
  const ReferencePath up({SE2d::from_xytheta(0, 0, kPi / 2), SE2d::from_xytheta(0, 10, kPi / 2)});
  EXPECT_NEAR(up.lateral_error(Eigen::Vector2d(-1, 4)), 1.0, 1e-12);  // +y of a pose heading +y is -x
  EXPECT_NEAR(up.project(Eigen::Vector2d(-1, 4)), 4.0, 1e-12);

  // a hairpin: the other leg is nearer, the window keeps the projection on this one
  std::vector<SE2d> hairpin = straight_poses(10.0, 1.0);
  for (int i = 10; i >= 0; --i) hairpin.push_back(SE2d::from_xytheta(i, 1.0, kPi));
  const ReferencePath U(hairpin);
  EXPECT_NEAR(U.length(), 21.0, 1e-12);
  EXPECT_NEAR(U.project(Eigen::Vector2d(4, 0.6)), 17.0, 1e-12);  // whole path: the return leg
  EXPECT_NEAR(U.project(Eigen::Vector2d(4, 0.6), 4.0, 3.0), 4.0, 1e-12);
  EXPECT_NEAR(U.lateral_error(Eigen::Vector2d(4, 0.6), 4.0, 3.0), 0.6, 1e-12);
  EXPECT_NEAR(U.lateral_error(Eigen::Vector2d(4, 0.6)), 0.4, 1e-12);  // heading pi: +y is -y
}

TEST(ReferencePath, CurvatureOfASampledCircle) {
  const ReferencePath left(arc_poses(10.0, 1.5 * kPi, true));
  const ReferencePath right(arc_poses(10.0, 1.5 * kPi, false));
  for (double s = 1.0; s < left.length() - 1.0; s += 1.7) {
    EXPECT_NEAR(left.curvature_at(s), 0.1, 0.002) << "s " << s;
    EXPECT_NEAR(right.curvature_at(s), -0.1, 0.002) << "s " << s;
  }
  EXPECT_NEAR(left.mean_abs_curvature(2.0, 20.0), 0.1, 0.002);
  EXPECT_NEAR(right.mean_abs_curvature(20.0, 2.0), 0.1, 0.002);  // either order
  const ReferencePath straight(straight_poses(10.0));
  EXPECT_NEAR(straight.curvature_at(5.0), 0.0, 1e-12);
  EXPECT_NEAR(straight.mean_abs_curvature(0.0, 10.0), 0.0, 1e-12);
}

TEST(ReferencePath, RejectsBadInput) {
  expect_error([] { ReferencePath p({SE2d::from_xytheta(1, 2, 0)}); }, ErrorCode::kInvalidArgument,
               {"reference path", "at least 2"});
  expect_error([] { ReferencePath p({SE2d::from_xytheta(1, 2, 0), SE2d::from_xytheta(1, 2.0005, 0)}); },
               ErrorCode::kInvalidArgument, {"1 distinct"});
  expect_error([] { ReferencePath p(std::vector<SE2d>{}); }, ErrorCode::kInvalidArgument, {"at least 2"});
  const double nan = std::numeric_limits<double>::quiet_NaN();
  expect_error([&] { ReferencePath p({SE2d::from_xytheta(0, 0, 0), SE2d::from_xytheta(nan, 1, 0)}); },
               ErrorCode::kInvalidArgument, {"pose 1", "not finite"});
  expect_error([&] { ReferencePath p({SE2d::from_xytheta(0, 0, nan), SE2d::from_xytheta(1, 1, 0)}); },
               ErrorCode::kInvalidArgument, {"pose 0", "not finite"});
  const ReferencePath empty;
  expect_error([&] { empty.pose_at(0); }, ErrorCode::kInvalidArgument, {"empty"});
  expect_error([&] { empty.project(Eigen::Vector2d::Zero()); }, ErrorCode::kInvalidArgument, {"empty"});
}

// ---------------------------------------------------------------------------------------------
// MpcTracker in closed loop

struct Bounds {
  double max_v = 0, max_w = 0;  // the largest |v|, |w| of any first input or plan entry seen
  void add(const UnicycleInput& u) {
    max_v = std::max(max_v, std::abs(u.v));
    max_w = std::max(max_w, std::abs(u.w));
  }
};
Bounds& all_bounds() {
  static Bounds b;
  return b;
}

struct Step {
  double t = 0;            // [s] time of the solve
  Eigen::Vector3d state;   // the plant state at the solve
  UnicycleInput u;         // the first input, applied for 0.1 s
  MpcSummary summary;
  double lateral = 0;      // [m] the lateral error at the solve
};

/// Runs tracker and plant for `seconds`: at every 0.1 s the solve from the true pose, the first input
/// applied for 0.1 s (unicycle_step with the same lag), measured = the last applied input.
std::vector<Step> closed_loop(const ReferencePath& path, MpcTracker& mpc, Eigen::Vector3d state, double seconds,
                              const std::function<double(double)>& target_speed = nullptr,
                              UnicycleInput applied = {}) {
  std::vector<Step> run;
  double s_hint = path.project(state.head<2>());
  const int steps = static_cast<int>(std::round(seconds / kControlPeriod));
  for (int k = 0; k < steps; ++k) {
    Step st;
    st.t = k * kControlPeriod;
    st.state = state;
    const SE2d pose = SE2d::from_xytheta(state[0], state[1], state[2]);
    const double v_target = target_speed ? target_speed(st.t) : std::numeric_limits<double>::quiet_NaN();
    st.u = mpc.solve(path, pose, applied, s_hint, kWindow, v_target, st.summary);
    s_hint = st.summary.s0;
    st.lateral = path.lateral_error(state.head<2>(), s_hint, kWindow);
    all_bounds().add(st.u);
    for (const UnicycleInput& u : mpc.plan()) all_bounds().add(u);
    run.push_back(st);
    state = unicycle_step(state, st.u, applied.w, kControlPeriod, mpc.options().blend_previous);
    applied = st.u;
  }
  return run;
}

/// In steady state the solver converges, or stops at the iteration limit with a lower cost.
void expect_solver_healthy(const Step& st) {
  EXPECT_TRUE(st.summary.converged() ||
              (st.summary.status == MpcStatus::kMaxIterations && st.summary.final_cost <= st.summary.initial_cost))
      << "t " << st.t << ": " << to_string(st.summary.status);
}

TEST(MpcTracker, TracksAStraightLineAtSpeed) {
  const ReferencePath path(straight_poses(60.0));
  MpcTracker mpc;
  const std::vector<Step> run = closed_loop(path, mpc, Eigen::Vector3d(0, 0.0, 0), 30.0);
  int converged = 0, counted = 0;
  for (const Step& st : run) {
    if (st.t < 5.0) continue;
    ++counted;
    converged += st.summary.converged();
    ASSERT_LT(std::abs(st.lateral), 0.01) << "t " << st.t;
    ASSERT_GT(st.u.v, 0.5) << "t " << st.t;
    ASSERT_LT(st.u.v, 1.0 + 1e-9) << "t " << st.t;
    EXPECT_NEAR(st.summary.scheduled_speed, 1.0, 1e-12);
    expect_solver_healthy(st);
  }
  EXPECT_GT(converged, counted * 9 / 10);
  EXPECT_GT(run.back().state[0], 20.0);
}

/// The circle of (b) and (e): radius 8 m, counter-clockwise, 300 degrees; 25 s of tracking from rest.
struct CircleRun {
  ReferencePath path{arc_poses(8.0, 300.0 / 180.0 * kPi)};
  MpcTracker mpc;
  std::vector<Step> run = closed_loop(path, mpc, Eigen::Vector3d::Zero(), 25.0);
};
const CircleRun& circle_run() {
  static const CircleRun c;
  return c;
}

TEST(MpcTracker, TracksACircleWithScheduledSpeed) {
  const CircleRun& c = circle_run();
  double sum2 = 0;
  int n = 0;
  for (const Step& st : c.run) {
    if (st.t < 3.0) continue;
    sum2 += st.lateral * st.lateral;
    ++n;
    // (MPC4) over the horizon's reach at v_target = 1
    const double kappa = c.path.mean_abs_curvature(st.summary.s0, st.summary.s0 + 1.0 * 15 * 0.25);
    EXPECT_NEAR(st.summary.scheduled_speed, std::max(0.5, 1.0 / (1.0 + 2.5 * kappa * kappa)), 1e-12);
    EXPECT_NEAR(st.summary.scheduled_speed, 1.0 / (1.0 + 2.5 / 64.0), 2e-3);
    EXPECT_LT(st.summary.scheduled_speed, 0.97);
    EXPECT_GT(st.u.v, 0.5);
    expect_solver_healthy(st);
  }
  const double rms = std::sqrt(sum2 / n);
  EXPECT_LT(rms, 0.05);
  RecordProperty("circle_lateral_rms_mm", static_cast<int>(std::round(rms * 1000)));
  EXPECT_GT(c.run.back().summary.s0, 20.0);
}

TEST(MpcTracker, InputsAreContinuousAndSolvesDeterministic) {
  const CircleRun& c = circle_run();
  for (std::size_t k = 1; k < c.run.size(); ++k) {
    if (c.run[k].t < 5.0) continue;
    ASSERT_LT(std::abs(c.run[k].u.v - c.run[k - 1].u.v), 0.05) << "t " << c.run[k].t;
    ASSERT_LT(std::abs(c.run[k].u.w - c.run[k - 1].u.w), 0.05) << "t " << c.run[k].t;
  }
  // the same tracker state and inputs give the same input, bit for bit
  const Step& st = c.run[150];
  const UnicycleInput measured = c.run[149].u;
  const SE2d pose = SE2d::from_xytheta(st.state[0], st.state[1], st.state[2]);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  MpcTracker a = c.mpc, b = c.mpc;
  MpcSummary sa, sb;
  const UnicycleInput ua = a.solve(c.path, pose, measured, st.summary.s0, kWindow, nan, sa);
  const UnicycleInput ub = b.solve(c.path, pose, measured, st.summary.s0, kWindow, nan, sb);
  EXPECT_EQ(ua.v, ub.v);
  EXPECT_EQ(ua.w, ub.w);
  EXPECT_EQ(sa.iterations, sb.iterations);
  // and solved again, from its own warm start, the same input to the solver's tolerance
  MpcSummary sc;
  const UnicycleInput uc = a.solve(c.path, pose, measured, st.summary.s0, kWindow, nan, sc);
  EXPECT_NEAR(uc.v, ua.v, 1e-5);
  EXPECT_NEAR(uc.w, ua.w, 1e-5);
  EXPECT_TRUE(sc.converged());
  EXPECT_LE(sc.iterations, 3);
  // the plan and the predicted states are consistent with the model
  const std::vector<Eigen::Vector3d>& x = a.predicted();
  ASSERT_EQ(x.size(), 16u);
  ASSERT_EQ(a.plan().size(), 15u);
  EXPECT_NEAR((x[0] - Eigen::Vector3d(pose.x(), pose.y(), pose.angle())).norm(), 0.0, 1e-12);
  EXPECT_EQ(a.plan()[0].v, uc.v);
  for (std::size_t j = 0; j < 15; ++j) {
    const double w_prev = j == 0 ? measured.w : a.plan()[j - 1].w;
    EXPECT_NEAR((x[j + 1] - unicycle_step(x[j], a.plan()[j], w_prev, 0.25)).norm(), 0.0, 1e-12);
  }
}

// The path steps 1 m to the side over 0.5 m of travel (from (10, 0) to (10.5, 1)). With a
// perpendicular jump (the step within 0.1 m) the vehicle stalls at the corner: the references
// bunch on the 1 m connecting segment, which a unicycle cannot follow sideways, the curvature
// schedules v_f = 0.5 m/s, and the optimal plan waits a step before moving, again at every
// solve, since the references are anchored at the vehicle's projection (MPC5).
TEST(MpcTracker, RecoversFromALateralStepInThePath) {
  std::vector<SE2d> poses = straight_poses(10.0);
  for (int i = 0; i <= 300; ++i) poses.push_back(SE2d::from_xytheta(10.5 + 0.1 * i, 1.0, 0.0));
  const ReferencePath path(poses);
  MpcTracker mpc;
  const std::vector<Step> run = closed_loop(path, mpc, Eigen::Vector3d::Zero(), 35.0, nullptr, {1.0, 0.0});
  double max_y = -1e9;
  bool reached = false;
  for (const Step& st : run) {
    max_y = std::max(max_y, st.state[1]);
    if (st.state[0] >= 18.5 && st.state[0] <= 38.0) {  // 8 m past the step
      reached = true;
      ASSERT_LT(std::abs(st.state[1] - 1.0), 0.05) << "x " << st.state[0];
    }
  }
  EXPECT_TRUE(reached);
  EXPECT_LT(max_y - 1.0, 0.3);
  RecordProperty("step_overshoot_mm", static_cast<int>(std::round(std::max(0.0, max_y - 1.0) * 1000)));
}

TEST(MpcTracker, StaysWithinTheBoundsFarOffThePath) {
  const ReferencePath path(straight_poses(60.0));
  for (const double heading : {kPi / 2, -kPi / 2}) {
    MpcTracker mpc;
    const std::vector<Step> run = closed_loop(path, mpc, Eigen::Vector3d(0.0, -3.0, heading), 25.0);
    Bounds b;
    for (const Step& st : run) {
      b.add(st.u);
      EXPECT_FALSE(st.summary.status == MpcStatus::kNumericalFailure) << "t " << st.t;
    }
    EXPECT_LE(b.max_v, 1.5 + 1e-12);
    EXPECT_LE(b.max_w, 0.5 + 1e-12);
    EXPECT_GT(b.max_w, 0.5 - 1e-9);  // the yaw-rate bound is active in the turn
    // Facing the path it turns onto it. Facing away it backs onto the path (|v| <= 1.5 allows
    // reversing) and stays in that local minimum, heading error pi, weaving where the wrapped
    // heading residual flips sign: the cost does not forbid it.
    if (heading > 0) {
      EXPECT_LT(std::abs(run.back().lateral), 0.05);
      EXPECT_GT(run.back().u.v, 0.5);
    } else {
      EXPECT_LT(std::abs(run.back().lateral), 0.5);
    }
  }
  // a low bound binds the speed too
  MpcOptions o;
  o.max_speed = 0.6;
  MpcTracker slow(o);
  const std::vector<Step> run = closed_loop(path, slow, Eigen::Vector3d(0.0, 1.0, 0.0), 10.0);
  for (const Step& st : run) {
    ASSERT_LE(std::abs(st.u.v), 0.6 + 1e-12);
    for (const UnicycleInput& u : slow.plan()) ASSERT_LE(std::abs(u.v), 0.6 + 1e-12);
  }
  EXPECT_GT(run.back().u.v, 0.6 - 1e-9);
}

TEST(MpcTracker, StopsOnZeroTargetSpeedAndAtThePathsEnd) {
  {
    const ReferencePath path(straight_poses(60.0));
    MpcTracker mpc;
    const std::vector<Step> run =
        closed_loop(path, mpc, Eigen::Vector3d::Zero(), 15.0, [](double t) { return t < 8.0 ? 1.0 : 0.0; });
    for (const Step& st : run) {
      if (st.t >= 8.0) {
        EXPECT_EQ(st.summary.scheduled_speed, 0.0);
      }
      if (st.t >= 11.0) {
        ASSERT_LT(std::abs(st.u.v), 0.01) << "t " << st.t;
      }
    }
    EXPECT_GT(run[79].u.v, 0.5);  // it was moving at 7.9 s
    EXPECT_LT((run.back().state - run[110].state).head<2>().norm(), 0.01);
  }
  {
    const ReferencePath path(straight_poses(15.0));
    MpcTracker mpc;
    const std::vector<Step> run = closed_loop(path, mpc, Eigen::Vector3d::Zero(), 30.0);
    const Eigen::Vector3d& end = run.back().state;
    EXPECT_LT((end.head<2>() - Eigen::Vector2d(15.0, 0.0)).norm(), 0.3);
    EXPECT_LT(std::abs(run.back().u.v), 0.01);
  }
  {  // the end of the circle, approached along a curve
    const CircleRun& c = circle_run();
    MpcTracker mpc = c.mpc;
    const Step& last = c.run.back();
    const std::vector<Step> run = closed_loop(c.path, mpc, last.state, 25.0, nullptr, last.u);
    const SE2d end = c.path.pose_at(c.path.length());
    EXPECT_LT((run.back().state.head<2>() - end.translation()).norm(), 0.3);
    EXPECT_LT(std::abs(run.back().u.v), 0.01);
  }
}

TEST(MpcTracker, AllInputsOfAllRunsWithinTheBounds) {
  // after the runs above (GoogleTest runs a file's tests in order; alone, this runs the circle)
  circle_run();
  EXPECT_GT(all_bounds().max_v, 0.5);
  EXPECT_LE(all_bounds().max_v, 1.5 + 1e-12);
  EXPECT_LE(all_bounds().max_w, 0.5 + 1e-12);
}

TEST(MpcTracker, RejectsBadOptionsAndInput) {
  EXPECT_NO_THROW(MpcOptions{}.validate());
  const auto bad = [](const std::function<void(MpcOptions&)>& change, const char* field) {
    MpcOptions o;
    change(o);
    expect_error([&] { o.validate(); }, ErrorCode::kInvalidArgument, {"MPC options", field});
    expect_error([&] { MpcTracker t(o); }, ErrorCode::kInvalidArgument, {field});
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  bad([](MpcOptions& o) { o.horizon = 0; }, "horizon");
  bad([](MpcOptions& o) { o.step_s = 0; }, "step_s");
  bad([&](MpcOptions& o) { o.step_s = nan; }, "step_s");
  bad([](MpcOptions& o) { o.position_weight = -1; }, "position_weight");
  bad([](MpcOptions& o) { o.heading_weight = -1; }, "heading_weight");
  bad([&](MpcOptions& o) { o.input_weight[1] = nan; }, "input_weight");
  bad([](MpcOptions& o) { o.input_change_weight[0] = -0.1; }, "input_change_weight");
  bad([](MpcOptions& o) { o.max_speed = 0; }, "max_speed");
  bad([](MpcOptions& o) { o.max_yaw_rate = -0.5; }, "max_yaw_rate");
  bad([](MpcOptions& o) { o.target_speed = std::numeric_limits<double>::infinity(); }, "target_speed");
  bad([](MpcOptions& o) { o.min_scheduled_speed = -1; }, "min_scheduled_speed");
  bad([](MpcOptions& o) { o.curvature_gain = -1; }, "curvature_gain");
  bad([](MpcOptions& o) { o.blend_previous = 1.0; }, "blend_previous");
  bad([](MpcOptions& o) { o.max_iterations = 0; }, "max_iterations");
  bad([](MpcOptions& o) { o.step_tolerance = 0; }, "step_tolerance");

  EXPECT_STREQ(to_string(MpcStatus::kConverged), "converged");
  EXPECT_STREQ(to_string(MpcStatus::kMaxIterations), "max iterations");
  EXPECT_STREQ(to_string(MpcStatus::kNumericalFailure), "numerical failure");

  MpcTracker mpc;
  MpcSummary s;
  const ReferencePath path(straight_poses(10.0));
  const SE2d pose = SE2d::from_xytheta(1, 0, 0);
  expect_error([&] { mpc.solve(ReferencePath(), pose, {}, 0, kWindow, nan, s); }, ErrorCode::kInvalidArgument,
               {"path is empty"});
  expect_error([&] { mpc.solve(path, SE2d::from_xytheta(nan, 0, 0), {}, 0, kWindow, nan, s); },
               ErrorCode::kInvalidArgument, {"pose"});
  expect_error([&] { mpc.solve(path, SE2d::from_xytheta(0, 0, nan), {}, 0, kWindow, nan, s); },
               ErrorCode::kInvalidArgument, {"pose"});
  expect_error([&] { mpc.solve(path, pose, {nan, 0}, 0, kWindow, nan, s); }, ErrorCode::kInvalidArgument,
               {"measured"});
  expect_error([&] { mpc.solve(path, pose, {}, nan, kWindow, nan, s); }, ErrorCode::kInvalidArgument,
               {"s_hint"});
  expect_error([&] { mpc.solve(path, pose, {}, 0, kWindow, std::numeric_limits<double>::infinity(), s); },
               ErrorCode::kInvalidArgument, {"target_speed"});
  // after the errors the tracker still works
  const UnicycleInput u = mpc.solve(path, pose, {}, 0, kWindow, nan, s);
  EXPECT_NE(s.status, MpcStatus::kNumericalFailure);
  EXPECT_GT(u.v, 0.0);
  EXPECT_NEAR(s.s0, 1.0, 1e-12);
}

}  // namespace
}  // namespace drtr
