// tests/test_dro_pipeline.cpp: the DirectRadarOdometry pipeline (drtr/odometry/
// direct_radar_odometry.hpp) against simulated ground truth: drift with and without gyro, RAS6
// (Doppler) and RAS3, the gyro bias after the stationary start, the per-frame result, and bad input
// (a gap in scan times, NaN and missing gyro samples, a scan without returns, a reversal of
// direction), each handled without divergence and reported; and `drtr odometry` end to end.
// Drives are short (tens of scans) so that the suite stays quick, also under the sanitizers; the
// full-length accuracy figures come from `drtr simulate` + `drtr odometry` (README).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "drtr/eval/odometry_drift.hpp"
#include "drtr/io/colossus_decoder.hpp"
#include "drtr/io/colossus_encoder.hpp"
#include "drtr/io/scan_assembler.hpp"
#include "drtr/io/odometry_file.hpp"
#include "drtr/odometry/direct_radar_odometry.hpp"
#include "drtr/sim/drive.hpp"
#include "drtr/sim/world_generator.hpp"
#include "test_data.hpp"
#ifdef DRTR_PROGRAM
#include "run_program.hpp"
#endif

namespace drtr {
namespace {

struct DroRun {
  std::vector<OdometryFrame> frames;
  std::vector<SE2d> truth;     // T_first_k from the simulator at the frames' report times
  std::vector<SE2d> estimate;  // T_first_k of the odometry
  std::vector<Eigen::Vector2d> true_velocity;  // [m/s] at the report times
  double bias = 0;             // [rad/s] final gyro-bias estimate
  bool bias_initialised = false;
};

// Runs DRO over scans [first, first + count) of a simulated drive. `edit_scan` and `edit_gyro`
// inject faults.
template <typename EditScan = std::nullptr_t>
DroRun run_drive(sim::OpenLoopDrive& drive, int count, bool use_gyro,
              DirectRadarOdometryOptions options = {}, EditScan edit_scan = nullptr,
              std::vector<GyroSample>* gyro_override = nullptr, int first = 0, int stride = 1) {
  const std::vector<GyroSample> gyro = gyro_override ? *gyro_override : drive.gyro();
  DirectRadarOdometry<float> dro(drive.options().sensor, options);
  DroRun run;
  SE2d T_w_first;
  for (int i = 0; i < count; ++i) {
    const int k = first + i * stride;
    if (k >= drive.scan_count()) break;
    ScanImagef scan = drive.scan(k);
    if constexpr (!std::is_same_v<EditScan, std::nullptr_t>) edit_scan(i, scan);
    run.frames.push_back(dro.process(scan, use_gyro ? &gyro : nullptr));
    const sim::MotionState truth = drive.truth(run.frames.back().time_us);
    if (i == 0) T_w_first = truth.T_world_radar;
    run.truth.push_back(T_w_first.inverse() * truth.T_world_radar);
    run.estimate.push_back(run.frames.back().T_first_curr);
    run.true_velocity.push_back(truth.velocity_radar);
  }
  run.bias = dro.gyro_bias().bias();
  run.bias_initialised = dro.gyro_bias().initialised();
  return run;
}

sim::DriveOptions drive_options(sim::WorldKind world, const SensorParameters& sensor,
                                double duration_s, std::uint64_t seed = 1) {
  sim::DriveOptions o;
  o.world = world;
  o.seed = seed;
  o.sensor = sensor;
  o.speed = sim::default_speed_for(sensor);
  o.duration_s = duration_s;
  return o;
}

OdometryDrift drift_of(const DroRun& run, std::vector<double> lengths) {
  OdometryDriftOptions o;
  o.segment_lengths = std::move(lengths);
  return odometry_drift(run.truth, run.estimate, o);
}

int count_status(const DroRun& run, FrameStatus status) {
  int n = 0;
  for (const auto& f : run.frames) n += f.status == status;
  return n;
}

// RAS6 on the structured world with gyro: the stationary start gives the gyro bias, then the
// drive accelerates to about 8 m/s; translational drift over 10-40 m segments within 0.5 %,
// rotation within 0.3 deg/100 m... measured on this short drive with margin (see asserts).
TEST(DroPipeline, Ras6StructuredWithGyro) {
  sim::OpenLoopDrive drive(drive_options(sim::WorldKind::kStructured, sensor_parameters<RAS6>(), 14.0));
  const DroRun run = run_drive(drive, drive.scan_count(), true);
  ASSERT_EQ(static_cast<int>(run.frames.size()), 56);
  EXPECT_EQ(run.frames.front().status, FrameStatus::kFirstFrame);
  EXPECT_EQ(count_status(run, FrameStatus::kFailed), 0);
  for (const auto& f : run.frames) {
    EXPECT_TRUE(f.used_gyro) << f.index;
    EXPECT_EQ(f.flags, 0u) << f.index << ": " << f.message;  // a clean drive raises no flag
    EXPECT_GT(f.pixels, 1000) << f.index;
    EXPECT_GE(f.timings.total_ms, f.timings.solve_ms);
  }
  const OdometryDrift drift = drift_of(run, {10, 20, 30, 40});
  ASSERT_TRUE(drift.has_segments());
  std::printf("RAS6 structured gyro: %.3f %% %.3f deg/100m over %zu segments, path %.1f m\n",
              drift.translation_percent, drift.rotation_deg_per_100m, drift.segments,
              drift.path_length);
  EXPECT_LT(drift.translation_percent, 0.5);
  EXPECT_LT(drift.rotation_deg_per_100m, 0.3);
  // Velocity of the moving frames against the truth.
  double worst = 0;
  for (std::size_t i = 1; i < run.frames.size(); ++i)
    worst = std::max(worst, (run.frames[i].velocity - run.true_velocity[i]).norm());
  EXPECT_LT(worst, 0.5);
  // The gyro bias (0.002 rad/s simulated) after the 3 s stationary start, within 10 %.
  EXPECT_TRUE(run.bias_initialised);
  EXPECT_NEAR(run.bias, drive.options().gyro.bias, 0.1 * std::abs(drive.options().gyro.bias));
}

// Without gyro the yaw rate is a state.
TEST(DroPipeline, Ras6StructuredWithoutGyro) {
  sim::OpenLoopDrive drive(drive_options(sim::WorldKind::kStructured, sensor_parameters<RAS6>(), 14.0));
  const DroRun run = run_drive(drive, drive.scan_count(), false);
  EXPECT_EQ(count_status(run, FrameStatus::kFailed), 0);
  for (const auto& f : run.frames) EXPECT_FALSE(f.used_gyro);
  const OdometryDrift drift = drift_of(run, {10, 20, 30, 40});
  std::printf("RAS6 structured no gyro: %.3f %% %.3f deg/100m\n", drift.translation_percent,
              drift.rotation_deg_per_100m);
  EXPECT_LT(drift.translation_percent, 1.0);
  EXPECT_LT(drift.rotation_deg_per_100m, 2.0);
}

// RAS3 (no alternating chirps, 1.5 m/s off-road profile) with gyro, on the offroad world.
TEST(DroPipeline, Ras3OffroadWithGyro) {
  sim::OpenLoopDrive drive(drive_options(sim::WorldKind::kOffroad, sensor_parameters<RAS3>(), 20.0));
  const DroRun run = run_drive(drive, drive.scan_count(), true);
  EXPECT_EQ(count_status(run, FrameStatus::kFailed), 0);
  const OdometryDrift drift = drift_of(run, {5, 10, 15});
  ASSERT_TRUE(drift.has_segments());
  std::printf("RAS3 offroad gyro: %.3f %% %.3f deg/100m, path %.1f m\n", drift.translation_percent,
              drift.rotation_deg_per_100m, drift.path_length);
  EXPECT_LT(drift.translation_percent, 1.0);
}

// A gap in scan times (every other scan from some point dropped), NaN and missing gyro samples, a
// scan without returns: flagged, never diverging.
TEST(DroPipeline, BadInputIsReportedWithoutDivergence) {
  sim::OpenLoopDrive drive(drive_options(sim::WorldKind::kStructured, sensor_parameters<RAS6>(), 16.0));
  std::vector<GyroSample> gyro = drive.gyro();
  // NaN samples over 15 ms (patched: within max_gyro_gap) and a 300 ms hole without samples.
  const std::int64_t t_nan = drive.scan_start_us(40) + 100000;
  const std::int64_t t_hole = drive.scan_start_us(50) + 50000;
  std::vector<GyroSample> edited;
  for (GyroSample s : gyro) {
    if (s.time_us >= t_nan && s.time_us < t_nan + 15000) s.yaw_rate = std::nan("");
    if (s.time_us >= t_hole && s.time_us < t_hole + 300000) continue;
    edited.push_back(s);
  }
  // Scan 44 loses every return; scans 56 and 57 are skipped (a 0.75 s gap).
  std::vector<int> used;
  DirectRadarOdometry<float> dro(drive.options().sensor);
  std::vector<OdometryFrame> frames;
  SE2d T_w_first;
  double worst_position = 0;
  for (int k = 0; k < drive.scan_count(); ++k) {
    if (k == 56 || k == 57) continue;
    ScanImagef scan = drive.scan(k);
    if (k == 44) scan.intensity.setZero();
    frames.push_back(dro.process(scan, &edited));
    const SE2d truth = drive.truth(frames.back().time_us).T_world_radar;
    if (frames.size() == 1) T_w_first = truth;
    const SE2d error = (T_w_first.inverse() * truth).inverse() * frames.back().T_first_curr;
    worst_position = std::max(worst_position, error.translation().norm());
    used.push_back(k);
  }
  auto frame_of = [&](int k) {
    return frames[static_cast<std::size_t>(std::find(used.begin(), used.end(), k) - used.begin())];
  };
  EXPECT_TRUE(frame_of(40).has(kGyroPatched) || frame_of(41).has(kGyroPatched));
  EXPECT_TRUE(frame_of(50).has(kGyroUnusable) || frame_of(51).has(kGyroUnusable));
  EXPECT_FALSE(frame_of(50).used_gyro && frame_of(50).has(kGyroUnusable));
  EXPECT_TRUE(frame_of(44).has(kNoReturns));
  EXPECT_TRUE(frame_of(44).failed());
  EXPECT_FALSE(frame_of(44).message.empty());
  EXPECT_TRUE(frame_of(58).has(kTimeGap));
  EXPECT_FALSE(frame_of(58).failed());
  EXPECT_FALSE(frame_of(45).failed());
  for (const auto& f : frames) {
    EXPECT_TRUE(f.T_first_curr.translation().allFinite());
    EXPECT_TRUE(f.velocity.allFinite());
  }
  // Over ~70 m with those faults, the position stays within a couple of percent.
  EXPECT_LT(worst_position, 1.5);
}

// Driving forwards, stopping and reversing: the reversal is flagged and tracked.
TEST(DroPipeline, ReversalIsReportedAndTracked) {
  const SensorParameters sensor = sensor_parameters<RAS6>();
  const sim::World world = sim::make_world(sim::WorldKind::kStructured, 2);
  const Eigen::Vector2d p0 = world.route.front();
  const Eigen::Vector2d dir = (world.route[1] - p0).normalized();
  const double heading = std::atan2(dir.y(), dir.x());
  const std::int64_t t0 = 1733239500000000LL;
  // s(t): 0 for 1 s, +2 m/s^2 to 4 m/s, then -2 m/s^2 to -4 m/s (stop at 3 s), coasting after.
  auto speed = [](double t) {
    if (t < 1) return 0.0;
    if (t < 3) return 2.0 * (t - 1);
    if (t < 7) return 4.0 - 2.0 * (t - 3);
    return -4.0;
  };
  auto distance = [&](double t) {  // integral of speed, piecewise
    double s = 0;
    const double dt = 1e-4;
    for (double u = 0; u < t; u += dt) s += speed(std::min(u + dt / 2, t)) * std::min(dt, t - u);
    return s;
  };
  std::vector<double> table;
  for (int i = 0; i <= 10000; ++i) table.push_back(distance(i * 1e-3));
  sim::MotionFunction motion = [&](std::int64_t t_us) {
    const double t = std::clamp(1e-6 * static_cast<double>(t_us - t0), 0.0, 10.0);
    const double s = table[static_cast<std::size_t>(std::llround(t * 1000))];
    sim::MotionState m;
    m.time_us = t_us;
    m.T_world_radar = SE2d(heading, p0 + s * dir);
    m.velocity_radar = Eigen::Vector2d(speed(t), 0);
    return m;
  };
  sim::RadarSimulator radar(world, sensor, {}, 7);
  DirectRadarOdometry<float> dro(sensor);
  std::vector<OdometryFrame> frames;
  double worst = 0;
  for (int k = 0; k < 36; ++k) {
    const ScanImagef scan = radar.simulate_scan(t0 + k * 250000, motion, static_cast<std::uint32_t>(k));
    frames.push_back(dro.process(scan));
    const SE2d truth = motion(frames.back().time_us).T_world_radar;
    const SE2d first = motion(frames.front().time_us).T_world_radar;
    worst = std::max(worst, ((first.inverse() * truth).inverse() * frames.back().T_first_curr)
                                .translation().norm());
  }
  int reversals = 0, failed = 0;
  for (const auto& f : frames) {
    reversals += f.has(kReversal);
    failed += f.failed();
  }
  EXPECT_EQ(reversals, 1);  // once, not at the standstill in between
  EXPECT_EQ(failed, 0);
  EXPECT_LT(frames.back().velocity.x(), -3.5);
  EXPECT_LT(worst, 0.3);
}

// The degraded mode: with an acceleration limit below the drive's (1 m/s^2), every accelerating
// frame's speed change looks implausible; it is re-solved with the robust weights (C4) and, still
// too fast, fails: flagged with its reason and carried at constant velocity, never accepted.
TEST(DroPipeline, ImplausibleSpeedChangesAreFlaggedAndNotAccepted) {
  sim::OpenLoopDrive drive(drive_options(sim::WorldKind::kStructured, sensor_parameters<RAS6>(), 7.0));
  DirectRadarOdometryOptions options;
  options.max_acceleration_mps2 = 0.4;  // 0.1 m/s per scan
  // The reference's degraded mode alone: no recovery after the failed frames, no pair prediction.
  options.motion_recovery = false;
  options.pair_prediction = false;
  const DroRun run = run_drive(drive, 16, true, options, nullptr, nullptr, 12);
  int flagged = 0;
  for (std::size_t i = 1; i < run.frames.size(); ++i) {
    const OdometryFrame& f = run.frames[i];
    if (!f.has(kAcceleration)) continue;
    ++flagged;
    EXPECT_NE(f.message.find("robust weights"), std::string::npos) << f.message;
    if (f.failed()) {
      EXPECT_EQ(f.velocity, run.frames[i - 1].velocity) << i;  // the prediction is kept
    } else {
      EXPECT_EQ(f.status, FrameStatus::kDegraded);
      EXPECT_LE((f.velocity - run.frames[i - 1].velocity).norm(), 0.1 + 1e-9);
    }
  }
  EXPECT_GE(flagged, 5);
}

// Scans that travel through a Colossus TCP stream (encoded, decoded, assembled at the encoder
// wrap) give exactly the odometry of the scans themselves.
TEST(DroPipeline, ScansFromAColossusStreamGiveTheSameOdometry) {
  sim::OpenLoopDrive drive(drive_options(sim::WorldKind::kStructured, sensor_parameters<RAS6>(), 9.0));
  std::vector<ScanImagef> direct;
  std::vector<std::uint8_t> stream;
  ColossusScanEncodeOptions enc;
  for (int k = 24; k < 32; ++k) {
    direct.push_back(drive.scan(k));
    // Row 0 of a simulated RAS6 scan is a down-chirp: an odd sweep counter (even = up).
    const auto bytes = encode_scan_stream(direct.back(), static_cast<std::uint16_t>(1 + 400 * k), 8, enc);
    stream.insert(stream.end(), bytes.begin(), bytes.end());
    enc.include_configuration = false;
  }
  ColossusStreamDecoder decoder;
  decoder.feed(stream);
  decoder.finish();
  std::optional<ScanAssembler> assembler;
  std::vector<ScanImagef> decoded;
  ScanAssembler::Options assembly;
  assembly.naming = direct.front().naming;  // a stream names no scan: as the simulator did
  while (auto m = decoder.next()) {
    if (m->type == ColossusMessageType::kConfiguration) {
      assembler.emplace(parse_colossus_configuration(*m), assembly);
    } else if (is_colossus_fft_type(m->type)) {
      ASSERT_TRUE(assembler.has_value());
      if (auto a = assembler->add(parse_colossus_fft(*m))) decoded.push_back(std::move(a->scan));
    }
  }
  if (auto a = assembler->flush()) decoded.push_back(std::move(a->scan));
  ASSERT_EQ(decoded.size(), direct.size());
  const std::vector<GyroSample> gyro = drive.gyro();
  DirectRadarOdometry<float> from_stream(decoded.front().sensor), from_scans(direct.front().sensor);
  for (std::size_t i = 0; i < direct.size(); ++i) {
    const OdometryFrame a = from_stream.process(decoded[i], &gyro);
    const OdometryFrame b = from_scans.process(direct[i], &gyro);
    EXPECT_EQ(a.time_us, b.time_us);
    EXPECT_EQ(a.T_first_curr.translation(), b.T_first_curr.translation()) << i;
    EXPECT_EQ(a.velocity, b.velocity) << i;
    EXPECT_NE(a.status, FrameStatus::kFailed);
  }
  EXPECT_GT(from_stream.frames(), 0);
}

// A scan with lost azimuths (rows missing, as from a stream that dropped packets) is processed and
// flagged; a scan with NaN intensities is refused with an error naming the problem.
TEST(DroPipeline, LostAzimuthsAreFlaggedAndNaNIsRefused) {
  sim::OpenLoopDrive drive(drive_options(sim::WorldKind::kStructured, sensor_parameters<RAS6>(), 8.0));
  const std::vector<GyroSample> gyro = drive.gyro();
  DirectRadarOdometry<float> dro(drive.options().sensor);
  std::vector<OdometryFrame> frames;
  for (int k = 20; k < 30; ++k) {
    ScanImagef scan = drive.scan(k);
    if (k == 25) {  // drop rows 150-159
      ScanImagef cut = ScanImagef::zeros(scan.sensor, 390, scan.bins());
      for (int n = 0, m = 0; n < 400; ++n) {
        if (n >= 150 && n < 160) continue;
        cut.intensity.row(m) = scan.intensity.row(n);
        cut.time_us[m] = scan.time_us[n];
        cut.encoder[m] = scan.encoder[n];
        cut.angle[m] = scan.angle[n];
        cut.up_chirp[m] = scan.up_chirp[n];
        ++m;
      }
      scan = cut;
    }
    frames.push_back(dro.process(scan, &gyro));
  }
  EXPECT_TRUE(frames[5].has(kLostAzimuths));
  EXPECT_NE(frames[5].message.find("10 azimuths missing"), std::string::npos) << frames[5].message;
  for (const auto& f : frames) EXPECT_FALSE(f.failed()) << f.index << ": " << f.message;
  const SE2d first = drive.truth(frames.front().time_us).T_world_radar;
  const SE2d last = drive.truth(frames.back().time_us).T_world_radar;
  EXPECT_LT(((first.inverse() * last).inverse() * frames.back().T_first_curr).translation().norm(), 0.1);

  ScanImagef bad = drive.scan(30);
  bad.intensity(3, 100) = std::numeric_limits<float>::quiet_NaN();
  try {
    dro.process(bad, &gyro);
    ADD_FAILURE() << "a NaN intensity was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("NaN"), std::string::npos) << e.what();
  }
}

TEST(DroPipeline, RejectsAScanOfAnotherSensor) {
  DirectRadarOdometry<float> dro(sensor_parameters<RAS6>());
  auto scan = ScanImagef::zeros(sensor_parameters<RAS3>(), 400, RAS3::kBins);
  for (int n = 0; n < 400; ++n) scan.time_us[n] = 1000 + n;
  EXPECT_THROW(dro.process(scan), Error);
  DirectRadarOdometryOptions bad;
  bad.max_acceleration_mps2 = 0;
  EXPECT_THROW(DirectRadarOdometry<float>(sensor_parameters<RAS6>(), bad), Error);
}

#ifdef DRTR_PROGRAM
TEST(CliOdometry, WritesTheOdometryFileAndAReportWithDrift) {
  test::ScratchDir dir("cli_odom");
  const std::string seq = dir.file("seq");
  ASSERT_EQ(test::run_drtr("simulate --world structured --seed 2 --duration 8 --sensor ras6 --no-figure --out " +
                           test::quote(seq)).exit_code, 0);
  const std::string odom = dir.file("odom.txt"), report = dir.file("report.json");
  const auto r = test::run_drtr("odometry " + test::quote(seq) + " --out " + test::quote(odom) +
                                " --report " + test::quote(report));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto records = read_odometry_file(odom);
  ASSERT_EQ(records.size(), 32u);
  std::ifstream in(report);
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["frames"], 32);
  EXPECT_EQ(j["failures"], 0);
  EXPECT_EQ(j["sequence"]["layout"]["name"], "boreas");
  EXPECT_EQ(j["partial"], false);
  const auto& gt = j["ground_truth"];
  EXPECT_EQ(gt["frames_covered"], 32);
  EXPECT_EQ(gt["per_frame"].size(), 31u);
  EXPECT_TRUE(gt["drift"]["translation_percent"].is_number());
  EXPECT_LT(gt["drift"]["end_position_error_m"].get<double>(), 0.3);
  EXPECT_LT(gt["frame_error"]["translation_max_m"].get<double>(), 0.05);
  EXPECT_EQ(gt["drift"]["per_length"].size(), 10u);
  EXPECT_TRUE(j["timing"]["solve"]["mean_ms"].is_number());
  EXPECT_EQ(j["gyro"]["samples"].get<int>() > 0, true);

  const auto no_gyro = test::run_drtr("odometry " + test::quote(seq) + " --no-gyro --frames 6 --out " +
                                      test::quote(dir.file("o2.txt")));
  ASSERT_EQ(no_gyro.exit_code, 0) << no_gyro.err;
  EXPECT_EQ(nlohmann::json::parse(no_gyro.out)["gyro"]["samples"], 0);

  // SIGINT after the first frame: the frames processed are written, the report says partial, the
  // exit code is 130.
  {
    const std::string part = dir.file("part.txt");
    const auto interrupted = test::run_drtr_interrupted("odometry " + test::quote(seq) + " --out " + test::quote(part));
    EXPECT_EQ(interrupted.exit_code, 130) << interrupted.err;
    const auto p = nlohmann::json::parse(interrupted.out);
    EXPECT_EQ(p["partial"], true);
    EXPECT_GE(p["frames"].get<int>(), 1);
    EXPECT_LT(p["frames"].get<int>(), 32);
    EXPECT_EQ(read_odometry_file(part).size(), p["frames"].get<std::size_t>());
  }

  // A scan that does not decode is reported and skipped; the run goes on across the gap.
  std::vector<std::string> pngs;
  for (const auto& entry : std::filesystem::directory_iterator(seq + "/radar")) pngs.push_back(entry.path().string());
  std::sort(pngs.begin(), pngs.end());
  ASSERT_GE(pngs.size(), 10u);
  std::filesystem::resize_file(pngs[5], 100);
  const auto damaged = test::run_drtr("odometry " + test::quote(seq) + " --frames 10 --segments kitti --out " +
                                      test::quote(dir.file("o4.txt")));
  ASSERT_EQ(damaged.exit_code, 0) << damaged.err;
  const auto d = nlohmann::json::parse(damaged.out);
  EXPECT_EQ(d["frames"], 9);
  ASSERT_EQ(d["skipped_scans"].size(), 1u);
  EXPECT_EQ(d["skipped_scans"][0]["index"], 5);
  EXPECT_NE(d["skipped_scans"][0]["error"].get<std::string>().find(pngs[5]), std::string::npos);
  EXPECT_EQ(d["ground_truth"]["drift"]["per_length"].size(), 8u);  // 100-800 m
  EXPECT_EQ(read_odometry_file(dir.file("o4.txt")).size(), 9u);

  const auto missing = test::run_drtr("odometry " + test::quote(dir.file("nothing")) + " --out " +
                                      test::quote(dir.file("o3.txt")));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("nothing"), std::string::npos) << missing.err;
  EXPECT_FALSE(std::filesystem::exists(dir.file("o3.txt")));
  EXPECT_EQ(test::run_drtr("odometry").exit_code, 2);
}

// The real Oxford pair through the program: the layout detected, the one motion's error against
// the dataset's radar odometry that of the library (RealOxfordPairMatchesTheGroundTruth).
TEST(CliOdometry, RealOxfordPairAgainstTheDatasetsGroundTruth) {
  test::ScratchDir dir("cli_odom_oxford");
  const auto r = test::run_drtr("odometry " + test::quote(test::data_path("oxford/2019-01-10-14-36-48-pair")) +
                                " --out " + test::quote(dir.file("odom.txt")));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("Oxford Radar RobotCar layout"), std::string::npos) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sequence"]["sensor"]["model"], "CTS350-X");
  EXPECT_DOUBLE_EQ(j["sequence"]["sensor"]["range_resolution_m"].get<double>(), 0.0432);
  EXPECT_EQ(j["frames"], 2);
  const auto& e = j["ground_truth"]["per_frame"];
  ASSERT_EQ(e.size(), 1u);
  EXPECT_LT(e[0]["translation_error_m"].get<double>(), 0.03);
  EXPECT_LT(e[0]["yaw_error_deg"].get<double>(), 0.1);
  ASSERT_GE(j["flagged_frames"].size(), 2u);
  EXPECT_EQ(j["flagged_frames"][0]["flags"], nlohmann::json::array({"velocity assumed"}));
  // teach keys the map's vertices by the scans' name times (Oxford: the first azimuth's), the
  // times of the dataset's ground truth
  const auto teach = test::run_drtr("teach " + test::quote(test::data_path("oxford/2019-01-10-14-36-48-pair")) +
                                    " --no-figure --map " + test::quote(dir.file("map")));
  ASSERT_EQ(teach.exit_code, 0) << teach.err;
  const auto manifest = nlohmann::json::parse(test::slurp(dir.file("map/manifest.json")));
  ASSERT_GE(manifest["vertices"].size(), 1u);
  EXPECT_EQ(manifest["vertices"][0]["time_us"], 1547131050856549);
  EXPECT_EQ(nlohmann::json::parse(teach.out)["sequence"]["layout"]["name"], "oxford");

  const auto forced = test::run_drtr("odometry " + test::quote(test::data_path("oxford/2019-01-10-14-36-48-pair")) +
                                     " --layout radiate --out " + test::quote(dir.file("x.txt")));
  EXPECT_EQ(forced.exit_code, 1);
  EXPECT_FALSE(std::filesystem::exists(dir.file("x.txt")));
}
#endif

}  // namespace
}  // namespace drtr
