// Core primitives: bilinear sampling and polar-to-Cartesian conversion of a full RAS6 scan.
#include <benchmark/benchmark.h>

#include <random>

#include "drtr/core/bilinear.hpp"
#include "drtr/core/cartesian_grid.hpp"

namespace {

drtr::ScanImagef random_scan(const drtr::SensorParameters& sensor) {
  auto scan = drtr::ScanImagef::zeros(sensor, sensor.azimuths, sensor.bins);
  std::mt19937 rng(1);
  for (int n = 0; n < scan.azimuths(); ++n) {
    scan.time_us[n] = 625 * (n + 1);
    for (int m = 0; m < scan.bins(); ++m) scan.intensity(n, m) = float(rng() % 256);
  }
  return scan;
}

void BM_SampleBilinear(benchmark::State& state) {
  const auto scan = random_scan(drtr::sensor_parameters<drtr::RAS6>());
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> row(0.f, 399.f), col(0.f, 6847.f);
  std::vector<std::pair<float, float>> at(4096);
  for (auto& p : at) p = {row(rng), col(rng)};
  for (auto _ : state) {
    float sum = 0;
    for (const auto& p : at)
      sum += drtr::sample_bilinear(scan.intensity, p.first, p.second, drtr::RowWrap::kWrap).value;
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * at.size()));
}
BENCHMARK(BM_SampleBilinear);

void BM_PolarToCartesian_RAS6(benchmark::State& state) {
  const auto scan = random_scan(drtr::sensor_parameters<drtr::RAS6>());
  // The DRO smoothed-scan grid of ALGORITHMS.md section 2: 0.1 m per pixel, radius from the arg.
  const auto grid = drtr::CartesianGrid<float>::from_radius(float(state.range(0)), 0.1f);
  for (auto _ : state) {
    auto img = drtr::polar_to_cartesian(scan, grid);
    benchmark::DoNotOptimize(img.data());
  }
}
BENCHMARK(BM_PolarToCartesian_RAS6)->Arg(70)->Arg(150)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
