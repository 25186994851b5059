// tests/test_teach.cpp: teach end to end (drtr/map/teach_map_builder.hpp over DRO on simulated
// drives): the chain it builds, the decisions of both policies, failed frames, the behaviour the
// method claims (submaps denser where the scene changes abruptly), and `drtr teach`.
// Drives are short and simulated with 3 sub-rays per beam (the default is 9) to keep the suite
// quick, also under the sanitizers.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "drtr/io/boreas_sequence.hpp"
#include "drtr/io/ground_truth.hpp"
#include "drtr/io/map_directory.hpp"
#include "drtr/map/teach_map_builder.hpp"
#include "drtr/sim/drive.hpp"
#include "drtr/sim/world_generator.hpp"
#include "test_data.hpp"
#ifdef DRTR_PROGRAM
#include "run_program.hpp"
#endif

namespace drtr {
namespace {

sim::DriveOptions quick_drive(sim::WorldKind world, double duration_s) {
  sim::DriveOptions o;
  o.world = world;
  o.seed = 1;
  o.duration_s = duration_s;
  o.radar.sub_rays = 3;
  return o;
}

struct TeachRun {
  std::vector<OdometryFrame> frames;
  std::vector<SE2d> truth;  // T_world_radar at the frames' times
  std::vector<TeachStep> similarity_steps, distance_steps;
  TopometricMap similarity_map, distance_map;
};

// DRO over the drive, each frame fed to a similarity and a distance builder. `blank` scans are
// replaced by scans without returns.
TeachRun run_teach(sim::OpenLoopDrive& drive, const std::vector<int>& blank = {}) {
  DirectRadarOdometry<float> dro(drive.options().sensor);
  TeachOptions sim_options, dist_options;
  dist_options.policy = SubmapPolicyKind::kDistance;
  TeachMapBuilder<float> by_similarity(drive.options().sensor.name, sim_options);
  TeachMapBuilder<float> by_distance(drive.options().sensor.name, dist_options);
  const std::vector<GyroSample> gyro = drive.gyro();
  TeachRun run;
  for (int k = 0; k < drive.scan_count(); ++k) {
    ScanImagef scan = drive.scan(k);
    if (std::find(blank.begin(), blank.end(), k) != blank.end()) scan.intensity.setZero();
    run.frames.push_back(dro.process(scan, &gyro));
    run.truth.push_back(drive.truth(run.frames.back().time_us).T_world_radar);
    run.similarity_steps.push_back(by_similarity.add_frame(run.frames.back(), dro));
    run.distance_steps.push_back(by_distance.add_frame(run.frames.back(), dro));
  }
  run.similarity_map = by_similarity.map();
  run.distance_map = by_distance.map();
  return run;
}

// The chain: vertices at frames, edges composing to the vertex poses, path lengths and
// covariances growing with the edge's length.
void expect_consistent_chain(const TopometricMap& map, const TeachRun& run, const std::vector<TeachStep>& steps) {
  ASSERT_GE(map.size(), 2);
  std::size_t next = 0;
  double travelled = 0;
  for (std::size_t k = 0; k < run.frames.size(); ++k) {
    if (k > 0) travelled += run.frames[k].T_prev_curr.translation().norm();
    if (!steps[k].created) continue;
    ASSERT_LT(next, static_cast<std::size_t>(map.size()));
    const MapVertex& v = map.vertex(static_cast<int>(next));
    EXPECT_EQ(v.time_us, run.frames[k].time_us);
    EXPECT_TRUE(v.T_map_vertex.isApprox(run.frames[k].T_first_curr, 1e-12));
    EXPECT_NEAR(v.arclength_m, travelled, 1e-6);
    EXPECT_FALSE(v.submap.voxels().empty());
    ++next;
  }
  EXPECT_EQ(next, static_cast<std::size_t>(map.size()));
  ASSERT_EQ(map.edges().size(), static_cast<std::size_t>(map.size() - 1));
  for (const MapEdge& e : map.edges()) {
    EXPECT_EQ(e.to, e.from + 1);
    const MapVertex &a = map.vertex(e.from), &b = map.vertex(e.to);
    EXPECT_TRUE((a.T_map_vertex * e.T_from_to).isApprox(b.T_map_vertex, 1e-6));
    const double length = b.arclength_m - a.arclength_m;
    EXPECT_GE(length + 1e-9, e.T_from_to.translation().norm());
    // (E-Q): the variances grow with the edge's path length
    EXPECT_GT(e.covariance(0, 0), 0.9 * 0.02 * 0.02 * length);
    EXPECT_GT(e.covariance(2, 2), 0.9 * 5e-4 * 5e-4 * length);
  }
}

TEST(TeachMapBuilder, BuildsAChainAtThePolicysFramesAndSkipsFailedOnes) {
  sim::OpenLoopDrive drive(quick_drive(sim::WorldKind::kStructured, 11.0));
  const std::vector<int> blank = {30};
  const TeachRun run = run_teach(drive, blank);
  ASSERT_TRUE(run.frames[30].failed());
  EXPECT_FALSE(run.similarity_steps[30].created);
  EXPECT_FALSE(run.distance_steps[30].created);
  EXPECT_TRUE(std::isnan(run.similarity_steps[30].similarity));
  expect_consistent_chain(run.similarity_map, run, run.similarity_steps);
  expect_consistent_chain(run.distance_map, run, run.distance_steps);

  // (POL1): a vertex exactly where the score fell below tau.
  for (std::size_t k = 1; k < run.frames.size(); ++k) {
    const TeachStep& s = run.similarity_steps[k];
    if (run.frames[k].failed()) continue;
    EXPECT_EQ(s.created, s.similarity < 0.95) << "frame " << k << " s " << s.similarity;
  }
  // (POL2): a vertex at the first frame 1.5 m or 30 deg from the last one, none before.
  const TopometricMap& dm = run.distance_map;
  for (std::size_t k = 1, v = 0; k < run.frames.size(); ++k) {
    const SE2d from_vertex = dm.vertex(static_cast<int>(v)).T_map_vertex.inverse() * run.frames[k].T_first_curr;
    const bool due = from_vertex.translation().norm() >= 1.5 || std::abs(from_vertex.angle()) >= M_PI / 6;
    if (run.frames[k].failed()) continue;
    EXPECT_EQ(run.distance_steps[k].created, due) << "frame " << k;
    if (run.distance_steps[k].created) ++v;
  }
  // The drive: 3 s standing, then accelerating to ~7 m/s; about 50 m.
  EXPECT_GT(dm.size(), static_cast<int>(dm.path_length() / 2.5));
  EXPECT_EQ(run.similarity_map.sensor(), "RAS6");
  EXPECT_EQ(run.similarity_map.attributes().at("policy"), "similarity");
}

// The method's claim (ALGORITHMS.md section 3): on the corridor world the route leaves an open
// area with a little structure and enters a long pair of uniform walls at x = 0. The similarity
// policy places its submaps more densely around that entrance than the distance policy does
// with the same number of submaps over the drive (25 s: 60 m of open area, 45 m of corridor).
// Measured: 26 submaps, 7 against 4 within -10 m < x < 12 m (with the default 9 sub-rays: 27,
// 9 against 4).
TEST(TeachMapBuilder, SimilarityPolicyIsDenserWhereTheSceneChanges) {
  sim::OpenLoopDrive drive(quick_drive(sim::WorldKind::kCorridor, 25.0));
  const TeachRun run = run_teach(drive);
  std::vector<double> similarity_x;  // true x of each vertex's frame
  for (std::size_t k = 0; k < run.frames.size(); ++k)
    if (run.similarity_steps[k].created) similarity_x.push_back(run.truth[k].translation().x());
  const int n = static_cast<int>(similarity_x.size());
  ASSERT_GE(n, 10);
  ASSERT_GT(run.truth.back().translation().x(), 20.0) << "the drive must pass the entrance";

  // The distance policy on the same odometry, its spacing chosen so that it places n submaps.
  auto distance_x = [&](double spacing) {
    const DistancePolicy policy(DistancePolicy::Options{spacing, 30.0});
    std::vector<double> xs{run.truth[0].translation().x()};
    SE2d vertex = run.frames[0].T_first_curr;
    for (std::size_t k = 1; k < run.frames.size(); ++k)
      if (policy.should_create(vertex.inverse() * run.frames[k].T_first_curr)) {
        vertex = run.frames[k].T_first_curr;
        xs.push_back(run.truth[k].translation().x());
      }
    return xs;
  };
  double lo = 0.1, hi = 50.0;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (static_cast<int>(distance_x(mid).size()) > n ? lo : hi) = mid;
  }
  const std::vector<double> by_distance = distance_x(hi);
  ASSERT_NEAR(static_cast<double>(by_distance.size()), n, 1.0);
  auto in_entrance = [](const std::vector<double>& xs) {
    return std::count_if(xs.begin(), xs.end(), [](double x) { return x > -10.0 && x < 12.0; });
  };
  const auto sim_in = in_entrance(similarity_x), dist_in = in_entrance(by_distance);
  RecordProperty("similarity_submaps", n);
  RecordProperty("similarity_at_entrance", static_cast<int>(sim_in));
  RecordProperty("distance_at_entrance", static_cast<int>(dist_in));
  EXPECT_GE(static_cast<double>(sim_in), 1.5 * static_cast<double>(dist_in))
      << n << " submaps; at the entrance (-10 m < x < 12 m): similarity " << sim_in << ", distance "
      << dist_in << " (spacing " << hi << " m)";
}

#ifdef DRTR_PROGRAM
TEST(CliTeach, WritesAMapThatLoadsWithItsSummaryAndFigure) {
  test::ScratchDir dir("cli_teach");
  const std::string seq = dir.file("seq");
  ASSERT_EQ(test::run_drtr("simulate --world structured --seed 2 --duration 9 --sensor ras6 --no-figure --out " +
                           test::quote(seq)).exit_code, 0);
  const std::string map_dir = dir.file("map"), report = dir.file("report.json");
  const auto r = test::run_drtr("teach " + test::quote(seq) + " --map " + test::quote(map_dir) +
                                " --report " + test::quote(report));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(report);
  const auto j = nlohmann::json::parse(in);
  const TopometricMap map = load_map(map_dir, std::string("RAS6"));
  EXPECT_EQ(j["frames"], 36);
  EXPECT_EQ(j["submaps"], map.size());
  EXPECT_EQ(j["submap_bytes"], map.submap_bytes());
  EXPECT_EQ(j["policy"], "similarity");
  EXPECT_EQ(j["voxel_m"], 1.0);
  EXPECT_EQ(map.vertex(0).submap.voxel_size(), 1.0);
  EXPECT_NE(r.err.find("submaps"), std::string::npos) << r.err;
  // The taught path length against the ground truth's at the scan times.
  const BoreasSequence s = BoreasSequence::open(seq);
  const std::vector<SE2d> truth = ground_truth_at_times(s.poses(), s.scan_times());
  double length = 0;
  for (std::size_t k = 1; k < truth.size(); ++k)
    length += (truth[k].translation() - truth[k - 1].translation()).norm();
  const double last_vertex_share = map.path_length() / length;
  EXPECT_GT(last_vertex_share, 0.85);
  EXPECT_NEAR(j["path_length_m"].get<double>(), length, 0.02 * length);
  const std::vector<std::uint8_t> png = read_file_bytes(map_dir + "/teach.png");
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png[1], 'P');

  // The distance policy with its own spacing, 0.5 m voxels, replacing the map.
  const auto d = test::run_drtr("teach " + test::quote(seq) + " --map " + test::quote(map_dir) +
                                " --policy distance --spacing 4 --angle 45 --voxel 0.5 --no-figure");
  ASSERT_EQ(d.exit_code, 0) << d.err;
  const TopometricMap dm = load_map(map_dir);
  EXPECT_EQ(dm.vertex(0).submap.voxel_size(), 0.5);
  EXPECT_EQ(dm.attributes().at("policy"), "distance");
  for (const MapEdge& e : dm.edges()) EXPECT_GE(e.T_from_to.translation().norm(), 4.0 - 1e-9);

  // Usage errors exit 2; input errors exit 1 and leave no map.
  EXPECT_EQ(test::run_drtr("teach " + test::quote(seq) + " --map x --spacing 2").exit_code, 2);
  EXPECT_EQ(test::run_drtr("teach " + test::quote(seq) + " --map x --policy distance --tau 0.9").exit_code, 2);
  EXPECT_EQ(test::run_drtr("teach " + test::quote(seq)).exit_code, 2);
  const auto missing = test::run_drtr("teach " + test::quote(dir.file("nothing")) + " --map " +
                                      test::quote(dir.file("m2")));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("nothing"), std::string::npos) << missing.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("m2")));
  const auto not_a_map = test::run_drtr("teach " + test::quote(seq) + " --frames 3 --no-figure --map " +
                                        test::quote(seq));
  EXPECT_EQ(not_a_map.exit_code, 1);
  EXPECT_NE(not_a_map.err.find("not a drtr map folder"), std::string::npos) << not_a_map.err;
}
#endif

}  // namespace
}  // namespace drtr
