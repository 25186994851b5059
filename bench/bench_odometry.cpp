// DRO on one thread: its stages on the real RAS6 frame (400 x 6848), and whole frames of the
// DirectRadarOdometry pipeline on simulated drives (RAS6 and RAS3, with gyro), timed per frame
// and split into preprocessing, solve and map update.
#include <benchmark/benchmark.h>

#include <vector>

#include "drtr/io/polar_png.hpp"
#include "drtr/odometry/direct_radar_odometry.hpp"
#include "drtr/odometry/doppler_term.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/smoothed_scan.hpp"
#include "drtr/odometry/undistortion.hpp"
#include "drtr/sim/drive.hpp"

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

// The single-frame Doppler velocity: DopplerTerm construction (GP filters) + estimate, on an
// already preprocessed scan.
void BM_DopplerVelocity_RAS6(benchmark::State& state) {
  const drtr::ScanImagef scan = drtr::read_polar_png(kFrame);
  const drtr::PreprocessedScan<float> pre = drtr::preprocess_scan(scan);
  for (auto _ : state) {
    const drtr::DopplerTerm<float> term(pre, scan);
    const drtr::DopplerVelocity v = drtr::estimate_doppler_velocity(term);
    benchmark::DoNotOptimize(v.velocity.data());
  }
}
BENCHMARK(BM_DopplerVelocity_RAS6)->Unit(benchmark::kMillisecond);

// One insert into the default local map (0.1 m/px, radius 150 m) at zero state, the pose moving
// 2.5 m (and turning a little) per scan, so recentring (every 20 m) is part of the average.
void BM_SmoothedScanInsert_RAS6(benchmark::State& state) {
  const drtr::ScanImagef scan = drtr::read_polar_png(kFrame);
  const drtr::PreprocessedScan<float> pre = drtr::preprocess_scan(scan);
  const drtr::Undistortion<float> h(drtr::azimuth_constants<float>(scan));
  drtr::SmoothedScanf map;
  const double rr = scan.sensor.range_resolution, ro = scan.sensor.range_offset;
  int k = 0;
  auto pose = [&k] {
    return drtr::SE2f::from_xytheta(2.5f * static_cast<float>(k), 0.1f * static_cast<float>(k % 7),
                                    0.01f * static_cast<float>(k % 5));
  };
  map.insert(pre, h, pose(), rr, ro);  // allocate once
  for (auto _ : state) {
    ++k;
    map.insert(pre, h, pose(), rr, ro);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_SmoothedScanInsert_RAS6)->Unit(benchmark::kMillisecond);

// Whole DRO frames: a simulated drive on the structured world (scans simulated once, outside the
// timing), from scan `first` on (moving: 10 m/s on RAS6, 1.5 m/s on RAS3). Each iteration runs
// the pipeline over `frames` scans from a fresh start; the first (Doppler-only) frame of each run
// is not timed. The reported time is per frame; the counters split it into the stages of
// OdometryFrame::timings [ms].
void dro_frames(benchmark::State& state, const drtr::SensorParameters& sensor, int first,
                int frames, bool use_gyro = true,
                drtr::OdometrySolverKind solver = drtr::OdometrySolverKind::kAuto) {
  drtr::DirectRadarOdometryOptions options;
  options.solver = solver;
  drtr::sim::DriveOptions o;
  o.sensor = sensor;
  o.speed = drtr::sim::default_speed_for(sensor);
  drtr::sim::OpenLoopDrive drive(o);
  std::vector<drtr::ScanImagef> scans;
  for (int k = first; k < first + frames; ++k) scans.push_back(drive.scan(k));
  const std::vector<drtr::GyroSample> gyro = drive.gyro();
  double pre = 0, solve = 0, map = 0, iterations = 0;
  long timed = 0;
  for (auto _ : state) {
    state.PauseTiming();
    drtr::DirectRadarOdometry<float> dro(sensor, options);
    const std::vector<drtr::GyroSample>* g = use_gyro ? &gyro : nullptr;
    dro.process(scans.front(), g);
    state.ResumeTiming();
    for (std::size_t i = 1; i < scans.size(); ++i) {
      const drtr::OdometryFrame f = dro.process(scans[i], g);
      pre += f.timings.preprocess_ms;
      solve += f.timings.solve_ms;
      map += f.timings.map_update_ms;
      iterations += f.iterations;
      ++timed;
    }
  }
  state.counters["preprocess_ms"] = pre / timed;
  state.counters["solve_ms"] = solve / timed;
  state.counters["map_update_ms"] = map / timed;
  state.counters["iterations"] = iterations / timed;
  state.counters["frames"] = benchmark::Counter(static_cast<double>(timed),
                                                benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_DroFrame_RAS6(benchmark::State& state) {
  dro_frames(state, drtr::sensor_parameters<drtr::RAS6>(), 60, 13);
}
BENCHMARK(BM_DroFrame_RAS6)->Unit(benchmark::kMillisecond)->Iterations(3);

// The same frames with each solver forced, with and without gyro (kAuto picks the faster).
void BM_DroFrame_RAS6_Newton(benchmark::State& state) {
  dro_frames(state, drtr::sensor_parameters<drtr::RAS6>(), 60, 13, true,
             drtr::OdometrySolverKind::kNewton);
}
BENCHMARK(BM_DroFrame_RAS6_Newton)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_DroFrame_RAS6_NoGyro(benchmark::State& state) {
  dro_frames(state, drtr::sensor_parameters<drtr::RAS6>(), 60, 13, false);
}
BENCHMARK(BM_DroFrame_RAS6_NoGyro)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_DroFrame_RAS6_NoGyro_Reference(benchmark::State& state) {
  dro_frames(state, drtr::sensor_parameters<drtr::RAS6>(), 60, 13, false,
             drtr::OdometrySolverKind::kGradientAscent);
}
BENCHMARK(BM_DroFrame_RAS6_NoGyro_Reference)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_DroFrame_RAS3(benchmark::State& state) {
  dro_frames(state, drtr::sensor_parameters<drtr::RAS3>(), 60, 13);
}
BENCHMARK(BM_DroFrame_RAS3)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
