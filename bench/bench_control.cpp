// The path tracker (drtr/control/): one MPC solve (N = 15 steps of 0.25 s, 30 variables) on a circle
// of radius 8 m, in steady tracking from the previous solution (the path every control period
// takes), and cold after reset() from 1 m off the path. Counter: Gauss-Newton iterations per solve.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "drtr/control/mpc_tracker.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kControlPeriod = 0.1;  // [s]
constexpr double kWindow = 10.0;        // [m]
constexpr double kRadius = 8.0;         // [m]

const drtr::ReferencePath& circle() {
  static const drtr::ReferencePath path = [] {
    std::vector<drtr::SE2d> poses;
    const double angle = 6 * kPi;  // three laps: long enough for any run of the benchmark
    const int n = static_cast<int>(std::round(kRadius * angle / 0.1));
    for (int i = 0; i <= n; ++i) {
      const double a = angle * i / n;
      poses.push_back(drtr::SE2d::from_xytheta(kRadius * std::sin(a), kRadius * (1 - std::cos(a)), a));
    }
    return drtr::ReferencePath(poses);
  }();
  return path;
}

/// The closed loop of tests/test_control.cpp: plant = the model with the same lag, period 0.1 s.
struct Loop {
  drtr::MpcTracker mpc;
  Eigen::Vector3d state = Eigen::Vector3d::Zero();
  drtr::UnicycleInput applied;
  double s_hint = 0;
  drtr::MpcSummary summary;
  void step() {
    const double nan = std::nan("");
    const drtr::UnicycleInput u = mpc.solve(circle(), drtr::SE2d::from_xytheta(state[0], state[1], state[2]),
                                            applied, s_hint, kWindow, nan, summary);
    s_hint = summary.s0;
    state = drtr::unicycle_step(state, u, applied.w, kControlPeriod);
    applied = u;
  }
};

/// 5 s into steady tracking on the circle.
const Loop& settled_loop() {
  static const Loop loop = [] {
    Loop l;
    for (int k = 0; k < 50; ++k) l.step();
    return l;
  }();
  return loop;
}

// One control period of steady tracking: the warm-started solve and the plant step (tens of ns).
// The loop restarts from the settled state every 1000 periods (100 s, 1.9 laps of the 3).
void BM_MpcSolve_Warm(benchmark::State& state) {
  Loop loop = settled_loop();
  double iterations = 0;
  long solves = 0, since_restart = 0;
  for (auto _ : state) {
    if (++since_restart == 1000) {
      state.PauseTiming();
      loop = settled_loop();  // same sizes: the copy reuses the buffers
      since_restart = 0;
      state.ResumeTiming();
    }
    loop.step();
    benchmark::DoNotOptimize(loop.state);
    iterations += loop.summary.iterations;
    ++solves;
  }
  state.counters["iterations"] = iterations / static_cast<double>(solves);
}
BENCHMARK(BM_MpcSolve_Warm)->Unit(benchmark::kMicrosecond);

// A cold solve after reset(), 1 m to the right (+y side) of the circle, heading along it, at rest.
void BM_MpcSolve_Cold(benchmark::State& state) {
  drtr::MpcTracker mpc;
  const drtr::SE2d pose = drtr::SE2d::from_xytheta(0.0, 1.0, 0.0);  // inside the circle: +y of the path
  drtr::MpcSummary summary;
  double iterations = 0;
  long solves = 0;
  for (auto _ : state) {
    mpc.reset();
    const drtr::UnicycleInput u = mpc.solve(circle(), pose, {}, 0.0, kWindow, std::nan(""), summary);
    benchmark::DoNotOptimize(u);
    iterations += summary.iterations;
    ++solves;
  }
  state.counters["iterations"] = iterations / static_cast<double>(solves);
}
BENCHMARK(BM_MpcSolve_Cold)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
