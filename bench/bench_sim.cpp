// Radar simulator: one full scan of the structured world, single thread (issue 3, point 9: well
// under a second; the aim is < 200 ms for a RAS6 scan of 400 x 6848).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>

#include "drtr/core/sensor_traits.hpp"
#include "drtr/sim/motion_state.hpp"
#include "drtr/sim/radar_model.hpp"
#include "drtr/sim/world_generator.hpp"

namespace {

// Driving at 8 m/s along the first street of the route (motion distortion and Doppler on).
drtr::sim::MotionFunction driving(const drtr::sim::World& world) {
  const Eigen::Vector2d a = world.route[0], b = world.route[1];
  const double heading = std::atan2((b - a).y(), (b - a).x());
  const Eigen::Vector2d start = a + 0.3 * (b - a), direction = (b - a).normalized();
  return [=](std::int64_t t_us) {
    drtr::sim::MotionState s;
    s.time_us = t_us;
    s.T_world_radar =
        drtr::SE2d(heading, start + 8.0 * 1e-6 * static_cast<double>(t_us) * direction);
    s.velocity_radar = Eigen::Vector2d(8.0, 0.0);
    return s;
  };
}

void simulate(benchmark::State& state, const drtr::SensorParameters& sensor, bool speckle) {
  const drtr::sim::World world = drtr::sim::make_world(drtr::sim::WorldKind::kStructured, 1);
  drtr::sim::RadarModelOptions options;
  options.speckle = speckle;
  drtr::sim::RadarSimulator simulator(world, sensor, options, 1);
  const drtr::sim::MotionFunction motion = driving(world);
  std::uint32_t index = 0;
  for (auto _ : state) {
    const drtr::ScanImagef scan = simulator.simulate_scan(0, motion, index++);
    benchmark::DoNotOptimize(scan.intensity.data());
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * sensor.azimuths);  // azimuths
  state.counters["scatterers"] = static_cast<double>(simulator.scene().scatterers.size());
  state.counters["walls"] = static_cast<double>(simulator.scene().walls.size());
}

void BM_SimulateScan_RAS6_Structured(benchmark::State& state) {
  simulate(state, drtr::sensor_parameters<drtr::RAS6>(), true);
}
BENCHMARK(BM_SimulateScan_RAS6_Structured)->Unit(benchmark::kMillisecond);

// The expected image (no speckle): what geometry tests use.
void BM_SimulateScan_RAS6_Structured_NoSpeckle(benchmark::State& state) {
  simulate(state, drtr::sensor_parameters<drtr::RAS6>(), false);
}
BENCHMARK(BM_SimulateScan_RAS6_Structured_NoSpeckle)->Unit(benchmark::kMillisecond);

void BM_SimulateScan_RAS3_Structured(benchmark::State& state) {
  simulate(state, drtr::sensor_parameters<drtr::RAS3>(), true);
}
BENCHMARK(BM_SimulateScan_RAS3_Structured)->Unit(benchmark::kMillisecond);

// Building the simulator: world copy, glints, spatial grid.
void BM_ConstructSimulator_Structured(benchmark::State& state) {
  const drtr::sim::World world = drtr::sim::make_world(drtr::sim::WorldKind::kStructured, 1);
  for (auto _ : state) {
    drtr::sim::RadarSimulator simulator(world, drtr::sensor_parameters<drtr::RAS6>(), {}, 1);
    benchmark::DoNotOptimize(&simulator);
  }
}
BENCHMARK(BM_ConstructSimulator_Structured)->Unit(benchmark::kMillisecond);

// Generating a world from its seed.
void BM_MakeWorld(benchmark::State& state) {
  const auto kind = static_cast<drtr::sim::WorldKind>(state.range(0));
  for (auto _ : state) {
    drtr::sim::World world = drtr::sim::make_world(kind, 11);
    benchmark::DoNotOptimize(world.walls.data());
  }
  state.SetLabel(drtr::sim::to_string(kind));
}
BENCHMARK(BM_MakeWorld)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
