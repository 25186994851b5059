// drtr/sim/vehicle_model.hpp: closed-loop ground truth: a unicycle driven by velocity commands.
//
// State in W (motion_state.hpp: z down, heading clockwise from above): pose (x, y, theta), the
// executed forward speed v [m/s] and yaw rate omega [rad/s] (positive turning right). A command
// (v_cmd, w_cmd) is held for the duration of step(command, dt). Per command:
//   executed command = clamp(command + actuation noise, +-max_speed, +-max_yaw_rate);
// then, continuously over the step,
//   yaw rate, YawRateLag::kFirstOrder:    tau d omega/dt = w_cmd - omega (exact exponential),
//             YawRateLag::kDiscreteBlend: omega = 0.4 w_prev + 0.6 w_cmd, constant over the step
//                                         (the model of ALGORITHMS.md section 5; w_prev is the
//                                         previous executed command; 0.4 is blend_previous);
//   speed:    tau_v dv/dt = v_cmd - v (or v = v_cmd when speed_time_constant = 0);
//   slip:     lateral body velocity v_y = -slip_gain v omega (a turning vehicle slides outward:
//             to the left, -y, in a right turn);
//   motion:   d(x, y)/dt = R(theta) (v, v_y), d theta/dt = omega, integrated by RK4 over internal
//             steps of internal_step.
// The state after every internal step is recorded, so that motion_function() answers any time in
// the driven interval [start_us, time_us] by interpolation (SE2::interpolate for the pose, linear
// for the rates): a radar model asks it for every azimuth time of a scan the vehicle is driving
// through, so closed-loop scans are motion distorted too. Times outside the interval give the
// first or latest state. Pitch, roll and ground height come from the terrain (terrain_attitude).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/sim/motion_state.hpp"
#include "drtr/sim/random.hpp"
#include "drtr/sim/terrain_attitude.hpp"
#include "drtr/sim/world.hpp"

namespace drtr::sim {

/// A velocity command, held until the next one.
struct VehicleCommand {
  double speed = 0;     ///< [m/s] forward (negative reverses)
  double yaw_rate = 0;  ///< [rad/s] about z down: positive turning right
};

enum class YawRateLag {
  kFirstOrder,     ///< tau d omega/dt = w_cmd - omega
  kDiscreteBlend,  ///< omega = blend_previous w_prev + (1 - blend_previous) w_cmd per command
};

struct VehicleModelOptions {
  YawRateLag yaw_rate_lag = YawRateLag::kFirstOrder;
  double yaw_rate_time_constant = 0.25;  ///< [s] kFirstOrder tau (> 0)
  double blend_previous = 0.4;           ///< [-] kDiscreteBlend weight of the previous command
  double speed_time_constant = 0.0;      ///< [s] first-order lag on speed; 0 = immediate
  double slip_gain = 0.0;                ///< [s] v_y = -slip_gain * v * omega [m/s]
  double speed_noise_std = 0.0;          ///< [m/s] white actuation noise per command
  double yaw_rate_noise_std = 0.0;       ///< [rad/s] white actuation noise per command
  double max_speed = 10.0;               ///< [m/s] |executed speed command| limit
  double max_yaw_rate = 1.0;             ///< [rad/s] |executed yaw-rate command| limit
  double internal_step = 0.005;          ///< [s] integration and history step
  std::uint64_t seed = 0;                ///< actuation noise stream
};

class VehicleModel {
 public:
  /// One recorded instant, the end of an internal step.
  struct Record {
    std::int64_t time_us = 0;  ///< [us]
    SE2d T_world_radar;
    double speed = 0;     ///< [m/s] forward, body x
    double lateral = 0;   ///< [m/s] slip, body y
    double yaw_rate = 0;  ///< [rad/s]
    /// The rates at the start of the internal step that ends here, just after the command
    /// change that may start it (speed and, with kDiscreteBlend, yaw rate jump there), so that
    /// interpolation inside the step does not smear the jump over it.
    double speed_begin = 0, lateral_begin = 0, yaw_rate_begin = 0;
  };

  /// At rest at T_world_radar at start_us [us]. Throws Error(kInvalidArgument) for
  /// non-positive time constants, steps or limits.
  VehicleModel(const SE2d& T_world_radar, std::int64_t start_us, const Terrain& terrain = {},
               const VehicleModelOptions& options = {})
      : options_(options), rng_(options.seed), shared_(std::make_shared<Shared>()) {
    ensure(options.yaw_rate_time_constant > 0 && options.speed_time_constant >= 0 &&
               options.internal_step > 0 && options.max_speed > 0 && options.max_yaw_rate > 0 &&
               options.speed_noise_std >= 0 && options.yaw_rate_noise_std >= 0,
           ErrorCode::kInvalidArgument,
           "VehicleModel: time constants, internal_step and limits must be > 0, noise >= 0.");
    shared_->terrain = terrain;
    Record r;
    r.time_us = start_us;
    r.T_world_radar = T_world_radar;
    shared_->records.push_back(r);
  }

  VehicleModel(const VehicleModel&) = delete;
  VehicleModel& operator=(const VehicleModel&) = delete;
  VehicleModel(VehicleModel&&) = default;
  VehicleModel& operator=(VehicleModel&&) = default;

  /// Executes `command` for dt [s] (> 0; the clock advances by round(dt * 1e6) us).
  void step(const VehicleCommand& command, double dt) {
    const std::int64_t dt_us = static_cast<std::int64_t>(std::llround(dt * 1e6));
    ensure(dt_us > 0, ErrorCode::kInvalidArgument, "VehicleModel::step: dt must be >= 1 us.");
    double v_cmd = command.speed, w_cmd = command.yaw_rate;
    if (options_.speed_noise_std > 0) v_cmd += options_.speed_noise_std * rng_.normal();
    if (options_.yaw_rate_noise_std > 0) w_cmd += options_.yaw_rate_noise_std * rng_.normal();
    v_cmd = std::clamp(v_cmd, -options_.max_speed, options_.max_speed);
    w_cmd = std::clamp(w_cmd, -options_.max_yaw_rate, options_.max_yaw_rate);
    const double blended =
        options_.blend_previous * previous_yaw_command_ + (1.0 - options_.blend_previous) * w_cmd;
    previous_yaw_command_ = w_cmd;
    last_command_ = VehicleCommand{v_cmd, w_cmd};

    std::vector<Record>& records = shared_->records;
    const Record start = records.back();
    const std::int64_t step_us = std::max<std::int64_t>(
        1, static_cast<std::int64_t>(std::llround(options_.internal_step * 1e6)));
    const std::int64_t n = (dt_us + step_us - 1) / step_us;
    Record cur = start;
    for (std::int64_t k = 1; k <= n; ++k) {
      // Sub-step ends at exact microseconds, so that the records tile [t0, t0 + dt] exactly.
      const std::int64_t t_next = start.time_us + (dt_us * k) / n;
      const double h = 1e-6 * static_cast<double>(t_next - cur.time_us);
      cur = integrate(cur, v_cmd, w_cmd, blended, h);
      cur.time_us = t_next;
      records.push_back(cur);
    }
  }

  /// [us] the current time (end of the last step).
  std::int64_t time_us() const { return shared_->records.back().time_us; }
  /// [us] the time of the initial state.
  std::int64_t start_us() const { return shared_->records.front().time_us; }
  /// The current state.
  MotionState state() const { return shared_->state_of(shared_->records.back(), time_us()); }
  /// The state at time_us [us], interpolated in the recorded history (see the header comment).
  MotionState state_at(std::int64_t time_us) const { return shared_->state_at(time_us); }
  /// state_at as a MotionFunction. It shares the history with this model (it sees later steps
  /// too, and stays valid when the model is moved or destroyed).
  MotionFunction motion_function() const {
    std::shared_ptr<const Shared> shared = shared_;
    return [shared](std::int64_t t) { return shared->state_at(t); };
  }
  /// The recorded history, one record per internal step.
  const std::vector<Record>& history() const { return shared_->records; }
  /// The last executed command (after noise and limits).
  const VehicleCommand& last_command() const { return last_command_; }
  const VehicleModelOptions& options() const { return options_; }

 private:
  struct Shared {
    Terrain terrain;
    std::vector<Record> records;

    MotionState state_of(const Record& r, std::int64_t time_us) const {
      MotionState s;
      s.time_us = time_us;
      s.T_world_radar = r.T_world_radar;
      s.velocity_radar = Eigen::Vector2d(r.speed, r.lateral);
      s.yaw_rate = r.yaw_rate;
      const TerrainAttitude a = terrain_attitude(terrain, r.T_world_radar.translation(),
                                                 r.T_world_radar.angle());
      s.pitch = a.pitch;
      s.roll = a.roll;
      s.ground_height = a.ground_height;
      return s;
    }

    MotionState state_at(std::int64_t time_us) const {
      if (time_us <= records.front().time_us) return state_of(records.front(), time_us);
      if (time_us >= records.back().time_us) return state_of(records.back(), time_us);
      const auto it = std::upper_bound(
          records.begin(), records.end(), time_us,
          [](std::int64_t t, const Record& r) { return t < r.time_us; });
      const Record& b = *it;
      const Record& a = *(it - 1);
      const double u = static_cast<double>(time_us - a.time_us) /
                       static_cast<double>(b.time_us - a.time_us);
      Record r;
      r.T_world_radar = SE2d::interpolate(a.T_world_radar, b.T_world_radar, u);
      r.speed = b.speed_begin + u * (b.speed - b.speed_begin);
      r.lateral = b.lateral_begin + u * (b.lateral - b.lateral_begin);
      r.yaw_rate = b.yaw_rate_begin + u * (b.yaw_rate - b.yaw_rate_begin);
      return state_of(r, time_us);
    }
  };

  /// Speed, yaw rate (and slip) at time tau [s] into a sub-step that starts from record r.
  void rates(const Record& r, double v_cmd, double w_cmd, double blended, double tau, double* v,
             double* w) const {
    *v = options_.speed_time_constant > 0
             ? v_cmd + (r.speed - v_cmd) * std::exp(-tau / options_.speed_time_constant)
             : v_cmd;
    *w = options_.yaw_rate_lag == YawRateLag::kDiscreteBlend
             ? blended
             : w_cmd + (r.yaw_rate - w_cmd) * std::exp(-tau / options_.yaw_rate_time_constant);
  }

  Record integrate(const Record& r, double v_cmd, double w_cmd, double blended, double h) const {
    // RK4 on (x, y, theta); the rates are known functions of time within the sub-step.
    const double theta0 = r.T_world_radar.angle();
    const auto deriv = [&](double tau, double theta, Eigen::Vector3d* d) {
      double v, w;
      rates(r, v_cmd, w_cmd, blended, tau, &v, &w);
      const double vy = -options_.slip_gain * v * w;
      const double c = std::cos(theta), s = std::sin(theta);
      *d = Eigen::Vector3d(c * v - s * vy, s * v + c * vy, w);
    };
    Eigen::Vector3d k1, k2, k3, k4;
    deriv(0.0, theta0, &k1);
    deriv(0.5 * h, theta0 + 0.5 * h * k1.z(), &k2);
    deriv(0.5 * h, theta0 + 0.5 * h * k2.z(), &k3);
    deriv(h, theta0 + h * k3.z(), &k4);
    const Eigen::Vector3d delta = h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    Record out;
    out.T_world_radar = SE2d(theta0 + delta.z(), r.T_world_radar.translation() + delta.head<2>());
    rates(r, v_cmd, w_cmd, blended, h, &out.speed, &out.yaw_rate);
    out.lateral = -options_.slip_gain * out.speed * out.yaw_rate;
    rates(r, v_cmd, w_cmd, blended, 0.0, &out.speed_begin, &out.yaw_rate_begin);
    out.lateral_begin = -options_.slip_gain * out.speed_begin * out.yaw_rate_begin;
    return out;
  }

  VehicleModelOptions options_;
  Rng rng_;
  std::shared_ptr<Shared> shared_;
  double previous_yaw_command_ = 0;
  VehicleCommand last_command_;
};

}  // namespace drtr::sim
