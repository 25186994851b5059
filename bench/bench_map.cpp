// Teach on one thread (drtr/map/): what the similarity policy and submap creation add to a DRO
// frame, on the smoothed scans of a simulated RAS6 drive on the structured world (10 m/s) and a
// RAS3 drive off-road (1.5 m/s, 0.5 m voxels). DRO itself runs outside the timing.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <vector>

#include "drtr/map/teach_map_builder.hpp"
#include "drtr/sim/drive.hpp"

namespace {

struct Drive {
  drtr::SensorParameters sensor;
  std::vector<drtr::ScanImagef> scans;
  std::vector<drtr::GyroSample> gyro;
};

Drive simulate(const drtr::SensorParameters& sensor, drtr::sim::WorldKind world, int first, int frames) {
  drtr::sim::DriveOptions o;
  o.world = world;
  o.sensor = sensor;
  o.speed = drtr::sim::default_speed_for(sensor);
  drtr::sim::OpenLoopDrive drive(o);
  Drive d{sensor, {}, drive.gyro()};
  for (int k = first; k < first + frames; ++k) d.scans.push_back(drive.scan(k));
  return d;
}

const Drive& ras6_drive() {
  static const Drive d = simulate(drtr::sensor_parameters<drtr::RAS6>(), drtr::sim::WorldKind::kStructured, 60, 17);
  return d;
}
const Drive& ras3_drive() {
  static const Drive d = simulate(drtr::sensor_parameters<drtr::RAS3>(), drtr::sim::WorldKind::kOffroad, 60, 17);
  return d;
}

// TeachMapBuilder::add_frame per frame (steps 1-4 of teach_map_builder.hpp): the similarity patch
// and score every frame, a voxel submap when due. Counters: the share of frames that created a
// submap, and the submap bytes.
void teach_frames(benchmark::State& state, const Drive& d, drtr::TeachOptions options) {
  double created = 0, bytes = 0;
  long timed = 0;
  for (auto _ : state) {
    state.PauseTiming();
    drtr::DirectRadarOdometry<float> dro(d.sensor);
    drtr::TeachMapBuilder<float> teach(d.sensor.name, options);
    for (std::size_t i = 0; i < d.scans.size(); ++i) {
      const drtr::OdometryFrame f = dro.process(d.scans[i], &d.gyro);
      state.ResumeTiming();
      const drtr::TeachStep step = teach.add_frame(f, dro);
      state.PauseTiming();
      benchmark::DoNotOptimize(step.similarity);
      if (i > 0) {  // the first frame only starts the map
        created += step.created;
        ++timed;
      }
    }
    bytes += static_cast<double>(teach.map().submap_bytes()) / teach.map().size();
    state.ResumeTiming();
  }
  state.counters["created_share"] = created / timed;
  state.counters["bytes_per_submap"] = bytes / static_cast<double>(state.iterations());
  state.counters["frames"] = benchmark::Counter(static_cast<double>(timed),
                                                benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_TeachFrame_Similarity_RAS6(benchmark::State& state) {
  teach_frames(state, ras6_drive(), drtr::TeachOptions{});
}
BENCHMARK(BM_TeachFrame_Similarity_RAS6)->Unit(benchmark::kMillisecond)->Iterations(3);

// A submap on every moving frame (distance policy, 1 mm spacing): the cost of creation alone.
void BM_TeachFrame_SubmapEveryFrame_RAS6(benchmark::State& state) {
  drtr::TeachOptions o;
  o.policy = drtr::SubmapPolicyKind::kDistance;
  o.distance.spacing_m = 1e-3;
  teach_frames(state, ras6_drive(), o);
}
BENCHMARK(BM_TeachFrame_SubmapEveryFrame_RAS6)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_TeachFrame_Distance_RAS6(benchmark::State& state) {
  drtr::TeachOptions o;
  o.policy = drtr::SubmapPolicyKind::kDistance;
  teach_frames(state, ras6_drive(), o);
}
BENCHMARK(BM_TeachFrame_Distance_RAS6)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_TeachFrame_Similarity_RAS3(benchmark::State& state) {
  teach_frames(state, ras3_drive(), drtr::TeachOptions{});
}
BENCHMARK(BM_TeachFrame_Similarity_RAS3)->Unit(benchmark::kMillisecond)->Iterations(3);

// The parts of a teach frame on the smoothed scan after a whole drive (DRO run once, outside the
// timing), with the radar pose of its last frame and of the frame 4 before it.
struct MapState {
  std::unique_ptr<drtr::DirectRadarOdometry<float>> dro;
  drtr::SE2<double> T_map_radar, T_map_earlier;
};

MapState run_drive(const Drive& d) {
  MapState s;
  s.dro = std::make_unique<drtr::DirectRadarOdometry<float>>(d.sensor);
  std::vector<drtr::SE2<double>> poses;
  for (const drtr::ScanImagef& scan : d.scans) {
    const drtr::OdometryFrame f = s.dro->process(scan, &d.gyro);
    poses.push_back(s.dro->T_map_first() * f.T_first_curr);
  }
  s.T_map_radar = poses.back();
  s.T_map_earlier = poses[poses.size() - 5];
  return s;
}
const MapState& ras6_map() {
  static const MapState m = run_drive(ras6_drive());
  return m;
}
const MapState& ras3_map() {
  static const MapState m = run_drive(ras3_drive());
  return m;
}

// The similarity patch of teach (TeachMapBuilder::similarity_patch, radius 70 m, 0.2 m pixels):
// SmoothedScan::map_patch of 2 x 2 (RAS6) or 4 x 4 (RAS3) means, 701 x 701, and the (SIM2) blur.
drtr::SimilarityImage<float> patch(const MapState& m, const drtr::SE2<double>& T_map_radar,
                                   Eigen::Vector2f& centre) {
  return drtr::TeachMapBuilder<float>::similarity_patch(m.dro->smoothed_scan(), T_map_radar,
                                                        drtr::TeachOptions{}, &centre);
}

void similarity_patch(benchmark::State& state, const MapState& m) {
  Eigen::Vector2f centre;
  for (auto _ : state) benchmark::DoNotOptimize(patch(m, m.T_map_radar, centre).energy);
}
void BM_SimilarityPatch_RAS6(benchmark::State& state) { similarity_patch(state, ras6_map()); }
void BM_SimilarityPatch_RAS3(benchmark::State& state) { similarity_patch(state, ras3_map()); }
BENCHMARK(BM_SimilarityPatch_RAS6)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SimilarityPatch_RAS3)->Unit(benchmark::kMillisecond);

// (SIM1) of the last frame's patch against the one 4 frames earlier (a pure translation).
void similarity_score(benchmark::State& state, const MapState& m) {
  Eigen::Vector2f ci, cj;
  const drtr::SimilarityImage<float> i = patch(m, m.T_map_earlier, ci);
  const drtr::SimilarityImage<float> j = patch(m, m.T_map_radar, cj);
  const drtr::SE2<float> T_i_j(0.0f, cj - ci);
  double s = 0;
  for (auto _ : state) benchmark::DoNotOptimize(s = drtr::similarity_score(i, j, T_i_j));
  state.counters["score"] = s;
}
void BM_SimilarityScore_RAS6(benchmark::State& state) { similarity_score(state, ras6_map()); }
void BM_SimilarityScore_RAS3(benchmark::State& state) { similarity_score(state, ras3_map()); }
BENCHMARK(BM_SimilarityScore_RAS6)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SimilarityScore_RAS3)->Unit(benchmark::kMillisecond);

// (V1) on the last frame's smoothed scan: RAS6 1 m voxels, RAS3 0.5 m, within 70 m.
void voxel_submap(benchmark::State& state, const MapState& m, const drtr::VoxelSubmapOptions& o) {
  std::size_t voxels = 0;
  for (auto _ : state) {
    const drtr::VoxelSubmap s = drtr::VoxelSubmap::from_smoothed_scan(m.dro->smoothed_scan(), m.T_map_radar, o);
    voxels = s.voxels().size();
    benchmark::DoNotOptimize(voxels);
  }
  state.counters["voxels"] = static_cast<double>(voxels);
}
void BM_VoxelSubmapCreate_RAS6(benchmark::State& state) {
  voxel_submap(state, ras6_map(), drtr::VoxelSubmapOptions{});
}
void BM_VoxelSubmapCreate_RAS3(benchmark::State& state) {
  voxel_submap(state, ras3_map(), drtr::VoxelSubmapOptions{});
}
BENCHMARK(BM_VoxelSubmapCreate_RAS6)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_VoxelSubmapCreate_RAS3)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
