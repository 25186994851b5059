// drtr info SCAN.png [--sensor NAME]: decode one polar scan and print its metadata as JSON.
#include <nlohmann/json.hpp>

#include <iostream>
#include <optional>

#include "commands.hpp"
#include "drtr/io/polar_png.hpp"

namespace drtr::cli {

namespace {

nlohmann::json chirp_pattern(const ScanImagef& scan) {
  nlohmann::json j;
  if (scan.sensor.azimuth_flag != AzimuthFlag::kChirp) {
    long valid = 0;
    for (auto v : scan.valid) valid += v;
    j["byte10"] = "valid flag";
    j["valid_azimuths"] = valid;
    j["invalid_azimuths"] = static_cast<long>(scan.valid.size()) - valid;
    return j;
  }
  long up = 0;
  bool alternating = true;
  for (std::size_t n = 0; n < scan.up_chirp.size(); ++n) {
    up += scan.up_chirp[n];
    if (n > 0 && scan.up_chirp[n] == scan.up_chirp[n - 1]) alternating = false;
  }
  j["byte10"] = "chirp flag (255 = up-chirp)";
  j["alternating"] = alternating;
  j["first_row"] = scan.up_chirp.empty() ? "none" : (scan.up_chirp[0] ? "up" : "down");
  j["up_chirp_azimuths"] = up;
  j["down_chirp_azimuths"] = static_cast<long>(scan.up_chirp.size()) - up;
  return j;
}

}  // namespace

void add_info_command(CLI::App& app, Context& context) {
  struct Args {
    std::string scan;
    std::string sensor;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("info", "Decode one polar PNG scan and print its metadata as JSON");
  cmd->add_option("SCAN", args->scan, "polar PNG scan (Boreas/Oxford convention)")->required();
  cmd->add_option("--sensor", args->sensor,
                  "sensor model (RAS6, RAS3, CIR204-H, CTS350-X); default: inferred from the width");
  cmd->callback([args, &context] {
    PolarPngReadOptions options;
    if (!args->sensor.empty()) options.sensor = sensor_by_name(args->sensor);
    const ScanImagef scan = read_polar_png(args->scan, options);
    const double mean = scan.intensity.cast<double>().mean();
    nlohmann::json j;
    j["file"] = args->scan;
    j["sensor"] = scan.sensor.name;
    j["azimuths"] = scan.azimuths();
    j["bins"] = scan.bins();
    j["range_resolution_m"] = scan.sensor.range_resolution;
    j["range_offset_m"] = scan.sensor.range_offset;
    j["max_range_m"] = scan.sensor.range_of_bin(scan.bins() - 1);
    j["first_timestamp_us"] = scan.time_us.front();
    j["last_timestamp_us"] = scan.time_us.back();
    j["mid_scan_timestamp_us"] = scan.name_time(ScanNaming::kMidScan);
    j["duration_us"] = scan.time_us.back() - scan.time_us.front();
    j["encoder"] = {{"first", scan.encoder.front()},
                    {"last", scan.encoder.back()},
                    {"encoder_size", scan.sensor.encoder_size}};
    j["chirp_pattern"] = chirp_pattern(scan);
    j["intensity"] = {{"min", scan.intensity.minCoeff()},
                      {"max", scan.intensity.maxCoeff()},
                      {"mean", mean}};
    std::cout << j.dump(2) << std::endl;
    context.exit_code = 0;
  });
}

}  // namespace drtr::cli
