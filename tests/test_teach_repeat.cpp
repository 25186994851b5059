// tests/test_teach_repeat.cpp: teach and repeat end to end, on simulated drives and the real RAS6
// frame. Teach (drtr/map/teach_map_builder.hpp over DRO): the chain it builds, both policies'
// decisions, failed frames, the behaviour the method claims (submaps denser where the scene changes
// abruptly), `drtr teach`. Repeat (drtr/localization/): the live image (L1-L5), the residuals and
// their analytic Jacobians against finite differences (R1-R4), the Gauss-Newton localizer's basin
// (GN1-GN5) on the real frame, repeat (repeat_localizer.hpp) against ground truth with its faults
// (failed frames, leaving the taught path, a map of another sensor), `drtr repeat`; and the name
// times of a read sequence through odometry and teach (vertices keyed by the file names).
// One file, as both need the simulator, DRO and teach (compile time). Drives are short and use 3
// sub-rays per beam (the default is 9) to keep the suite quick, also under the sanitizers.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "drtr/io/boreas_sequence.hpp"
#include "drtr/io/ground_truth.hpp"
#include "drtr/io/localization_file.hpp"
#include "drtr/io/map_directory.hpp"
#include "drtr/io/polar_png.hpp"
#include "drtr/io/radar_dataset.hpp"
#include "drtr/io/sequence_writer.hpp"
#include "drtr/localization/direct_localizer.hpp"
#include "drtr/localization/live_image.hpp"
#include "drtr/localization/localization_problem.hpp"
#include "drtr/localization/repeat_localizer.hpp"
#include "drtr/map/teach_map_builder.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/smoothed_scan.hpp"
#include "drtr/odometry/undistortion.hpp"
#include "drtr/sim/drive.hpp"
#include "drtr/sim/world_generator.hpp"
#include "expect_error.hpp"
#include "test_data.hpp"
#ifdef DRTR_PROGRAM
#include "run_program.hpp"
#endif

namespace drtr {
namespace {

using test::expect_error;

// ---------------------------------------------------------------------------------------- teach

sim::DriveOptions quick_teach_drive(sim::WorldKind world, double duration_s) {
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
TeachRun run_teach(sim::OpenLoopDrive& drive, const std::vector<int>& blank = {},
                   const SimilarityPolicy::Options& similarity = {}) {
  DirectRadarOdometry<float> dro(drive.options().sensor);
  TeachOptions sim_options, dist_options;
  sim_options.similarity = similarity;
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
  sim::OpenLoopDrive drive(quick_teach_drive(sim::WorldKind::kStructured, 11.0));
  const std::vector<int> blank = {30};
  const TeachRun run = run_teach(drive, blank);
  ASSERT_TRUE(run.frames[30].failed());
  EXPECT_FALSE(run.similarity_steps[30].created);
  EXPECT_FALSE(run.distance_steps[30].created);
  EXPECT_TRUE(std::isnan(run.similarity_steps[30].similarity));
  expect_consistent_chain(run.similarity_map, run, run.similarity_steps);
  expect_consistent_chain(run.distance_map, run, run.distance_steps);

  // (POL1, POL1b): a vertex exactly where the score fell below tau or the radar is 2 m from the
  // active vertex; both happen on this drive.
  const TopometricMap& sm = run.similarity_map;
  int by_score = 0, by_spacing = 0;
  for (std::size_t k = 1, v = 0; k < run.frames.size(); ++k) {
    const TeachStep& s = run.similarity_steps[k];
    if (run.frames[k].failed()) continue;
    const SE2d from_vertex = sm.vertex(static_cast<int>(v)).T_map_vertex.inverse() * run.frames[k].T_first_curr;
    const bool far = from_vertex.translation().norm() >= 2.0;
    EXPECT_EQ(s.created, s.similarity < 0.95 || far) << "frame " << k << " s " << s.similarity;
    if (!s.created) continue;
    ++v;
    ++(s.similarity < 0.95 ? by_score : by_spacing);
  }
  EXPECT_GT(by_score, 0);
  EXPECT_GT(by_spacing, 0);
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
  sim::OpenLoopDrive drive(quick_teach_drive(sim::WorldKind::kCorridor, 25.0));
  // The method's claim is the score's (POL1): without the 2 m guard (POL1b).
  const TeachRun run = run_teach(drive, {}, SimilarityPolicy::Options{0.95, std::numeric_limits<double>::infinity()});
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
  // 8 against 6 since the simulator's receiver artefacts (M9; 9 against 6 before).
  EXPECT_GE(static_cast<double>(sim_in), 1.3 * static_cast<double>(dist_in))
      << n << " submaps; at the entrance (-10 m < x < 12 m): similarity " << sim_in << ", distance "
      << dist_in << " (spacing " << hi << " m)";
}

#ifdef DRTR_PROGRAM
TEST(CliTeach, WritesAMapThatLoadsWithItsSummaryAndFigure) {
  test::ScratchDir dir("cli_teach");
  const std::string seq = dir.file("seq");
  ASSERT_EQ(test::run_drtr("simulate --world structured --seed 2 --duration 9 --sensor ras6 --sub-rays 3 --no-figure --out " +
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
  EXPECT_EQ(j["voxel_m"], 0.5);
  EXPECT_EQ(j["max_spacing_m"], 2.0);
  EXPECT_EQ(map.vertex(0).submap.voxel_size(), 0.5);
  EXPECT_NE(r.err.find("submaps"), std::string::npos) << r.err;
  // The taught path length against the ground truth's at the scan times.
  const BoreasSequence s = BoreasSequence::open(seq);
  const std::vector<SE2d> truth = ground_truth_at_times(s.poses(), s.scan_times());
  double length = 0, longest_step = 0;
  for (std::size_t k = 1; k < truth.size(); ++k) {
    const double step = (truth[k].translation() - truth[k - 1].translation()).norm();
    length += step;
    longest_step = std::max(longest_step, step);
  }
  // POL1b: no edge longer than the 2 m guard plus one frame's travel (and the odometry's error).
  for (const MapEdge& e : map.edges()) EXPECT_LT(e.T_from_to.translation().norm(), 2.0 + longest_step + 0.05);
  const double last_vertex_share = map.path_length() / length;
  EXPECT_GT(last_vertex_share, 0.85);
  EXPECT_NEAR(j["path_length_m"].get<double>(), length, 0.02 * length);
  const std::vector<std::uint8_t> png = read_file_bytes(map_dir + "/teach.png");
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png[1], 'P');

  // SIGINT after the first scan: the map of what was taught is saved, marked partial; exit 130.
  {
    const std::string part = dir.file("partial_map");
    const auto p = test::run_drtr_interrupted("teach " + test::quote(seq) + " --map " + test::quote(part) + " --no-figure");
    EXPECT_EQ(p.exit_code, 130) << p.err;
    const auto pj = nlohmann::json::parse(p.out);
    EXPECT_EQ(pj["partial"], true);
    EXPECT_GE(pj["frames"].get<int>(), 1);
    EXPECT_LT(pj["frames"].get<int>(), 36);
    const TopometricMap pm = load_map(part);
    EXPECT_EQ(pm.attributes().at("partial"), "true");
    EXPECT_EQ(pj["submaps"], pm.size());
  }

  // The distance policy with its own spacing, 1 m voxels, replacing the map.
  const auto d = test::run_drtr("teach " + test::quote(seq) + " --map " + test::quote(map_dir) +
                                " --policy distance --spacing 4 --angle 45 --voxel 1 --no-figure");
  ASSERT_EQ(d.exit_code, 0) << d.err;
  const TopometricMap dm = load_map(map_dir);
  EXPECT_EQ(dm.vertex(0).submap.voxel_size(), 1.0);
  EXPECT_EQ(dm.attributes().at("policy"), "distance");
  for (const MapEdge& e : dm.edges()) EXPECT_GE(e.T_from_to.translation().norm(), 4.0 - 1e-9);

  // Usage errors exit 2; input errors exit 1 and leave no map.
  EXPECT_EQ(test::run_drtr("teach " + test::quote(seq) + " --map x --spacing 2").exit_code, 2);
  EXPECT_EQ(test::run_drtr("teach " + test::quote(seq) + " --map x --policy distance --tau 0.9").exit_code, 2);
  EXPECT_EQ(test::run_drtr("teach " + test::quote(seq) + " --map x --policy distance --max-spacing 3").exit_code, 2);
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

// --------------------------------------------------------------------------------------- repeat

// The real RAS6 frame inserted into a local map at the identity.
const SmoothedScanf& real_map() {
  static const SmoothedScanf map = [] {
    const ScanImagef scan = read_polar_png(test::real_ras6_frame());
    SmoothedScanf m;
    m.insert(preprocess_scan(scan), Undistortion<float>(azimuth_constants<float>(scan)), SE2f(),
             scan.sensor.range_resolution, scan.sensor.range_offset);
    return m;
  }();
  return map;
}

TEST(LiveImage, IsTheBlurredNormalisedPatchAroundTheLiveRadar) {
  LiveImage<float> M;
  const SE2d T_map_live = SE2d::from_xytheta(3.3, -2.1, 0.4);
  M.build(real_map(), T_map_live);
  EXPECT_FLOAT_EQ(M.image().maxCoeff(), 1.0f);  // (L3)
  EXPECT_FLOAT_EQ(M.image().minCoeff(), 0.0f);
  EXPECT_DOUBLE_EQ(M.pixel_m(), 0.2);
  // The live radar in the patch frame: within half a map pixel of the patch centre.
  EXPECT_LE(M.T_patch_live().translation().norm(), 0.1 * std::sqrt(0.5) + 1e-5);  // float centre
  EXPECT_NEAR(M.T_patch_live().angle(), 0.4, 1e-12);
  // (L4): value and gradient of the bilinear interpolant against finite differences.
  int checked = 0;
  // (points off the pixel borders, where the bilinear interpolant has kinks)
  for (double x = -30.037; x <= 30; x += 7.3)
    for (double y = -30.029; y <= 30; y += 6.1) {
      double v, b2, dx, dy, vp, vm, unused;
      ASSERT_TRUE(M.sample(x, y, v, b2, dx, dy));
      EXPECT_GE(b2, 0.25 - 1e-12);
      EXPECT_LE(b2, 1.0 + 1e-12);
      const double h = 1e-6;
      ASSERT_TRUE(M.sample(x + h, y, vp, unused, unused, unused));
      ASSERT_TRUE(M.sample(x - h, y, vm, unused, unused, unused));
      EXPECT_NEAR((vp - vm) / (2 * h), dx, 1e-4 * (1 + std::abs(dx)));
      ASSERT_TRUE(M.sample(x, y + h, vp, unused, unused, unused));
      ASSERT_TRUE(M.sample(x, y - h, vm, unused, unused, unused));
      EXPECT_NEAR((vp - vm) / (2 * h), dy, 1e-4 * (1 + std::abs(dy)));
      ++checked;
    }
  EXPECT_GT(checked, 50);
  double v, b2, dx, dy;
  EXPECT_FALSE(M.sample(80.0, 0.0, v, b2, dx, dy));
  // (L5): the profile holds the first strong return; what lies well behind it is occluded where
  // the live image is dark, seen where it is not; in front of it nothing is occluded.
  int hits = 0, hidden = 0, seen_behind = 0;
  const std::size_t sectors = M.occlusion_profile().size();
  for (std::size_t k = 0; k < sectors; ++k) {
    const double r = M.occlusion_profile()[k];
    if (!std::isfinite(r)) continue;
    ++hits;
    EXPECT_GE(r, 3.0);
    const double a = 2 * M_PI * (static_cast<double>(k) + 0.5) / static_cast<double>(sectors);
    EXPECT_NEAR(M.first_hit(a), r, 1e-9);
    const Eigen::Vector2d dir(std::cos(a), std::sin(a));
    EXPECT_FALSE(M.occluded((r + 1.0) * dir));
    const Eigen::Vector2d behind = (r + 3.5) * dir, p = M.T_patch_live() * behind;
    double value = 0;
    const bool inside = M.sample(p.x(), p.y(), value, b2, dx, dy);
    const bool dark = !inside || value < LiveImageOptions{}.occlusion_dark;
    EXPECT_EQ(M.occluded(behind), dark) << "sector " << k << ", Mhat " << value;
    (dark ? hidden : seen_behind)++;
    // between two sectors' centre rays the first return is interpolated linearly
    const double r1 = M.occlusion_profile()[(k + 1) % sectors];
    if (std::isfinite(r1)) {
      EXPECT_NEAR(M.first_hit(a + M_PI / static_cast<double>(sectors)), 0.5 * (r + r1), 1e-9);
    }
  }
  EXPECT_GT(hidden, 50);
  EXPECT_GT(seen_behind, 5);
  EXPECT_GT(hits, 100);
  LiveImageOptions no_gate;
  no_gate.occlusion_gating = false;
  M.build(real_map(), T_map_live, no_gate);
  EXPECT_FALSE(M.occluded(Eigen::Vector2d(60.0, 6.0)));
  expect_error([&] { M.build(SmoothedScanf(), T_map_live); }, ErrorCode::kNumerical, {"empty"});
  expect_error([&] { M.build(real_map(), SE2d::from_xytheta(NAN, 0, 0)); }, ErrorCode::kInvalidArgument,
               {"not finite"});
}

// (R4) against central differences of (R1) under the right perturbation T exp(h e_i), weights
// and gating held at T. Bilinear interpolation has kinks at pixel borders, so a difference that
// straddles one is excused (at most 2 % of the voxels).
TEST(LocalizationProblem, JacobiansMatchFiniteDifferences) {
  const VoxelSubmap S = VoxelSubmap::from_smoothed_scan(real_map(), SE2d::from_xytheta(1.0, 0.5, 0.02));
  LocalizationProblem problem;
  problem.set_submap(S);
  LiveImage<float> M;
  M.build(real_map(), SE2d::from_xytheta(-0.5, 0.3, -0.01));
  const SE2d T = SE2d::from_xytheta(1.3, 0.1, 0.05);
  problem.set_gating(M, T);
  int used = 0, bad = 0;
  for (int k = 0; k < problem.voxels(); ++k) {
    double e, w;
    Eigen::RowVector3d J;
    if (!problem.residual(M, T, k, e, w, &J)) continue;
    ++used;
    const double h = 1e-6;
    Eigen::RowVector3d numeric;
    for (int i = 0; i < 3; ++i) {
      double ep, em, wp, wm;
      const Eigen::Vector3d d = h * Eigen::Vector3d::Unit(i);
      if (!problem.residual(M, T * SE2d::exp(d), k, ep, wp) || !problem.residual(M, T * SE2d::exp(-d), k, em, wm)) {
        numeric(i) = NAN;
        continue;
      }
      numeric(i) = (ep - em) / (2 * h);
    }
    if (!numeric.allFinite() || (numeric - J).norm() > 1e-3 * (1 + J.norm())) ++bad;
  }
  EXPECT_GT(used, 300);
  EXPECT_LT(bad, used / 50) << bad << " of " << used;
  // The weights (R2): at most 1 / (sigma_m^2 / 4) = 400 (sum b^2 >= 1/4), at least
  // 1 / (sigma_m^2 + (k_r 70 m)^2).
  const LocalizationEvaluation ev = problem.evaluate(M, T);
  EXPECT_EQ(ev.used, used);
  EXPECT_EQ(ev.used + ev.out_of_range + ev.outside + ev.occluded, problem.voxels());
  EXPECT_GT(ev.occluded, 0);
  for (int k = 0; k < problem.voxels(); ++k) {
    double e, w;
    if (!problem.residual(M, T, k, e, w)) continue;
    EXPECT_LE(w, 400.0 + 1e-9);
    EXPECT_GE(w, 1.0 / (0.01 + 0.035 * 0.035) - 1e-9);
  }
}

// (R1b): the residual is the voxel's intensity minus the mean of Mhat over its q x q footprint
// points, recomputed here from LiveImage::sample; q = 1 is the specification's centre sample.
TEST(LocalizationProblem, ResidualAveragesTheLiveImageOverTheVoxelFootprint) {
  const VoxelSubmap S = VoxelSubmap::from_smoothed_scan(real_map(), SE2d::from_xytheta(1.0, 0.5, 0.02));
  LiveImage<float> M;
  M.build(real_map(), SE2d::from_xytheta(-0.5, 0.3, -0.01));
  const SE2d T = SE2d::from_xytheta(1.3, 0.1, 0.05);
  float lo = S.voxels().front().intensity, hi = lo;
  for (const Voxel& v : S.voxels()) {
    lo = std::min(lo, v.intensity);
    hi = std::max(hi, v.intensity);
  }
  const double nu = S.voxel_size();
  for (const int q : {1, 2, 3}) {
    LocalizationProblemOptions options;
    options.footprint_samples = q;
    LocalizationProblem problem(options);
    problem.set_submap(S);
    problem.set_gating(M, T);
    int checked = 0;
    double largest_difference = 0;
    for (int k = 0; k < problem.voxels(); k += 7) {
      double e, w;
      if (!problem.residual(M, T, k, e, w)) continue;
      const Voxel& v = S.voxels()[static_cast<std::size_t>(k)];
      double mean = 0;
      for (int a = 0; a < q; ++a) {
        for (int b = 0; b < q; ++b) {
          const Eigen::Vector2d o((a + 0.5) * nu / q - nu / 2, (b + 0.5) * nu / q - nu / 2);
          const Eigen::Vector2d p = M.T_patch_live() * (T.inverse() * (S.centre(v) + o));
          double value, b2, dx, dy;
          ASSERT_TRUE(M.sample(p.x(), p.y(), value, b2, dx, dy));
          mean += value / (q * q);
        }
      }
      const double expected = (v.intensity - lo) / static_cast<double>(hi - lo) - mean;
      largest_difference = std::max(largest_difference, std::abs(e - expected));
      ++checked;
    }
    EXPECT_GT(checked, 40) << q;
    EXPECT_LT(largest_difference, 1e-9) << q;
  }
  LocalizationProblemOptions bad;
  bad.footprint_samples = 0;
  expect_error([&] { LocalizationProblem{bad}; }, ErrorCode::kInvalidArgument, {"footprint"});
}

// (GN1)-(GN4): from 1 m and 3 deg away in every direction, back to the true pose (the identity:
// the submap and the live image come from one smoothed scan, seen from the same pose).
TEST(DirectLocalizer, ConvergesFromOneMetreAndThreeDegrees) {
  const SE2d T_map_radar = SE2d::from_xytheta(0.8, -0.4, 0.03);
  DirectLocalizer localizer;
  localizer.set_submap(VoxelSubmap::from_smoothed_scan(real_map(), T_map_radar));
  LiveImage<float> M;
  M.build(real_map(), T_map_radar);
  for (int k = 0; k < 8; ++k) {
    const double a = k * M_PI / 4;
    for (const double sign : {-1.0, 1.0}) {
      const SE2d T_init = SE2d::from_xytheta(std::cos(a), std::sin(a), sign * 3.0 * M_PI / 180);
      LocalizerSummary summary;
      const SE2d T = localizer.localize(M, T_init, summary);
      ASSERT_TRUE(summary.converged()) << to_string(summary.status) << " from " << k << "," << sign;
      EXPECT_LT(T.translation().norm(), 0.01) << k << "," << sign;
      EXPECT_LT(std::abs(T.angle()) * 180 / M_PI, 0.05) << k << "," << sign;
      EXPECT_LE(summary.iterations, 15);
      EXPECT_LT(summary.final_cost, summary.initial_cost);
      // (GN3): a positive definite covariance of a few mm, the heading the best known.
      EXPECT_GT(summary.covariance.determinant(), 0);
      EXPECT_LT(std::sqrt(summary.covariance(0, 0)), 0.01);
      EXPECT_GT(summary.information_ratio, 1e-3);
    }
  }
  // Statuses: too few voxels when the submap is out of the image; no convergence in one iteration.
  LocalizerSummary summary;
  localizer.localize(M, SE2d::from_xytheta(500, 0, 0), summary);
  EXPECT_EQ(summary.status, LocalizerStatus::kTooFewVoxels);
  DirectLocalizerOptions one;
  one.max_iterations = 1;
  DirectLocalizer short_solver(one);
  short_solver.set_submap(VoxelSubmap::from_smoothed_scan(real_map(), T_map_radar));
  short_solver.localize(M, SE2d::from_xytheta(1, 0, 0.05), summary);
  EXPECT_EQ(summary.status, LocalizerStatus::kNoConvergence);
  EXPECT_THROW(DirectLocalizer().localize(M, SE2d(), summary), Error);
}

sim::DriveOptions quick_drive(sim::WorldKind world, std::uint32_t run, double offset_m, double duration_s) {
  sim::DriveOptions o;
  o.world = world;
  o.seed = 3;
  o.run = run;
  o.duration_s = duration_s;
  o.variant.lateral_offset_m = offset_m;
  o.radar.sub_rays = 3;
  return o;
}

struct Taught {
  TopometricMap map;
  std::vector<SE2d> T_world_vertex;  // ground truth at the vertex times
};

Taught teach(sim::OpenLoopDrive& drive) {
  DirectRadarOdometry<float> dro(drive.options().sensor);
  TeachMapBuilder<float> builder(drive.options().sensor.name);
  const std::vector<GyroSample> gyro = drive.gyro();
  for (int k = 0; k < drive.scan_count(); ++k) {
    const OdometryFrame f = dro.process(drive.scan(k), &gyro);
    builder.add_frame(f, dro);
  }
  Taught t{builder.map(), {}};
  for (const MapVertex& v : t.map.vertices()) t.T_world_vertex.push_back(drive.truth(v.time_us).T_world_radar);
  return t;
}

// A repeat 0.8 m to the right of a 12 s teach (standing 3 s, then about 36 m): every frame
// localized within the targets against ground truth except two blank scans, which are
// dead-reckoned and flagged, with re-acquisition on the next frame; the repeat drives on past the
// end of the taught path, where its frames are flagged off the path and get no reference. On one
// frame, DRL's basin on these simulated submaps: 1 m and 3 deg.
TEST(RepeatLocalizer, LocalizesARepeatSurvivesFailedFramesAndFlagsLeavingThePath) {
  sim::OpenLoopDrive teach_drive(quick_drive(sim::WorldKind::kStructured, 0, 0.0, 12.0));
  const Taught taught = teach(teach_drive);
  ASSERT_GE(taught.map.size(), 5);
  sim::OpenLoopDrive repeat_drive(quick_drive(sim::WorldKind::kStructured, 1, 0.8, 16.0));
  RepeatLocalizer<float> repeat(taught.map, repeat_drive.options().sensor);
  const std::vector<GyroSample> gyro = repeat_drive.gyro();
  const std::vector<int> blank = {26, 27};
  const SE2d T_world_end = taught.T_world_vertex.back();
  double se_long = 0, se_lat = 0, se_yaw = 0;
  int localized = 0, dead_reckoned = 0, off_path = 0, reacquired_after = -1;
  bool checked_basin = false;
  for (int k = 0; k < repeat_drive.scan_count(); ++k) {
    ScanImagef scan = repeat_drive.scan(k);
    const bool is_blank = std::find(blank.begin(), blank.end(), k) != blank.end();
    if (is_blank) scan.intensity.setZero();
    const RepeatFrame f = repeat.process(scan, &gyro);
    const SE2d T_world_live = repeat_drive.truth(f.odometry.time_us).T_world_radar;
    const double beyond_end = (T_world_end.inverse() * T_world_live).translation().x();
    if (is_blank) {
      EXPECT_FALSE(f.localized) << k;
      EXPECT_TRUE(f.flags & kRepeatOdometryFailed) << k;
      EXPECT_FALSE(f.message.empty());
      ++dead_reckoned;
      continue;
    }
    if (beyond_end > 11.0) {  // well past the last vertex: off the path, never a reference
      EXPECT_FALSE(f.localized) << k;
      EXPECT_EQ(f.vertex, -1) << k;
      EXPECT_TRUE(f.flags & kRepeatOffPath) << k << ": " << f.message;
      ++off_path;
      continue;
    }
    if (beyond_end > 0) continue;  // leaving the map: localized or flagged, both fine
    if (k > blank.back() && reacquired_after < 0 && f.localized) reacquired_after = k;
    ASSERT_GE(f.vertex, 0) << k;
    const SE2d truth = taught.T_world_vertex[static_cast<std::size_t>(f.vertex)].inverse() * T_world_live;
    const SE2d error = truth.inverse() * f.T_vertex_live;
    if (!f.localized) {
      ++dead_reckoned;
      ADD_FAILURE() << "frame " << k << " not localized: " << f.message;
      continue;
    }
    ++localized;
    se_long += error.translation().x() * error.translation().x();
    se_lat += error.translation().y() * error.translation().y();
    se_yaw += error.angle() * error.angle();
    EXPECT_EQ(f.ref_time_us, taught.map.vertex(f.vertex).time_us);
    EXPECT_GT(f.covariance.determinant(), 0);
    if (k == 40) {
      checked_basin = true;
      // (GN1)-(GN5) on simulated submaps: from 1 m and 3 deg off the truth in 8 directions, DRL
      // on this frame's live image and vertex reaches the minimum it reaches from the truth
      // (within 2 cm: the objective is flat at the cm scale), a few cm and under 0.15 deg from
      // the truth.
      LiveImage<float> M;
      M.build(repeat.odometry().smoothed_scan(), repeat.odometry().T_map_first() * f.odometry.T_first_curr);
      DirectLocalizer drl;
      drl.set_submap(taught.map.vertex(f.vertex).submap);
      LocalizerSummary at_truth;
      const SE2d optimum = drl.localize(M, truth, at_truth);
      ASSERT_TRUE(at_truth.converged());
      for (int d = 0; d < 8; ++d) {
        const double a = d * M_PI / 4;
        const SE2d start = truth * SE2d::from_xytheta(std::cos(a), std::sin(a), (d % 2 ? 3.0 : -3.0) * M_PI / 180);
        LocalizerSummary summary;
        const SE2d T = drl.localize(M, start, summary);
        EXPECT_TRUE(summary.converged()) << d << ": " << to_string(summary.status) << " after " << summary.iterations;
        const SE2d e = truth.inverse() * T, to_optimum = optimum.inverse() * T;
        EXPECT_LT(to_optimum.translation().norm(), 0.02) << d;  // the minimum reached from the truth
        EXPECT_LT(e.translation().norm(), 0.04) << d;
        EXPECT_LT(std::abs(e.angle()) * 180 / M_PI, 0.15) << d;
      }
    }
  }
  ASSERT_GT(localized, 30);
  const double rms_long = std::sqrt(se_long / localized), rms_lat = std::sqrt(se_lat / localized);
  const double rms_yaw = std::sqrt(se_yaw / localized) * 180 / M_PI;
  RecordProperty("rms_longitudinal_m", std::to_string(rms_long));
  RecordProperty("rms_lateral_m", std::to_string(rms_lat));
  RecordProperty("rms_yaw_deg", std::to_string(rms_yaw));
  EXPECT_LT(rms_long, 0.03);
  EXPECT_LT(rms_lat, 0.03);
  EXPECT_LT(rms_yaw, 0.15);
  EXPECT_EQ(dead_reckoned, 2);
  EXPECT_EQ(reacquired_after, blank.back() + 1);
  EXPECT_GT(off_path, 2);
  EXPECT_TRUE(checked_basin);
}

TEST(RepeatLocalizer, RefusesAnotherSensorsMapAndABadStart) {
  sim::OpenLoopDrive teach_drive(quick_drive(sim::WorldKind::kStructured, 0, 0.0, 2.0));
  const Taught taught = teach(teach_drive);
  expect_error([&] { RepeatLocalizer<float> r(taught.map, sensor_parameters<RAS3>()); }, ErrorCode::kInconsistent,
               {"taught with a RAS6 radar", "RAS3"});
  RepeatOptions bad;
  bad.initial_vertex = taught.map.size();
  expect_error([&] { RepeatLocalizer<float> r(taught.map, sensor_parameters<RAS6>(), bad); },
               ErrorCode::kInvalidArgument, {"initial vertex"});
  expect_error([&] { RepeatLocalizer<float> r(TopometricMap("RAS6"), sensor_parameters<RAS6>()); },
               ErrorCode::kInvalidArgument, {"no vertices"});

  // Standing at the taught start: the first frame acquires; with a jump limit of 0.1 mm every
  // later correction is refused as inconsistent with the odometry, and with an impossible
  // conditioning demand every solve is refused as ill-conditioned. Neither gives a pose.
  sim::OpenLoopDrive still(quick_drive(sim::WorldKind::kStructured, 1, 0.3, 2.0));
  const std::vector<GyroSample> gyro = still.gyro();
  RepeatOptions strict;
  strict.max_jump_m = 1e-4;
  strict.max_jump_deg = 1e-4;
  strict.jump_growth = strict.jump_growth_deg = 0;
  RepeatOptions conditioned;
  conditioned.localizer.min_information_ratio = 0.9999;
  RepeatLocalizer<float> jumpy(taught.map, still.options().sensor, strict);
  RepeatLocalizer<float> picky(taught.map, still.options().sensor, conditioned);
  int jumps = 0;
  for (int k = 0; k < still.scan_count(); ++k) {
    const ScanImagef scan = still.scan(k);
    const RepeatFrame a = jumpy.process(scan, &gyro), b = picky.process(scan, &gyro);
    EXPECT_EQ(a.localized, k == 0) << k << ": " << a.message;
    if (k > 0 && (a.flags & kRepeatJump)) ++jumps;
    EXPECT_FALSE(b.localized) << k;
    EXPECT_TRUE(b.flags & kRepeatLocalizerFailed) << k;
    EXPECT_NE(b.message.find("ill-conditioned"), std::string::npos) << b.message;
  }
  EXPECT_EQ(jumps, still.scan_count() - 1);
}

#ifdef DRTR_PROGRAM
TEST(CliRepeat, WritesTheLocalizationFileAndAReportWithErrors) {
  test::ScratchDir dir("cli_repeat");
  const std::string teach_seq = dir.file("teach"), repeat_seq = dir.file("repeat"), map = dir.file("map");
  ASSERT_EQ(test::run_drtr("simulate --world structured --seed 2 --duration 10 --sub-rays 3 --no-figure --out " +
                           test::quote(teach_seq)).exit_code, 0);
  ASSERT_EQ(test::run_drtr("simulate --world structured --seed 2 --run 1 --offset 0.5 --duration 9 --sub-rays 3 --no-figure --out " +
                           test::quote(repeat_seq)).exit_code, 0);
  ASSERT_EQ(test::run_drtr("teach " + test::quote(teach_seq) + " --map " + test::quote(map) + " --no-figure").exit_code, 0);
  const std::string loc = dir.file("loc.txt"), report = dir.file("report.json");
  const auto r = test::run_drtr("repeat " + test::quote(repeat_seq) + " --map " + test::quote(map) + " --out " +
                                test::quote(loc) + " --report " + test::quote(report));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::vector<LocalizationRecord> records = read_localization_file(loc);
  ASSERT_EQ(records.size(), 36u);
  const TopometricMap taught = load_map(map);
  for (const LocalizationRecord& rec : records) {
    ASSERT_TRUE(rec.information.has_value());
    EXPECT_GT(rec.information->determinant(), 0);
    bool known = false;
    for (const MapVertex& v : taught.vertices()) known |= v.time_us == rec.ref_us;
    EXPECT_TRUE(known) << rec.ref_us;
  }
  std::ifstream in(report);
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["frames"], 36);
  EXPECT_EQ(j["failures"], 0);
  EXPECT_EQ(j["localized"], 36);
  EXPECT_LT(j["errors"]["rms_lateral_m"].get<double>(), 0.05);
  EXPECT_LT(j["errors"]["rms_longitudinal_m"].get<double>(), 0.05);
  EXPECT_LT(j["errors"]["rms_yaw_deg"].get<double>(), 0.2);
  EXPECT_TRUE(j["timing"]["localize"]["mean_ms"].is_number());
  EXPECT_TRUE(std::filesystem::exists(dir.file("loc.png")));

  // SIGINT after the first scan: what was localized is written, the report says partial; exit 130.
  {
    const std::string part = dir.file("partial_loc.txt");
    const auto p = test::run_drtr_interrupted("repeat " + test::quote(repeat_seq) + " --map " + test::quote(map) +
                                              " --out " + test::quote(part) + " --no-figure");
    EXPECT_EQ(p.exit_code, 130) << p.err;
    const auto pj = nlohmann::json::parse(p.out);
    EXPECT_EQ(pj["partial"], true);
    EXPECT_GE(pj["frames"].get<int>(), 1);
    EXPECT_LT(pj["frames"].get<int>(), 36);
    EXPECT_EQ(read_localization_file(part).size(), pj["frames"].get<std::size_t>() - pj["off_path"].get<std::size_t>());
  }

  // A map of another sensor, a corrupted map, no map: exit 1 naming the problem, no file written.
  auto edit = [&](const std::string& name, const std::function<void(const std::string&)>& f) {
    const std::string copy = dir.file(name);
    std::filesystem::copy(map, copy, std::filesystem::copy_options::recursive);
    f(copy);
    return copy;
  };
  const std::string ras3 = edit("ras3", [](const std::string& p) {
    std::vector<std::uint8_t> b = read_file_bytes(p + "/manifest.json");
    std::string text(b.begin(), b.end());
    text.replace(text.find("\"RAS6\""), 6, "\"RAS3\"");
    write_file_atomically(p + "/manifest.json", text);
  });
  const std::string corrupt = edit("corrupt", [](const std::string& p) {
    std::vector<std::uint8_t> b = read_file_bytes(p + "/submaps/000001.vox");
    b[VoxelSubmap::kHeaderBytes + 3] ^= 0x40;
    write_file_atomically(p + "/submaps/000001.vox", b);
  });
  for (const auto& [m, part] : std::vector<std::pair<std::string, std::string>>{
           {ras3, "taught with a RAS3 radar"}, {corrupt, "checksum"}, {dir.file("none"), "no such map folder"}}) {
    const std::string out = dir.file("bad_loc.txt");
    const auto bad = test::run_drtr("repeat " + test::quote(repeat_seq) + " --map " + test::quote(m) + " --out " +
                                    test::quote(out) + " --no-figure");
    EXPECT_EQ(bad.exit_code, 1) << m;
    EXPECT_NE(bad.err.find(part), std::string::npos) << bad.err;
    EXPECT_FALSE(std::filesystem::exists(out));
  }
  EXPECT_EQ(test::run_drtr("repeat " + test::quote(repeat_seq)).exit_code, 2);
}
#endif

// ---------------------------------------------------------------------------------------------
// Name times through odometry and teach (the regression of issue 15): a Boreas-layout RAS3 teach
// named mid-scan, the Boreas convention, gave frames and vertices at first-azimuth times, which
// match no pose of the sequence.

TEST(NameTime, MidScanNamedRas3SequenceKeysFramesAndVerticesByTheFileNames) {
  test::ScratchDir dir("name_time");
  sim::DriveOptions o;
  o.world = sim::WorldKind::kOffroad;
  o.seed = 4;
  o.sensor = sensor_parameters<RAS3>();
  o.speed = sim::default_speed_for(o.sensor);
  o.speed.stationary_start = 0.0;
  o.duration_s = 1.0;
  o.radar.output_bits = 8;
  o.radar.sub_rays = 3;
  o.radar.naming = ScanNaming::kMidScan;
  sim::OpenLoopDrive drive(o);
  BoreasSequenceWriter writer(dir.file("seq"));
  for (int k = 0; k < drive.scan_count(); ++k) {
    const ScanImagef scan = drive.scan(k);
    ASSERT_EQ(scan.naming, ScanNaming::kMidScan);
    writer.add_scan(scan, radar_pose_record(drive.truth(scan.name_time()),
                                            drive.radar().options().mount_height));
  }
  writer.finish(drive.gyro());

  const auto seq = open_radar_sequence(dir.file("seq"));
  ASSERT_EQ(seq->naming(), ScanNaming::kMidScan);
  ASSERT_GE(seq->size(), 4u);
  const std::vector<GyroSample> gyro = seq->gyro().samples;
  DirectRadarOdometry<float> dro(seq->sensor());
  TeachOptions teach_options;
  teach_options.policy = SubmapPolicyKind::kDistance;
  teach_options.distance.spacing_m = 0.2;
  TeachMapBuilder<float> teach(seq->sensor().name, teach_options);
  for (std::size_t i = 0; i < seq->size(); ++i) {
    const ScanImagef scan = seq->read_scan(i);
    const OdometryFrame f = dro.process(scan, &gyro);
    EXPECT_EQ(f.time_us, seq->name_times()[i]);
    EXPECT_EQ(f.time_us, time_from_scan_file_name(seq->scan_path(i)));
    EXPECT_NE(f.time_us, scan.time_us.front());
    teach.add_frame(f, dro);
  }
  ASSERT_GE(teach.map().size(), 1);
  EXPECT_EQ(teach.map().vertices().front().time_us, seq->name_times().front());
  for (const MapVertex& v : teach.map().vertices())
    EXPECT_TRUE(std::binary_search(seq->name_times().begin(), seq->name_times().end(), v.time_us))
        << v.time_us;
  // Every vertex time has its ground-truth pose row (what a benchmark scores against).
  const auto* boreas = dynamic_cast<const BoreasRadarSequence*>(seq.get());
  ASSERT_NE(boreas, nullptr);
  for (const MapVertex& v : teach.map().vertices()) {
    const auto it = std::lower_bound(seq->name_times().begin(), seq->name_times().end(), v.time_us);
    EXPECT_TRUE(boreas->boreas().has_pose_at_scan(
        static_cast<std::size_t>(it - seq->name_times().begin())));
  }
}

}  // namespace
}  // namespace drtr
