// Repeat on one thread (drtr/localization/): DRL per live frame, its live image (L1-L5) and its
// Gauss-Newton solve (GN1-GN5), on a simulated RAS6 teach of the structured world (similarity
// submaps, 1 m voxels) and a repeat 0.8 m to its right at up to 10 m/s; RAS3 off-road with 0.5 m
// voxels. Scans are simulated and taught outside the timing.
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "drtr/localization/repeat_localizer.hpp"
#include "drtr/map/teach_map_builder.hpp"
#include "drtr/sim/drive.hpp"

namespace {

struct Scenario {
  drtr::SensorParameters sensor;
  drtr::TopometricMap map;
  std::vector<drtr::ScanImagef> repeat_scans;
  std::vector<drtr::GyroSample> repeat_gyro;
};

drtr::sim::DriveOptions drive(const drtr::SensorParameters& sensor, drtr::sim::WorldKind world, std::uint32_t run,
                              double offset_m, double duration_s) {
  drtr::sim::DriveOptions o;
  o.world = world;
  o.sensor = sensor;
  o.speed = drtr::sim::default_speed_for(sensor);
  o.run = run;
  o.variant.lateral_offset_m = offset_m;
  o.duration_s = duration_s;
  return o;
}

Scenario make(const drtr::SensorParameters& sensor, drtr::sim::WorldKind world, double duration_s, int first, int count) {
  Scenario s{sensor, drtr::TopometricMap(), {}, {}};
  drtr::sim::OpenLoopDrive teach(drive(sensor, world, 0, 0.0, duration_s));
  drtr::DirectRadarOdometry<float> dro(sensor);
  drtr::TeachOptions options;
  drtr::TeachMapBuilder<float> builder(sensor.name, options);
  const std::vector<drtr::GyroSample> gyro = teach.gyro();
  for (int k = 0; k < teach.scan_count(); ++k) builder.add_frame(dro.process(teach.scan(k), &gyro), dro);
  s.map = builder.map();
  drtr::sim::OpenLoopDrive repeat(drive(sensor, world, 1, 0.8, duration_s));
  for (int k = 0; k < std::min(first + count, repeat.scan_count()); ++k) s.repeat_scans.push_back(repeat.scan(k));
  s.repeat_gyro = repeat.gyro();
  return s;
}

const Scenario& ras6() {
  static const Scenario s = make(drtr::sensor_parameters<drtr::RAS6>(), drtr::sim::WorldKind::kStructured, 24.0, 0, 80);
  return s;
}
const Scenario& ras3() {
  static const Scenario s = make(drtr::sensor_parameters<drtr::RAS3>(), drtr::sim::WorldKind::kOffroad, 40.0, 0, 140);
  return s;
}

// RepeatLocalizer::process over the repeat, the frames after `skip` timed by the pipeline's own
// clocks (manual time: live image + DRL, without DRO); Time is per run, the counters per frame.
void repeat_frames(benchmark::State& state, const Scenario& s, int skip) {
  double image = 0, localize = 0, iterations = 0, voxels = 0, localized = 0;
  long timed = 0;
  for (auto _ : state) {
    drtr::RepeatLocalizer<float> repeat(s.map, s.sensor);
    double run_ms = 0;
    for (std::size_t k = 0; k < s.repeat_scans.size(); ++k) {
      const drtr::RepeatFrame f = repeat.process(s.repeat_scans[k], &s.repeat_gyro);
      if (static_cast<int>(k) < skip) continue;
      image += f.timings.image_ms;
      localize += f.timings.localize_ms;
      iterations += f.localizer.iterations;
      voxels += f.localizer.last.used;
      localized += f.localized;
      ++timed;
      run_ms += f.timings.image_ms + f.timings.localize_ms;
    }
    state.SetIterationTime(1e-3 * run_ms);
  }
  state.counters["image_ms"] = image / timed;
  state.counters["localize_ms"] = localize / timed;
  state.counters["localization_ms"] = (image + localize) / timed;
  state.counters["iterations"] = iterations / timed;
  state.counters["voxels"] = voxels / timed;
  state.counters["localized_share"] = localized / timed;
}

void BM_RepeatLocalization_RAS6(benchmark::State& state) { repeat_frames(state, ras6(), 20); }
BENCHMARK(BM_RepeatLocalization_RAS6)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(2);

void BM_RepeatLocalization_RAS3(benchmark::State& state) { repeat_frames(state, ras3(), 20); }
BENCHMARK(BM_RepeatLocalization_RAS3)->Unit(benchmark::kMillisecond)->UseManualTime()->Iterations(2);

// The two stages alone on one repeat frame (after 40 frames of the RAS6 repeat): the live image,
// and the solve from 0.5 m and 1 deg off the answer.
struct Frame {
  std::unique_ptr<drtr::RepeatLocalizer<float>> repeat;  // its odometry holds the live smoothed scan
  drtr::SE2d T_map_live;
  drtr::VoxelSubmap submap;
  drtr::SE2d T_vertex_live;
  const drtr::SmoothedScan<float>& smoothed_scan() const { return repeat->odometry().smoothed_scan(); }
};

const Frame& frame() {
  static const Frame f = [] {
    const Scenario& s = ras6();
    Frame out;
    out.repeat = std::make_unique<drtr::RepeatLocalizer<float>>(s.map, s.sensor);
    drtr::RepeatFrame last;
    for (int k = 0; k <= 40; ++k) last = out.repeat->process(s.repeat_scans[static_cast<std::size_t>(k)], &s.repeat_gyro);
    out.T_map_live = out.repeat->odometry().T_map_first() * last.odometry.T_first_curr;
    out.submap = s.map.vertex(last.vertex).submap;
    out.T_vertex_live = last.T_vertex_live;
    return out;
  }();
  return f;
}

void BM_LiveImage_RAS6(benchmark::State& state) {
  const Frame& f = frame();
  drtr::LiveImage<float> image;
  image.build(f.smoothed_scan(), f.T_map_live);
  for (auto _ : state) {
    image.build(f.smoothed_scan(), f.T_map_live);
    benchmark::DoNotOptimize(image.image().data());
  }
}
BENCHMARK(BM_LiveImage_RAS6)->Unit(benchmark::kMillisecond);

void BM_DirectLocalizer_RAS6(benchmark::State& state) {
  const Frame& f = frame();
  drtr::LiveImage<float> image;
  image.build(f.smoothed_scan(), f.T_map_live);
  drtr::DirectLocalizer localizer;
  localizer.set_submap(f.submap);
  const drtr::SE2d start = f.T_vertex_live * drtr::SE2d::from_xytheta(0.4, -0.3, 1.0 * M_PI / 180);
  drtr::LocalizerSummary summary;
  for (auto _ : state) {
    const drtr::SE2d T = localizer.localize(image, start, summary);
    benchmark::DoNotOptimize(T.translation().data());
  }
  state.counters["iterations"] = summary.iterations;
  state.counters["voxels"] = summary.last.used;
  state.counters["converged"] = summary.converged();
}
BENCHMARK(BM_DirectLocalizer_RAS6)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
