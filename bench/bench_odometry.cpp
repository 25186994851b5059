// DRO stages on the real RAS6 frame (400 x 6848), one thread.
#include <benchmark/benchmark.h>

#include "drtr/io/polar_png.hpp"
#include "drtr/odometry/preprocessing.hpp"

namespace {

const std::string kFrame = std::string(DRTR_DATA_DIR) + "/navtech/boreas_rt_ras6_single_frame/test_frame.png";

void BM_Preprocess_RAS6(benchmark::State& state) {
  const drtr::ScanImagef scan = drtr::read_polar_png(kFrame);
  drtr::PreprocessedScan<float> out;
  drtr::preprocess_scan(scan, drtr::PreprocessOptions{}, out);  // allocate once
  for (auto _ : state) {
    drtr::preprocess_scan(scan, drtr::PreprocessOptions{}, out);
    benchmark::DoNotOptimize(out.pixels.data());
  }
}
BENCHMARK(BM_Preprocess_RAS6)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
