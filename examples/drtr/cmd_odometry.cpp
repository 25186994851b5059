// drtr odometry SEQ --out odom.txt [--report report.json] [--layout NAME] [--sensor NAME]
//   [--sensor-param KEY=VALUE]... [--no-gyro] [--solver auto|newton|reference] [--frames N]
//   [--segments short|kitti] [--config FILE]: DRO (ALGORITHMS.md section 2) over a sequence
// folder of any layout drtr reads (Boreas, Oxford Radar RobotCar, MulRan, RADIATE; detected
// unless --layout forces one, io/radar_dataset.hpp). Writes the odometry file of ARCHITECTURE.md
// (T_first_k at every processed scan's name time, the time the dataset's ground truth uses) and a
// JSON report: the sequence as read (layout, sensor, naming, assumptions), frames, flagged and
// failed frames with their reasons, scans skipped (unreadable or refused) with the error, timing
// per stage, the gyro bias over time, the effective configuration and, where the dataset has
// ground truth for the sequence, the per-frame motion errors and the drift of section 6 against it
// (segments of 10-100 m, or KITTI's 100-800 m with --segments kitti).
//
// A scan that fails to decode or that the odometry refuses is reported and skipped; the next one
// is processed across the gap. SIGINT stops the run after the current scan: the outputs are
// written with what was processed, the report says "partial": true, and the exit code is 130.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "config_cli.hpp"
#include "progress.hpp"
#include "sequence_input.hpp"
#include "drtr/eval/odometry_drift.hpp"
#include "drtr/io/atomic_file.hpp"
#include "drtr/io/odometry_file.hpp"
#include "drtr/io/options_json.hpp"
#include "drtr/io/radar_dataset.hpp"
#include "drtr/odometry/direct_radar_odometry.hpp"

namespace drtr::cli {

namespace {

struct OdometryArgs {
  std::string sequence;
  std::string out;
  std::string report;
  SequenceFlags input;
  std::string solver = "auto";
  std::string segments = "short";
  bool no_gyro = false;
  long frames = 0;
  std::string config;
  CLI::Option* solver_option = nullptr;  // given on the command line: wins over the file
};

nlohmann::json number_or_null(bool valid, double value) {
  return valid && std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

/// [m] frames that move less than this have no along-track ratio (D7) in the report.
constexpr double kMinAlongTrackMotion = 0.1;

/// Per-frame motion errors and drift of the processed frames the ground truth covers: the motion
/// between consecutive covered frames, (T_gt_prev^-1 T_gt_k)^-1 (T_prev^-1 T_k), and the drift of
/// section 6 over them, the estimate taken in the frame of the first covered one.
nlohmann::json evaluate(const SequenceGroundTruth& gt, const std::vector<std::size_t>& scan_of_frame,
                        const std::vector<std::int64_t>& times, const std::vector<SE2d>& poses,
                        const std::vector<double>& segment_lengths) {
  std::vector<SE2d> truth, estimate;
  std::vector<std::int64_t> covered_times;
  for (std::size_t f = 0; f < scan_of_frame.size(); ++f) {
    const auto k = gt.find_scan(scan_of_frame[f]);
    if (!k) continue;
    truth.push_back(gt.T_first_k[*k]);
    estimate.push_back(poses[f]);
    covered_times.push_back(times[f]);
  }
  nlohmann::json j;
  j["source"] = gt.source;
  j["frames_covered"] = truth.size();
  if (truth.size() < 2) return j;
  nlohmann::json per_frame = nlohmann::json::array();
  double sum_t2 = 0, sum_r2 = 0, max_t = 0, max_r = 0, sum_ratio = 0;
  std::size_t ratios = 0;
  for (std::size_t k = 1; k < truth.size(); ++k) {
    const SE2d true_motion = truth[k - 1].inverse() * truth[k];
    const SE2d estimated_motion = estimate[k - 1].inverse() * estimate[k];
    const SE2d e = true_motion.inverse() * estimated_motion;
    const double et = e.translation().norm(), er = std::abs(e.angle()) * 180.0 / M_PI;
    const double ratio = along_track_ratio(true_motion, estimated_motion, kMinAlongTrackMotion);
    if (std::isfinite(ratio)) {
      sum_ratio += ratio;
      ++ratios;
    }
    per_frame.push_back({{"time_us", covered_times[k]},
                         {"translation_error_m", et},
                         {"yaw_error_deg", er},
                         {"along_track_ratio", number_or_null(true, ratio)}});
    sum_t2 += et * et;
    sum_r2 += er * er;
    max_t = std::max(max_t, et);
    max_r = std::max(max_r, er);
  }
  const double n = static_cast<double>(truth.size() - 1);
  j["per_frame"] = per_frame;
  j["frame_error"] = {{"translation_rms_m", std::sqrt(sum_t2 / n)},
                      {"translation_max_m", max_t},
                      {"yaw_rms_deg", std::sqrt(sum_r2 / n)},
                      {"yaw_max_deg", max_r},
                      {"along_track_ratio_mean", number_or_null(ratios > 0, sum_ratio / ratios)},
                      {"along_track_frames", ratios}};
  const SE2d first_inverse = estimate.front().inverse();
  for (SE2d& p : estimate) p = first_inverse * p;
  OdometryDriftOptions drift_options;
  drift_options.segment_lengths = segment_lengths;
  const OdometryDrift drift = odometry_drift(truth, estimate, drift_options);
  nlohmann::json per_length = nlohmann::json::array();
  for (const auto& l : drift.per_length)
    per_length.push_back({{"length_m", l.length},
                          {"segments", l.segments},
                          {"translation_percent", number_or_null(l.segments > 0, l.translation_percent)},
                          {"rotation_deg_per_100m", number_or_null(l.segments > 0, l.rotation_deg_per_100m)}});
  const SE2d end_error = truth.back().inverse() * estimate.back();
  j["drift"] = {{"translation_percent", number_or_null(drift.has_segments(), drift.translation_percent)},
                {"rotation_deg_per_100m", number_or_null(drift.has_segments(), drift.rotation_deg_per_100m)},
                {"segments", drift.segments},
                {"path_length_m", drift.path_length},
                {"per_length", per_length},
                {"end_position_error_m", end_error.translation().norm()},
                {"end_heading_error_deg", end_error.angle() * 180.0 / M_PI}};
  return j;
}

void run(const OdometryArgs& a, Context& context) {
  const std::unique_ptr<RadarSequence> seq = open_sequence(a.sequence, a.input, "odometry");
  const std::size_t count = frames_to_process(*seq, a.frames);
  CommandRequest request;
  request.file = a.config;
  request.sensor = seq->sensor();  // from the layout, the images and --sensor / --sensor-param
  request.flags = [&a](CommandConfig& c) {
    if (*a.solver_option) c.odometry.solver = enum_from_name<OdometrySolverKind>(a.solver, "--solver");
    if (a.no_gyro) c.odometry.use_gyro = false;
  };
  const CommandConfig config = command_config(request);

  const SequenceGyro sequence_gyro = read_sequence_gyro(*seq, !config.odometry.use_gyro);
  const std::vector<GyroSample>& gyro = sequence_gyro.samples;

  const DirectRadarOdometryOptions& options = config.odometry;
  DirectRadarOdometry<float> dro(config.sensor, options);
  std::vector<std::int64_t> times;
  std::vector<std::size_t> scan_of_frame;
  std::vector<SE2d> poses;
  std::vector<double> t_pre, t_solve, t_map, t_total;
  nlohmann::json flagged = nlohmann::json::array(), skipped = nlohmann::json::array();
  nlohmann::json bias_over_time = nlohmann::json::array();
  long failures = 0, iterations = 0;
  const InterruptGuard interrupt;
  ProgressBar progress("odometry", static_cast<long>(count));
  std::size_t i = 0;
  for (; i < count && !interrupt.interrupted(); ++i) {
    const std::optional<OdometryFrame> processed = process_scan_or_skip(
        *seq, i, skipped, "odometry",
        [&](const ScanImagef& scan) { return dro.process(scan, gyro.empty() ? nullptr : &gyro); });
    progress.update(static_cast<long>(i + 1));
    if (!processed) continue;  // a bad scan loses itself, not the run
    const OdometryFrame& f = *processed;
    times.push_back(f.time_us);  // == seq->name_times()[i]: the scan's name time
    scan_of_frame.push_back(i);
    poses.push_back(f.T_first_curr);
    t_pre.push_back(f.timings.preprocess_ms);
    t_solve.push_back(f.timings.solve_ms);
    t_map.push_back(f.timings.map_update_ms);
    t_total.push_back(f.timings.total_ms);
    iterations += f.iterations;
    if (f.failed()) ++failures;
    if (f.failed() || f.flags != 0 || f.status == FrameStatus::kDegraded)
      flagged.push_back({{"index", i}, {"time_us", f.time_us}, {"status", to_string(f.status)},
                         {"flags", frame_flag_names(f.flags)}, {"message", f.message}});
    // The bias at the first frame, at every keyframe check, every 10 s (standstills move it too)
    // and at the last frame.
    if (f.used_gyro && (bias_over_time.empty() || f.bias_check || i + 1 == count ||
                        f.time_us - bias_over_time.back()["time_us"].get<std::int64_t>() >= 10'000'000))
      bias_over_time.push_back({{"time_us", f.time_us}, {"bias_rad_s", f.gyro_bias},
                                {"sigma_rad_s", f.gyro_bias_sigma}, {"measured", f.bias_check}});
  }
  progress.finish();
  const bool partial = interrupt.interrupted();
  ensure(!times.empty(), ErrorCode::kInconsistent,
         seq->root() + ": no scan of the " + std::to_string(i) + " read could be processed (see above)");
  write_odometry_file(a.out, times, poses);

  nlohmann::json report;
  report["sequence"] = seq->describe_json();
  report["odometry_file"] = a.out;
  report["partial"] = partial;
  report["scans_read"] = i;
  report["frames"] = times.size();
  report["failures"] = failures;
  report["flagged_frames"] = flagged;
  report["skipped_scans"] = skipped;
  report["solver"] = enum_name(options.solver);
  report["mean_iterations"] = static_cast<double>(iterations) / static_cast<double>(times.size());
  report["gyro"] = {{"source", sequence_gyro.source},
                    {"samples", gyro.size()},
                    {"bias_rad_s", dro.gyro_bias().bias()},
                    {"bias_sigma_rad_s", dro.gyro_bias().sigma()},
                    {"bias_initialised", dro.gyro_bias().initialised()},
                    {"bias_over_time", bias_over_time}};
  report["timing"] = {{"preprocess", stage_stats(t_pre)},
                      {"solve", stage_stats(t_solve)},
                      {"map_update", stage_stats(t_map)},
                      {"total", stage_stats(t_total)}};
  if (seq->ground_truth() && !seq->ground_truth()->empty()) {
    const std::vector<double> lengths =
        a.segments == "kitti" ? std::vector<double>{100, 200, 300, 400, 500, 600, 700, 800}
                              : OdometryDriftOptions{}.segment_lengths;
    report["ground_truth"] = evaluate(*seq->ground_truth(), scan_of_frame, times, poses, lengths);
  }
  report["config"] = config.json;
  emit_report(report, a.report);
  context.exit_code = partial ? 130 : 0;
}

}  // namespace

void add_odometry_command(CLI::App& app, Context& context) {
  auto args = std::make_shared<OdometryArgs>();
  CLI::App* cmd = app.add_subcommand(
      "odometry", "Direct radar odometry (DRO) over a sequence folder (Boreas, Oxford, MulRan, RADIATE)");
  cmd->add_option("SEQ", args->sequence, "sequence folder of any layout drtr reads")->required();
  cmd->add_option("--out", args->out, "odometry file to write: <t_us> + 12 values of T_first_k")
      ->required();
  cmd->add_option("--report", args->report, "also write the JSON report (printed anyway) here");
  add_sequence_options(*cmd, args->input);
  cmd->add_flag("--no-gyro", args->no_gyro, "ignore the IMU: estimate the yaw rate per scan");
  args->solver_option =
      cmd->add_option("--solver", args->solver,
                      "auto (default: reference with gyro, Newton without), newton or reference "
                      "(normalised gradient ascent)")
          ->check(CLI::IsMember({"auto", "newton", "reference"}));
  cmd->add_option("--frames", args->frames, "process only the first N scans (0: all)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--segments", args->segments,
                  "drift segment lengths against the ground truth: short (10-100 m, default) or kitti "
                  "(100-800 m)")
      ->check(CLI::IsMember({"short", "kitti"}));
  add_config_option(*cmd, args->config);
  cmd->callback([args, &context] { run(*args, context); });
}

}  // namespace drtr::cli
