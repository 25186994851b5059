// The closed loop (sim/mission.hpp, ALGORITHMS.md section 5): a scripted teach, the map, and an
// autonomous repeat steered by the MPC on DRO + DRL alone, scored against ground truth; with a
// radar outage and corrupted scans in the middle of the repeat. Short routes: these are the
// slowest tests (they run in the Release stage only).
#include <gtest/gtest.h>

#include <cmath>

#include "drtr/sim/mission.hpp"
#include "expect_error.hpp"
#include "run_program.hpp"
#include "test_data.hpp"
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

namespace drtr {
namespace {

using test::expect_error;

sim::MissionOptions short_mission(sim::WorldKind world, double length_m) {
  sim::MissionOptions o;
  o.world = world;
  o.seed = 2;
  o.route_length_m = length_m;
  o.radar.sub_rays = 3;
  return o;
}

// Targets of issue 7 point 4 on a structured route: path-tracking RMS <= 5 cm, max <= 20 cm, no
// frame flagged, the repeat completed at the end of the path; localization within the accuracy
// of the open-loop repeats.
TEST(Mission, TracksTheTaughtPathOnTheRadarAlone) {
  const sim::MissionResult r = sim::run_mission(short_mission(sim::WorldKind::kStructured, 40));
  ASSERT_TRUE(r.completed) << r.abandon_reason;
  EXPECT_FALSE(r.abandoned);
  EXPECT_GE(r.submaps, 3);
  EXPECT_NEAR(r.taught_length_m, 40, 8);
  EXPECT_EQ(r.flagged_frames, 0);
  EXPECT_EQ(r.dropped_scans + r.corrupted_scans, 0);
  EXPECT_LT(r.tracking_rms_m, 0.05);
  EXPECT_LT(r.tracking_max_m, 0.20);
  EXPECT_LT(r.localization.rms_lateral_m, 0.03);
  EXPECT_LT(r.localization.rms_longitudinal_m, 0.03);
  EXPECT_LT(r.localization.rms_yaw_deg, 0.15);
  // it drove the path: ended near its end, at the target speed in between
  EXPECT_GT(r.steps.back().path_s, r.taught_length_m - 0.5);
  double fastest = 0;
  for (const auto& s : r.steps) {
    EXPECT_LE(std::abs(s.command.v), 1.5 + 1e-9);
    EXPECT_LE(std::abs(s.command.w), 0.5 + 1e-9);
    fastest = std::max(fastest, s.command.v);
  }
  EXPECT_GT(fastest, 0.6);
}

// Issue 7 point 5: a 2 s outage and 3 s of corrupted scans: the frames are flagged (corrupted
// scans never give an accepted localization), the controller slows and stops rather than drive
// blind, and the repeat resumes on the path to the end.
TEST(Mission, SurvivesARadarOutageAndCorruptedScans) {
  sim::MissionOptions o = short_mission(sim::WorldKind::kStructured, 40);
  o.faults.outage_at = 0.3;
  o.faults.corrupt_at = 0.6;
  const sim::MissionResult r = sim::run_mission(o);
  ASSERT_TRUE(r.completed) << r.abandon_reason;
  const double scans_per_s = 1.0 / o.sensor.scan_period();
  EXPECT_NEAR(r.dropped_scans, 2.0 * scans_per_s, 1.0);
  EXPECT_NEAR(r.corrupted_scans, 3.0 * scans_per_s, 1.0);
  int corrupted_localized = 0;
  for (const auto& f : r.frames) corrupted_localized += f.corrupted && f.localized;
  EXPECT_EQ(corrupted_localized, 0);
  EXPECT_GE(r.flagged_frames, r.corrupted_scans);
  EXPECT_GT(r.blind_s, 1.0);
  // stopped while blind: commanded speed 0 for a while during each fault
  int stopped_blind = 0;
  for (const auto& s : r.steps) stopped_blind += s.blind && s.target_speed == 0 && std::abs(s.command.v) < 0.05;
  EXPECT_GT(stopped_blind, 5);
  EXPECT_LT(r.tracking_rms_m, 0.05);
  EXPECT_LT(r.tracking_max_m, 0.20);
  EXPECT_LT(r.localization.rms_lateral_m, 0.04);
}

TEST(Mission, RefusesBadOptions) {
  sim::MissionOptions o;
  o.route_length_m = 5;
  expect_error([&] { sim::run_mission(o); }, ErrorCode::kInvalidArgument, {"route"});
  o = sim::MissionOptions{};
  o.stop_after_s = 0.1;  // before slow_after
  expect_error([&] { sim::run_mission(o); }, ErrorCode::kInvalidArgument, {"stop_after"});
  o = sim::MissionOptions{};
  o.faults.corrupt_at = 1.5;
  expect_error([&] { sim::run_mission(o); }, ErrorCode::kInvalidArgument, {"fault"});
}

#ifdef DRTR_PROGRAM
// `drtr demo`: the table on stdout, report.json with every route's figures, the figures; a route
// that is not built in is a usage error.
TEST(CliDemo, RunsTheMissionAndWritesTheTableReportAndFigures) {
  test::ScratchDir dir("demo");
  const std::string out = dir.file("demo");
  const auto r = test::run_drtr("demo --routes structured --length 25 --seed 3 --no-faults --out " + test::quote(out));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("| structured | RAS6 |"), std::string::npos) << r.out;
  std::ifstream in(out + "/report.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_EQ(j.size(), 1u);
  EXPECT_EQ(j[0]["route"], "structured");
  EXPECT_TRUE(j[0]["completed"].get<bool>());
  EXPECT_GT(j[0]["submaps"].get<int>(), 1);
  EXPECT_LT(j[0]["path_tracking"]["rms_m"].get<double>(), 0.05);
  EXPECT_EQ(j[0]["dropped_scans"].get<int>(), 0);
  for (const char* f : {"/demo.png", "/structured.png"}) EXPECT_GT(std::filesystem::file_size(out + f), 10000u) << f;
  EXPECT_EQ(test::run_drtr("demo --routes moon --out " + test::quote(out)).exit_code, 2);
}
#endif

}  // namespace
}  // namespace drtr
