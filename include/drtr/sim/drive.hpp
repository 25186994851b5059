// drtr/sim/drive.hpp: one open-loop simulated drive: a world, a route driven as a teach or repeat
// variant, the radar scans and gyro samples it produces, and the ground truth at any time.
// `drtr simulate` writes one of these as a Boreas-layout sequence; tests use it in memory.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/gyro_sample.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/sim/gyro_model.hpp"
#include "drtr/sim/radar_model.hpp"
#include "drtr/sim/route.hpp"
#include "drtr/sim/world_generator.hpp"

namespace drtr::sim {

struct DriveOptions {
  WorldKind world = WorldKind::kStructured;
  std::uint64_t seed = 1;       ///< the world's seed: the same seed is the same world
  std::uint32_t run = 0;        ///< drive index: teach 0, repeats 1, 2, ...; selects the noise
  SensorParameters sensor = sensor_parameters<RAS6>();
  /// [s] simulated time from the first scan, stationary start included; <= 0: the whole route.
  double duration_s = 0;
  std::int64_t start_us = 1733239500000000LL;  ///< [us, UTC] time of the first azimuth
  RouteVariant variant;         ///< lateral offset / oscillation across the path
  SpeedProfileOptions speed;    ///< defaults to RAS6 on-road; RAS3: SpeedProfileOptions::ras3_offroad()
  WorldOptions world_options;
  RadarModelOptions radar;
  GyroModelOptions gyro;        ///< its seed is replaced by one derived from (seed, run)
};

/// The usual speed profile for a sensor: RAS6 on-road (up to 10 m/s), RAS3 off-road (1.5 m/s).
inline SpeedProfileOptions default_speed_for(const SensorParameters& sensor) {
  return std::string(sensor.name) == RAS3::kName ? SpeedProfileOptions::ras3_offroad()
                                                 : SpeedProfileOptions{};
}

class OpenLoopDrive {
 public:
  explicit OpenLoopDrive(const DriveOptions& options)
      : options_(options),
        world_(make_world(options.world, options.seed, options.world_options)),
        trajectory_(make_path(world_, options.world_options.path), world_.terrain, options.start_us,
                    options.speed, options.variant),
        radar_(world_, options.sensor, options.radar, noise_seed(1)) {
    const double period_s = options_.sensor.scan_period();
    const double available_s = 1e-6 * static_cast<double>(trajectory_.end_us() - options_.start_us);
    const double duration_s = options_.duration_s > 0 ? options_.duration_s : available_s;
    ensure(duration_s >= period_s, ErrorCode::kInvalidArgument,
           "simulated drive: duration must cover at least one scan");
    scans_ = static_cast<int>(std::floor(std::min(duration_s, available_s) / period_s + 1e-9));
    ensure(scans_ > 0, ErrorCode::kInvalidArgument, "simulated drive has no scan");
    truncated_ = duration_s > available_s + period_s;
  }

  const DriveOptions& options() const { return options_; }
  const World& world() const { return world_; }
  const RouteTrajectory& trajectory() const { return trajectory_; }
  const RadarSimulator& radar() const { return radar_; }
  /// Number of scans; the drive covers [start_us, end_us()).
  int scan_count() const { return scans_; }
  /// True when the requested duration was longer than the route and was cut at its end.
  bool truncated() const { return truncated_; }
  std::int64_t scan_start_us(int k) const {
    return options_.start_us +
           static_cast<std::int64_t>(std::llround(k * 1e6 * options_.sensor.scan_period()));
  }
  std::int64_t end_us() const { return scan_start_us(scans_); }

  /// Scan k (motion-distorted: each azimuth at its own time). Deterministic in (seed, run, k).
  ScanImagef scan(int k) {
    ensure(k >= 0 && k < scans_, ErrorCode::kInvalidArgument, "scan index out of range");
    return radar_.simulate_scan(scan_start_us(k), trajectory_.motion_function(),
                                static_cast<std::uint32_t>(k));
  }

  MotionState truth(std::int64_t time_us) const { return trajectory_.state_at(time_us); }

  /// Gyro samples over the whole drive (bias and noise of options().gyro).
  std::vector<GyroSample> gyro() const {
    GyroModelOptions g = options_.gyro;
    g.seed = noise_seed(2);
    return simulate_gyro(trajectory_.motion_function(), options_.start_us, end_us(), g);
  }

 private:
  std::uint64_t noise_seed(std::uint64_t what) const {
    return Rng::stream(options_.seed, (static_cast<std::uint64_t>(options_.run) << 8) | what).next();
  }

  DriveOptions options_;
  World world_;
  RouteTrajectory trajectory_;
  RadarSimulator radar_;
  int scans_ = 0;
  bool truncated_ = false;
};

}  // namespace drtr::sim
