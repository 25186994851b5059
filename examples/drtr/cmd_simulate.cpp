// drtr simulate --world W --seed S --duration SEC --sensor ras3|ras6 [--offset M]
//   [--oscillate AMP,PERIOD] [--run N] [--naming ...] [--config FILE] --out DIR: a simulated drive
// as a Boreas-layout sequence (radar/<t>.png named by their mid-scan azimuth on RAS6 and their
// first azimuth on RAS3, or as --naming says; applanix/radar_poses.csv with T_enu_radar of the
// z-down radar frame at the name times; applanix/imu.csv) plus simulation.json describing world,
// sensor and the effective configuration, and a figure.
#include <nlohmann/json.hpp>

#include <iostream>
#include <memory>
#include <sstream>

#include "commands.hpp"
#include "config_cli.hpp"
#include "figure.hpp"
#include "progress.hpp"
#include "drtr/core/cartesian_grid.hpp"
#include "drtr/io/options_json.hpp"
#include "drtr/io/sequence_writer.hpp"
#include "drtr/sim/drive.hpp"
#include "drtr/sim/receiver_artefacts.hpp"

namespace drtr::cli {

namespace {

struct SimulateArgs {
  std::string world = "structured";
  std::uint64_t seed = 1;
  double duration = 0;
  std::string sensor;
  double offset = 0;
  std::string oscillate;
  std::uint32_t run = 0;
  std::string out;
  std::string figure;
  bool no_figure = false;
  double max_speed = 0;
  double gyro_bias = 0.002;
  int compression = 1;
  int sub_rays = sim::RadarModelOptions{}.sub_rays;
  double radiometry_variation = 0;
  std::string naming = "auto";
  std::string config;
  // the options given on the command line: they win over the config file
  CLI::Option *world_option = nullptr, *seed_option = nullptr, *duration_option = nullptr,
              *offset_option = nullptr, *run_option = nullptr, *max_speed_option = nullptr,
              *gyro_bias_option = nullptr, *sub_rays_option = nullptr;
};

/// --oscillate AMP,PERIOD into the drive's variant.
void apply_oscillation(const std::string& text, sim::RouteVariant& v) {
  std::stringstream ss(text);
  char comma = 0;
  double amp = 0, period = 0;
  if (!(ss >> amp >> comma >> period) || comma != ',' || !ss.eof() || period <= 0)
    throw Error(ErrorCode::kInvalidArgument,
                "--oscillate takes AMP,PERIOD in metres (e.g. 1,20), got '" + text + "'");
  v.oscillation_amplitude_m = amp;
  v.oscillation_period_m = period;
}

/// The command line's options over the configuration's simulation section (layer 4).
void apply_flags(const SimulateArgs& a, CommandConfig& c) {
  sim::DriveOptions& o = c.simulation;
  if (*a.world_option) o.world = enum_from_name<sim::WorldKind>(a.world, "--world");
  if (*a.seed_option) o.seed = a.seed;
  if (*a.run_option) o.run = a.run;
  if (*a.duration_option) {
    ensure(a.duration >= 0, ErrorCode::kInvalidArgument, "--duration must be >= 0");
    o.duration_s = a.duration;
  }
  if (*a.offset_option) o.variant.lateral_offset_m = a.offset;
  if (!a.oscillate.empty()) apply_oscillation(a.oscillate, o.variant);
  if (*a.max_speed_option) o.speed.max_speed = a.max_speed;
  if (*a.gyro_bias_option) o.gyro.bias = a.gyro_bias;
  if (*a.sub_rays_option) o.radar.sub_rays = a.sub_rays;
  if (a.naming != "auto") o.radar.naming = scan_naming_from_string(a.naming);
}

/// Cartesian view of one scan beside the world map with the driven path and the scan's pose.
void write_figure(const std::string& path, sim::OpenLoopDrive& drive, const ScanImagef& scan,
                  const sim::MotionState& at_scan) {
  Figure fig(1600, 840);
  fig.title(20, 30, std::string("drtr simulate: ") + sim::to_string(drive.world().kind) + " world, seed " +
                        std::to_string(drive.options().seed) + ", " + scan.sensor.name);
  const float radius = static_cast<float>(std::min(100.0, drive.radar().max_range()));
  const auto grid = CartesianGrid<float>::from_radius(radius, radius / 500.0f);
  const ImageX<float> cart = polar_to_cartesian(scan, grid);
  const float hi = std::max(1.0f, cart.maxCoeff());
  fig.image(cart, 20, 50, 760, 760, 0.0f, hi, 0.7);
  fig.text(20, 830, "scan at t = " + std::to_string(scan.name_time()) +
                        " us, radar frame (forward up), " + std::to_string(int(radius)) + " m radius");

  const auto& world = drive.world();
  MapView map(fig, 800, 50, 780, 760, world.min_corner, world.max_corner);
  for (const auto& w : world.walls)
    map.line(w.a, w.b, w.specular ? Rgb{0.1, 0.3, 0.9} : Rgb{0.2, 0.2, 0.2}, 1.5);
  const double dot = std::max(0.6, 0.15 * map.scale());
  for (const auto& s : world.scatterers)
    map.dot(s.position, s.transmission > 0.8 ? dot * 0.6 : dot * 1.5,
            s.transmission > 0.8 ? Rgb{0.2, 0.6, 0.2} : Rgb{0.4, 0.25, 0.1}, 0.6);
  std::vector<Eigen::Vector2d> driven;
  for (std::int64_t t = drive.options().start_us; t <= drive.end_us(); t += 250000)
    driven.push_back(drive.truth(t).T_world_radar.translation());
  map.polyline(world.route, Rgb{0.8, 0.8, 0.8}, 1.0);
  map.polyline(driven, Rgb{0.85, 0.1, 0.1}, 2.0);
  map.pose(at_scan.T_world_radar.translation(), at_scan.T_world_radar.angle(), 10.0, Rgb{0, 0, 0});
  fig.text(800, 830, "world map, north up: walls (blue: specular), scatterers, route (grey), driven path (red)");
  fig.save(path);
}

}  // namespace

void add_simulate_command(CLI::App& app, Context& context) {
  auto a = std::make_shared<SimulateArgs>();
  CLI::App* cmd = app.add_subcommand(
      "simulate", "Simulate a drive and write it as a Boreas-layout sequence with ground truth");
  a->world_option = cmd->add_option("--world", a->world, "world kind: structured, corridor or offroad")
                        ->capture_default_str();
  a->seed_option = cmd->add_option("--seed", a->seed, "world seed (the same seed gives the same world)")
                       ->capture_default_str();
  a->duration_option = cmd->add_option("--duration", a->duration,
                                       "seconds to simulate from the first scan (0: the whole route)")
                           ->capture_default_str();
  cmd->add_option("--sensor", a->sensor,
                  "ras6 (Doppler, 10 m/s on-road) or ras3 (1.5 m/s off-road); default: the config file's, "
                  "else ras6");
  a->offset_option =
      cmd->add_option("--offset", a->offset, "lateral offset from the route [m], positive to the right");
  cmd->add_option("--oscillate", a->oscillate,
                  "AMP,PERIOD: sinusoid across the route, amplitude and period in metres");
  a->run_option =
      cmd->add_option("--run", a->run, "drive index selecting the noise (teach 0, repeats 1, 2, ...)")
          ->capture_default_str();
  cmd->add_option("--out", a->out, "output folder (its radar/ must be empty or absent)")->required();
  cmd->add_option("--figure", a->figure, "figure path (default OUT/simulation.png)");
  cmd->add_flag("--no-figure", a->no_figure, "do not write the figure");
  a->max_speed_option = cmd->add_option("--max-speed", a->max_speed, "override the speed limit [m/s]");
  a->gyro_bias_option =
      cmd->add_option("--gyro-bias", a->gyro_bias, "gyro bias [rad/s]")->capture_default_str();
  cmd->add_option("--png-compression", a->compression, "zlib level of the PNG scans, 0..9")
      ->capture_default_str();
  a->sub_rays_option =
      cmd->add_option("--sub-rays", a->sub_rays,
                      "rays per beam across its width, odd (fewer: faster, a coarser beam pattern)")
          ->check(CLI::Range(1, 99))
          ->capture_default_str();
  cmd->add_option("--naming", a->naming,
                  "which azimuth's time names the scans: mid-scan, first-azimuth, or auto (mid-scan "
                  "on RAS6 as Boreas-RT, first-azimuth on RAS3 as the Warthog)")
      ->check(CLI::IsMember({"auto", "mid-scan", "first-azimuth"}))
      ->capture_default_str();
  cmd->add_option("--radiometry-variation", a->radiometry_variation,
                  "K in [0, 1]: each receiver artefact (noise floor, range ripple, leakage, chirp gain, "
                  "range and azimuth sidelobes, streaks) at a factor drawn uniformly on [1-K, 1+2K] "
                  "of its measured level, per seed and run; 0: the measured levels")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  add_config_option(*cmd, a->config);
  cmd->callback([a, &context] {
    CommandRequest request;
    request.file = a->config;
    request.sensor = sensor_flag(a->sensor);
    request.flags = [&a](CommandConfig& c) { apply_flags(*a, c); };
    const CommandConfig config = command_config(request);
    const std::string sensor_name = config.sensor.name;
    ensure(sensor_name == RAS6::kName || sensor_name == RAS3::kName, ErrorCode::kInvalidArgument,
           "drtr simulate models ras6 and ras3 only, not the " + sensor_name);
    ensure(config.simulation.radar.output_bits == 8, ErrorCode::kInvalidArgument,
           "simulation.radar.output_bits: drtr simulate writes 8-bit polar PNGs, so it must be 8, not " +
               std::to_string(config.simulation.radar.output_bits));
    sim::DriveOptions o = config.drive_options();
    const sim::ReceiverArtefactFactors artefacts =
        sim::draw_receiver_artefact_factors(a->radiometry_variation, o.seed, o.run);
    o.radar = sim::scale_receiver_artefacts(o.radar, artefacts);
    sim::OpenLoopDrive drive(o);

    BoreasSequenceWriter writer(a->out);
    PolarPngWriteOptions png;
    png.compression_level = a->compression;
    const double mount = drive.radar().options().mount_height;
    ProgressBar progress("drtr simulate", drive.scan_count());
    ScanImagef figure_scan;
    sim::MotionState figure_state;
    double path_length = 0;
    Eigen::Vector2d previous = drive.truth(o.start_us).T_world_radar.translation();
    for (int k = 0; k < drive.scan_count(); ++k) {
      const ScanImagef scan = drive.scan(k);
      const sim::MotionState truth = drive.truth(scan.name_time());
      writer.add_scan(scan, radar_pose_record(truth, mount), png);
      path_length += (truth.T_world_radar.translation() - previous).norm();
      previous = truth.T_world_radar.translation();
      if (k == drive.scan_count() / 2) {
        figure_scan = scan;
        figure_state = truth;
      }
      progress.update(k + 1);
    }
    progress.finish();
    const std::vector<GyroSample> gyro = drive.gyro();
    writer.finish(gyro);

    const auto& world = drive.world();
    const auto& radar = drive.radar().options();
    nlohmann::json j;
    j["drtr"] = "simulate";
    j["world"] = {{"kind", sim::to_string(world.kind)},
                  {"seed", o.seed},
                  {"checksum", sim::world_checksum(world)},
                  {"walls", world.walls.size()},
                  {"scatterers", world.scatterers.size()},
                  {"route_waypoints", world.route.size()},
                  {"min_corner", {world.min_corner.x(), world.min_corner.y()}},
                  {"max_corner", {world.max_corner.x(), world.max_corner.y()}},
                  {"frame", "W: x east, y south, z down; T_enu_W = diag(1,-1,-1)"}};
    j["sensor"] = {{"name", o.sensor.name},
                   {"range_resolution_m", o.sensor.range_resolution},
                   {"bins", o.sensor.bins},
                   {"azimuths", o.sensor.azimuths},
                   {"encoder_size", o.sensor.encoder_size},
                   {"rotation_hz", o.sensor.rotation_hz},
                   {"alternating_chirp", o.sensor.alternating_chirp},
                   {"doppler_beta_s", drive.radar().beta()},
                   {"output_bits", drive.radar().output_bits()},
                   {"naming", to_string(figure_scan.naming)}};
    j["radar_model"] = {{"beam_width_deg", radar.beam_width_deg},
                        {"mount_height_m", radar.mount_height},
                        {"doppler", radar.doppler},
                        {"multipath", radar.multipath},
                        {"ground_strike", radar.ground_strike}};
    nlohmann::json factors;
    for (std::size_t i = 0; i < sim::ReceiverArtefactFactors::kNames.size(); ++i)
      factors[sim::ReceiverArtefactFactors::kNames[i]] = artefacts[i];
    j["radiometry"] = {{"variation", a->radiometry_variation}, {"factors", factors}};
    j["drive"] = {{"run", o.run},
                  {"start_us", o.start_us},
                  {"end_us", drive.end_us()},
                  {"scans", drive.scan_count()},
                  {"truncated_to_route", drive.truncated()},
                  {"path_length_m", path_length},
                  {"lateral_offset_m", o.variant.lateral_offset_m},
                  {"oscillation_amplitude_m", o.variant.oscillation_amplitude_m},
                  {"oscillation_period_m", o.variant.oscillation_period_m},
                  {"max_speed_mps", o.speed.max_speed},
                  {"stationary_start_s", o.speed.stationary_start}};
    j["gyro"] = {{"rate_hz", o.gyro.rate_hz},
                 {"bias_radps", o.gyro.bias},
                 {"noise_std_radps", o.gyro.noise_std()},
                 {"samples", gyro.size()}};
    j["config"] = config.json;
    const std::string json_path = (writer.root() / "simulation.json").string();
    write_file_atomically(json_path, j.dump(2) + "\n");
    if (!a->no_figure) {
      const std::string fig = a->figure.empty() ? (writer.root() / "simulation.png").string() : a->figure;
      write_figure(fig, drive, figure_scan, figure_state);
      j["figure"] = fig;
    }
    std::cout << j.dump(2) << std::endl;
    context.exit_code = 0;
  });
}

}  // namespace drtr::cli
