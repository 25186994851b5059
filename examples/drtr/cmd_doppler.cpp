// drtr doppler SCAN.png [--sensor NAME] [--up-chirp-sign +1|-1] [--json]: the ego velocity of one
// scan from its alternating chirps alone (odometry/doppler_term.hpp, estimate_doppler_velocity).
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "commands.hpp"
#include "drtr/core/error.hpp"
#include "drtr/io/polar_png.hpp"
#include "drtr/odometry/doppler_term.hpp"
#include "drtr/odometry/preprocessing.hpp"

namespace drtr::cli {

void add_doppler_command(CLI::App& app, Context& context) {
  struct Args {
    std::string scan;
    std::string sensor;
    std::string up_chirp_sign = "+1";
    double max_speed = 40.0;
    bool json = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "doppler", "Ego velocity of one scan from its alternating up/down chirps (Doppler term only)");
  cmd->footer(
      "The velocity is in the radar frame (x forward, y right) [m/s]. Up- and down-chirp azimuths\n"
      "see a target 2 beta d^T v / range_resolution bins apart; which flag is the up-chirp differs\n"
      "between public sources, hence --up-chirp-sign: +1 (default) is the Boreas devkit's mapping\n"
      "(byte 10 = 255 is the up-chirp, measured range r + beta d^T v), -1 the opposite (the DRO\n"
      "code's). Flipping it flips the whole estimate (every shift sigma_n changes sign), so the\n"
      "mapping a recording needs is the one that gives vx > 0 on a scan taken driving forward at a\n"
      "few m/s. A (nearly) stationary scan cannot tell: the Boreas-RT RAS6 test frame gives\n"
      "v = (+0.07, -0.21) m/s with +1 and (-0.07, +0.21) with -1, a forward speed below the\n"
      "single-frame noise (about 0.06 m/s per component).");
  cmd->add_option("SCAN", args->scan, "polar PNG scan (Boreas/Oxford convention)")->required();
  cmd->add_option("--sensor", args->sensor,
                  "sensor model (RAS6, RAS3, CIR204-H, CTS350-X); default: inferred from the width");
  cmd->add_option("--up-chirp-sign", args->up_chirp_sign,
                  "s_n of azimuths flagged up-chirp (byte 10 = 255): +1 (devkit, default) or -1");
  cmd->add_option("--max-speed", args->max_speed, "[m/s] largest speed searched (default 40)");
  cmd->add_flag("--json", args->json, "print the result as JSON");
  cmd->callback([args, &context] {
    double sign = 0;
    if (args->up_chirp_sign == "+1" || args->up_chirp_sign == "1" || args->up_chirp_sign == "+")
      sign = 1;
    else if (args->up_chirp_sign == "-1" || args->up_chirp_sign == "-")
      sign = -1;
    else
      throw Error(ErrorCode::kInvalidArgument,
                  "--up-chirp-sign must be +1 or -1 (got '" + args->up_chirp_sign + "')");
    PolarPngReadOptions read;
    if (!args->sensor.empty()) read.sensor = sensor_by_name(args->sensor);
    const ScanImagef raw = read_polar_png(args->scan, read);
    raw.validate(args->scan);
    DopplerTermOptions term_options;
    const PreprocessOptions window = doppler_preprocess_options(
        PreprocessOptions{}, raw.sensor, kDopplerWindowMarginM,
        &term_options);  // (D8), as the odometry does
    const PreprocessedScan<float> scan = preprocess_scan(raw, window);
    DopplerOptions doppler;
    doppler.up_chirp_sign = sign;
    const DopplerTerm<float> term(scan, raw, doppler, term_options);
    if (!term.available())
      throw Error(ErrorCode::kInvalidArgument,
                  args->scan + ": no Doppler velocity from this scan: " + term.reason());
    DopplerVelocityOptions options;
    options.max_speed_mps = args->max_speed;
    const DopplerVelocity estimate = estimate_doppler_velocity(term, options);

    nlohmann::json j;
    j["file"] = args->scan;
    j["sensor"] = raw.sensor.name;
    j["ok"] = estimate.ok;
    j["reason"] = estimate.reason;
    j["velocity_mps"] = {estimate.velocity.x(), estimate.velocity.y()};
    j["speed_mps"] = estimate.velocity.norm();
    j["forward_speed_mps"] = estimate.velocity.x();
    j["beta_s"] = term.beta();
    j["up_chirp_sign"] = sign;
    j["chirp_mapping"] = sign > 0
                             ? "s = +1 on rows flagged 255, -1 on rows flagged 0 (Boreas devkit)"
                             : "s = -1 on rows flagged 255, +1 on rows flagged 0 (DRO code)";
    j["rows_used"] = estimate.rows;
    j["objective"] = estimate.objective;
    j["vote_rows"] = estimate.vote;
    j["iterations"] = estimate.iterations;
    j["scan_time_us"] = raw.name_time();
    j["naming"] = to_string(raw.naming);
    if (!estimate.ok) {
      if (args->json) std::cout << j.dump(2) << std::endl;
      throw Error(ErrorCode::kNumerical, args->scan + ": no Doppler velocity: " + estimate.reason);
    }
    if (args->json) {
      std::cout << j.dump(2) << std::endl;
    } else {
      std::printf("%s: %s\n", args->scan.c_str(), raw.sensor.name);
      std::printf("  velocity   [%.3f, %.3f] m/s (x forward, y right)\n", estimate.velocity.x(),
                  estimate.velocity.y());
      std::printf("  speed      %.3f m/s, forward %.3f m/s\n", estimate.velocity.norm(),
                  estimate.velocity.x());
      std::printf("  beta       %.5f s, up-chirp sign %+d\n", term.beta(), static_cast<int>(sign));
      std::printf("  rows used  %d, objective %.4g\n", estimate.rows, estimate.objective);
    }
    context.exit_code = 0;
  });
}

}  // namespace drtr::cli
