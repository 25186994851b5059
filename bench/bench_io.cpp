// Decoder and writer speed: the real RAS6 polar PNG (400 x 6848).
#include <benchmark/benchmark.h>

#include "drtr/io/polar_png.hpp"

namespace {

const std::string kFrame = std::string(DRTR_DATA_DIR) + "/navtech/boreas_rt_ras6_single_frame/test_frame.png";

void BM_DecodePolarPng_RAS6(benchmark::State& state) {
  const auto bytes = drtr::read_file_bytes(kFrame);
  for (auto _ : state) {
    auto scan = drtr::decode_polar_png(bytes.data(), bytes.size(), "frame");
    benchmark::DoNotOptimize(scan.intensity.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * bytes.size()));
}
BENCHMARK(BM_DecodePolarPng_RAS6)->Unit(benchmark::kMillisecond);

void BM_EncodePolarPng_RAS6(benchmark::State& state) {
  const auto scan = drtr::read_polar_png(kFrame);
  drtr::PolarPngWriteOptions options;
  options.compression_level = static_cast<int>(state.range(0));
  for (auto _ : state) {
    auto bytes = drtr::encode_polar_png(scan, options);
    benchmark::DoNotOptimize(bytes.data());
  }
}
BENCHMARK(BM_EncodePolarPng_RAS6)->Arg(1)->Arg(6)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
