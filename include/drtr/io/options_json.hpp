// drtr/io/options_json.hpp: every options struct of the pipeline and the simulator as JSON.
//
// The field list of each struct is written once, as for_each_field(visitor, options) below: the
// key (the C++ field name, which carries the unit where the field has one), the value and, for a
// number, the Domain it must lie in. Three visitors use the lists:
//   JsonWriter   options -> a JSON object (nested structs are nested objects, enums their
//                spellings, an unset optional null, an Eigen vector an array);
//   JsonReader   a JSON object -> options, strictly: only the keys given change, and an unknown
//                key, a wrong type, a non-finite number, an unknown enum spelling is refused with
//                Error(kInvalidArgument) naming the key's full path ("odometry.newton.max_iterations");
//   DomainCheck  every value inside its Domain, then the struct's own validation (its validate()
//                or constructor where it has one; the cross-field checks below where it has none),
//                again naming the path.
// Adding an option: add its line to the struct's for_each_field; the round trip, the printed
// configuration and the checks follow (tests/test_config.cpp fails for a field without a line).
// The lists of sim::MissionOptions and sim::FaultOptions are in mission_options_json.hpp: their
// header, sim/mission.hpp, holds the whole closed loop (run_mission), whose instantiation costs
// half a minute of compile time in every translation unit that includes it.
//
// Not keys of their struct, because a run configuration (run_config.hpp) has one section for
// each and every command shares it: RepeatOptions::odometry (the "odometry" section),
// sim::DriveOptions::sensor and the sensor, teach, repeat and mpc of sim::MissionOptions (the
// "sensor", "teach", "repeat" and "control" sections), MissionOptions::world (drtr demo's routes
// choose it). Not keys at all: GyroModelOptions::seed and VehicleModelOptions::seed, which every
// drive and mission replaces by a stream derived from its own seed and run.
//
// Range checks added here, where the struct itself has none (documented at the field):
// NearestVertexQuery (>= 0), the world generator's and the radar model's single-field ranges
// (the generator and the simulator check them again, with their cross-field rules),
// VehicleModelOptions and the mission's fault options (mission_options_json.hpp).
#pragma once

#include <nlohmann/json.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "drtr/control/mpc_tracker.hpp"
#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/localization/repeat_localizer.hpp"
#include "drtr/map/similarity.hpp"
#include "drtr/map/teach_map_builder.hpp"
#include "drtr/odometry/direct_radar_odometry.hpp"
#include "drtr/sim/drive.hpp"
#include "drtr/sim/vehicle_model.hpp"

namespace drtr {

// ------------------------------------------------------------------------------------------------
// Domains of numeric options

/// The values a numeric option may take: an interval (each end open or closed), optionally only
/// odd integers, only +1 / -1, or one of a few values; optionally one special value outside the
/// interval (0: "the route's own"), and JSON null for +infinity ("none"). Always finite otherwise.
struct Domain {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;
  bool hi_open = false;
  bool odd_only = false;
  bool sign_only = false;
  std::vector<double> one_of;
  std::optional<double> special;  ///< also allowed, outside [lo, hi]
  const char* special_means = "";
  bool null_is_infinity = false;  ///< +infinity allowed, written and read as null
  const char* infinity_means = "";

  Domain odd() const {
    Domain d = *this;
    d.odd_only = true;
    return d;
  }
  Domain or_value(double v, const char* means) const {
    Domain d = *this;
    d.special = v;
    d.special_means = means;
    return d;
  }
  Domain or_infinity(const char* means) const {
    Domain d = *this;
    d.null_is_infinity = true;
    d.infinity_means = means;
    return d;
  }

  bool contains(double x) const {
    if (null_is_infinity && x == std::numeric_limits<double>::infinity()) return true;
    if (!std::isfinite(x)) return false;
    if (special && x == *special) return true;
    if (sign_only) return x == 1.0 || x == -1.0;
    if (!one_of.empty()) return std::find(one_of.begin(), one_of.end(), x) != one_of.end();
    if (lo_open ? !(x > lo) : !(x >= lo)) return false;
    if (hi_open ? !(x < hi) : !(x <= hi)) return false;
    return !odd_only || (std::fmod(std::abs(x), 2.0) == 1.0);
  }

  /// "in (0, 1]", "> 0", "+1 or -1", ... as in "must be in (0, 1]".
  std::string describe() const {
    std::string text;
    if (sign_only) {
      text = "+1 or -1";
    } else if (!one_of.empty()) {
      for (std::size_t i = 0; i < one_of.size(); ++i)
        text += (i == 0 ? "" : i + 1 == one_of.size() ? " or " : ", ") + number_text(one_of[i]);
    } else {
      const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
      if (has_lo && has_hi)
        text = std::string("in ") + (lo_open ? "(" : "[") + number_text(lo) + ", " + number_text(hi) +
               (hi_open ? ")" : "]");
      else if (has_lo)
        text = (lo_open ? "> " : ">= ") + number_text(lo);
      else if (has_hi)
        text = (hi_open ? "< " : "<= ") + number_text(hi);
      else
        text = "a finite number";
      if (odd_only) text = "odd and " + text;
    }
    if (special) text += ", or " + number_text(*special) + " (" + special_means + ")";
    if (null_is_infinity) text += std::string(", or null (") + infinity_means + ")";
    return text;
  }

  /// Shortest text that reads back to x (the JSON form).
  static std::string number_text(double x) {
    if (!std::isfinite(x)) return std::isnan(x) ? "nan" : (x > 0 ? "inf" : "-inf");
    if (x == std::floor(x) && std::abs(x) < 1e15) return std::to_string(static_cast<long long>(x));
    return nlohmann::json(x).dump();
  }
};

inline Domain finite() { return Domain{}; }
inline Domain at_least(double v) {
  Domain d;
  d.lo = v;
  return d;
}
inline Domain above(double v) {
  Domain d = at_least(v);
  d.lo_open = true;
  return d;
}
inline Domain below(double v) {
  Domain d;
  d.hi = v;
  d.hi_open = true;
  return d;
}
inline Domain at_most(double v) {
  Domain d;
  d.hi = v;
  return d;
}
inline Domain positive() { return above(0); }
inline Domain non_negative() { return at_least(0); }
/// [lo, hi], (lo, hi], [lo, hi) or (lo, hi).
inline Domain interval(double lo, double hi, bool lo_open = false, bool hi_open = false) {
  Domain d;
  d.lo = lo;
  d.hi = hi;
  d.lo_open = lo_open;
  d.hi_open = hi_open;
  return d;
}
inline Domain sign() {
  Domain d;
  d.sign_only = true;
  return d;
}
inline Domain one_of(std::vector<double> values) {
  Domain d;
  d.one_of = std::move(values);
  return d;
}

// ------------------------------------------------------------------------------------------------
// Enum spellings: the command line's where it has one

template <typename E>
struct EnumName {
  E value;
  const char* name;
};

inline const std::array<EnumName<OdometrySolverKind>, 3>& enum_names(OdometrySolverKind) {
  static const std::array<EnumName<OdometrySolverKind>, 3> names = {
      {{OdometrySolverKind::kAuto, "auto"},
       {OdometrySolverKind::kNewton, "newton"},
       {OdometrySolverKind::kGradientAscent, "reference"}}};
  return names;
}
inline const std::array<EnumName<SubmapPolicyKind>, 3>& enum_names(SubmapPolicyKind) {
  static const std::array<EnumName<SubmapPolicyKind>, 3> names = {
      {{SubmapPolicyKind::kSimilarity, "similarity"},
       {SubmapPolicyKind::kDistance, "distance"},
       {SubmapPolicyKind::kGlobal, "global"}}};
  return names;
}
inline const std::array<EnumName<sim::WorldKind>, 3>& enum_names(sim::WorldKind) {
  static const std::array<EnumName<sim::WorldKind>, 3> names = {{{sim::WorldKind::kStructured, "structured"},
                                                                 {sim::WorldKind::kCorridor, "corridor"},
                                                                 {sim::WorldKind::kOffroad, "offroad"}}};
  return names;
}
inline const std::array<EnumName<AzimuthFlag>, 2>& enum_names(AzimuthFlag) {
  static const std::array<EnumName<AzimuthFlag>, 2> names = {
      {{AzimuthFlag::kValid, "valid"}, {AzimuthFlag::kChirp, "chirp"}}};
  return names;
}
inline const std::array<EnumName<ScanNaming>, 2>& enum_names(ScanNaming) {
  static const std::array<EnumName<ScanNaming>, 2> names = {
      {{ScanNaming::kMidScan, "mid-scan"}, {ScanNaming::kFirstAzimuth, "first-azimuth"}}};
  return names;
}
inline const std::array<EnumName<sim::YawRateLag>, 2>& enum_names(sim::YawRateLag) {
  static const std::array<EnumName<sim::YawRateLag>, 2> names = {
      {{sim::YawRateLag::kFirstOrder, "first-order"}, {sim::YawRateLag::kDiscreteBlend, "discrete-blend"}}};
  return names;
}

/// The spelling of `value` ("?" for a value outside the enum).
template <typename E>
const char* enum_name(E value) {
  for (const auto& n : enum_names(E{}))
    if (n.value == value) return n.name;
  return "?";
}

/// "auto, newton, reference".
template <typename E>
std::string enum_spellings() {
  std::string text;
  for (const auto& n : enum_names(E{})) text += (text.empty() ? "" : ", ") + std::string(n.name);
  return text;
}

/// The value spelled `name`; throws Error(kInvalidArgument) naming `what` and the valid spellings.
template <typename E>
E enum_from_name(const std::string& name, const std::string& what) {
  for (const auto& n : enum_names(E{}))
    if (name == n.name) return n.value;
  throw Error(ErrorCode::kInvalidArgument,
              what + ": unknown value '" + name + "'; valid: " + enum_spellings<E>());
}

// ------------------------------------------------------------------------------------------------
// The field lists. Visitor calls: field(key, number, Domain) for arithmetic values, optionals,
// Eigen vectors and std::vector<double>; field(key, value) for bools and enums; pose(key, SE2d)
// ({"x_m", "y_m", "theta_deg"}); sensor_model(key, SensorParameters) for the model name;
// nested(key, struct).

// --- sensor

template <typename V>
void for_each_field(V& v, SensorParameters& o) {
  v.sensor_model("name", o);  // the model (RAS6, RAS3, CIR204-H, CTS350-X): the base of the rest
  v.field("range_resolution", o.range_resolution, positive());
  v.field("bins", o.bins, interval(1, 65535));
  v.field("encoder_size", o.encoder_size, interval(1, 65536));
  v.field("azimuths", o.azimuths, interval(2, 65535));
  v.field("rotation_hz", o.rotation_hz, positive());
  v.field("alternating_chirp", o.alternating_chirp);
  v.field("range_offset", o.range_offset, finite());
  v.field("azimuth_flag", o.azimuth_flag);
  v.field("azimuth_metadata", o.azimuth_metadata);
  // configuration: which dataset's set-up the parameters are (a label, set with the model or by
  // the layout read; the numbers here are what counts)
  v.field("min_range", o.min_range, non_negative());
  v.field("max_range", o.max_range, positive());
  v.field("fft_bits", o.fft_bits, one_of({8, 16}));
  v.field("doppler_kappa", o.doppler_kappa, non_negative());
}

// --- odometry

template <typename V>
void for_each_field(V& v, GradientAscentOptions& o) {
  v.field("initial_step", o.initial_step, positive());
  v.field("min_step", o.min_step, positive());
  v.field("step_tolerance", o.step_tolerance, non_negative());
  v.field("relative_tolerance", o.relative_tolerance, non_negative());
  v.field("max_iterations", o.max_iterations, at_least(1));
}

template <typename V>
void for_each_field(V& v, NewtonOptions& o) {
  v.field("step_tolerance", o.step_tolerance, non_negative());
  v.field("relative_tolerance", o.relative_tolerance, non_negative());
  v.field("max_iterations", o.max_iterations, at_least(1));
  v.field("max_backtracks", o.max_backtracks, non_negative());
  v.field("noise_tolerance", o.noise_tolerance, non_negative());
  v.field("max_step", o.max_step, positive());  // [m/s, m/s, rad/s]
}

template <typename V>
void for_each_field(V& v, DopplerTermOptions& o) {
  v.field("length_scale_azimuths", o.length_scale_azimuths, positive());
  v.field("length_scale_bins", o.length_scale_bins, positive());
  v.field("noise", o.noise, positive());
  v.field("window_azimuths", o.window_azimuths, interval(1, 15));
  v.field("window_bins", o.window_bins, interval(0, 64));
  v.field("sum_min_range_m", o.sum_min_range_m, finite());  // < 0: the scan's window; the
  v.field("sum_max_range_m", o.sum_max_range_m, finite());  // odometry sets both ((D8))
}

template <typename V>
void for_each_field(V& v, DopplerVelocityOptions& o) {
  v.field("max_speed_mps", o.max_speed_mps, positive());
  v.field("coarse_step_mps", o.coarse_step_mps, positive());
  v.field("fine_step_mps", o.fine_step_mps, positive());
  v.field("candidates", o.candidates, at_least(1));
  v.field("tolerance_mps", o.tolerance_mps, positive());
  v.field("max_iterations", o.max_iterations, at_least(1));
  v.field("min_rows", o.min_rows, at_least(2));
  v.field("min_direction_spread", o.min_direction_spread, non_negative());
}

template <typename V>
void for_each_field(V& v, DirectRadarOdometryOptions& o) {
  // Negative range bounds and a map resolution or radius <= 0 stand for the sensor's
  // (resolve_sensor_defaults); a run configuration resolves them.
  v.field("min_range_m", o.min_range_m, finite());
  v.field("max_range_m", o.max_range_m, finite());
  v.field("threshold_std", o.threshold_std, finite());
  v.field("blur_taps", o.blur_taps, at_least(1).odd());
  v.field("blur_sigma_bins", o.blur_sigma_bins, positive());
  v.field("map_resolution_m", o.map_resolution_m, finite());
  v.field("map_radius_m", o.map_radius_m, finite());
  v.field("beta_ema", o.beta_ema, interval(0, 1, true, false));
  v.field("map_recentre_distance_m", o.map_recentre_distance_m, non_negative());
  v.field("map_fill_unseen", o.map_fill_unseen);
  v.field("mask_uncovered", o.mask_uncovered);
  v.field("use_doppler", o.use_doppler);
  v.field("doppler_beta", o.doppler_beta, non_negative());  // null: the sensor's doppler_kappa
  v.field("up_chirp_sign", o.up_chirp_sign, sign());
  v.field("constant_chirp_sign", o.constant_chirp_sign, sign());
  v.field("doppler_weight", o.doppler_weight, non_negative());
  v.field("doppler_window_margin_m", o.doppler_window_margin_m, non_negative());
  v.field("information_balance_ratio", o.information_balance_ratio, non_negative());
  v.field("information_balance_power", o.information_balance_power, positive());
  v.field("doppler_hessian_step_mps", o.doppler_hessian_step_mps, positive());
  v.nested("doppler_term", o.doppler_term);
  v.nested("doppler_velocity", o.doppler_velocity);
  v.field("use_gyro", o.use_gyro);
  v.field("max_gyro_gap_us", o.max_gyro_gap_us, positive());
  v.field("stationary_speed_mps", o.stationary_speed_mps, positive());
  v.field("bias_min_run", o.bias_min_run, at_least(1));
  v.field("bias_guard_scans", o.bias_guard_scans, non_negative());
  v.field("bias_init_duration_s", o.bias_init_duration_s, positive());
  v.field("bias_ema_alpha", o.bias_ema_alpha, interval(0, 1, true, false));
  v.field("initial_gyro_bias", o.initial_gyro_bias, finite());
  v.field("zero_velocity_update", o.zero_velocity_update);
  v.field("zero_velocity_max_yaw_rate", o.zero_velocity_max_yaw_rate, non_negative());
  v.field("solver", o.solver);
  v.nested("gradient_ascent", o.gradient_ascent);
  v.nested("newton", o.newton);
  v.field("min_init_speed_mps", o.min_init_speed_mps, non_negative());
  v.field("acceleration_compensation", o.acceleration_compensation);
  v.field("prediction_smoothing", o.prediction_smoothing);
  v.field("yaw_acceleration_noise", o.yaw_acceleration_noise, non_negative());
  v.field("constant_twist", o.constant_twist);
  v.field("max_acceleration_mps2", o.max_acceleration_mps2, positive());
  v.field("degraded_power", o.degraded_power, non_negative());
  v.field("min_pixels", o.min_pixels, non_negative());
  v.field("reversal_speed_mps", o.reversal_speed_mps, non_negative());
  v.field("max_time_gap_factor", o.max_time_gap_factor, above(1));
  v.field("gyro_bias_sigma", o.gyro_bias_sigma, positive());
  v.field("gyro_bias_walk", o.gyro_bias_walk, non_negative());
  v.field("gyro_bias_drift_sigma", o.gyro_bias_drift_sigma, non_negative());
  v.field("gyro_bias_drift_walk", o.gyro_bias_drift_walk, non_negative());
  v.field("gyro_bias_while_moving", o.gyro_bias_while_moving);
  v.field("bias_check_min_interval_s", o.bias_check_min_interval_s, positive());
  v.field("bias_check_max_interval_s", o.bias_check_max_interval_s, positive());
  v.field("bias_check_max_distance_m", o.bias_check_max_distance_m, positive());
  v.field("bias_check_heading_target_rad", o.bias_check_heading_target_rad, positive());
  v.field("bias_check_heading_sigma_rad", o.bias_check_heading_sigma_rad, positive());
  v.field("motion_recovery", o.motion_recovery);
  v.nested("motion_search", o.motion_search);
  v.nested("pair_alignment", o.pair_alignment);
  v.field("search_max_speed_mps", o.search_max_speed_mps, positive());
  v.field("search_max_lateral_mps", o.search_max_lateral_mps, non_negative());
  v.field("search_max_yaw_rate", o.search_max_yaw_rate, non_negative());
  v.field("search_max_gyro_bias", o.search_max_gyro_bias, non_negative());
  v.field("search_max_acceleration_mps2", o.search_max_acceleration_mps2, non_negative());
  v.field("search_max_yaw_acceleration", o.search_max_yaw_acceleration, non_negative());
  v.field("recovery_tolerance_mps", o.recovery_tolerance_mps, positive());
  v.field("recovery_settling_frames", o.recovery_settling_frames, non_negative());
  v.field("pair_prediction", o.pair_prediction);
  v.field("pair_prediction_weight", o.pair_prediction_weight, at_most(1));  // < 0: the sensor's
  v.field("pair_prediction_rotation_weight", o.pair_prediction_rotation_weight, interval(0, 1));
  v.nested("pair_prediction_alignment", o.pair_prediction_alignment);
  v.nested("recovery_settling_alignment", o.recovery_settling_alignment);
}

template <typename V>
void for_each_field(V& v, MotionSearchOptions& o) {
  v.field("resolution_m", o.resolution_m, positive());
  v.field("max_range_m", o.max_range_m, positive());
  v.field("max_points", o.max_points, at_least(10));
  v.field("blur_cells", o.blur_cells, non_negative());
  v.field("angle_step_rad", o.angle_step_rad, non_negative());  // 0: from the resolution and range
  v.field("levels", o.levels, interval(1, 12));
  v.field("distinct_m", o.distinct_m, positive());
  v.field("distinct_rad", o.distinct_rad, positive());
}

template <typename V>
void for_each_field(V& v, ScanPairAlignmentOptions& o) {
  v.field("max_pixels", o.max_pixels, at_least(50));
  v.field("pool_bins", o.pool_bins, at_least(1));
  v.field("max_iterations", o.max_iterations, at_least(1));
  v.field("step_tolerance", o.step_tolerance, positive());
  v.field("fixed_point_iterations", o.fixed_point_iterations, at_least(1));
  v.field("min_value", o.min_value, interval(0, 1));
}

// --- teach

template <typename V>
void for_each_field(V& v, SimilarityPolicy::Options& o) {
  v.field("tau", o.tau, interval(0, 1, true, false));
  v.field("max_spacing_m", o.max_spacing_m, positive().or_infinity("none: the score alone"));
}

template <typename V>
void for_each_field(V& v, DistancePolicy::Options& o) {
  v.field("spacing_m", o.spacing_m, positive());
  v.field("angle_deg", o.angle_deg, positive());
}

template <typename V>
void for_each_field(V& v, VoxelSubmapOptions& o) {
  v.field("voxel_m", o.voxel_m, positive());
  v.field("radius_m", o.radius_m, positive());
  v.field("samples_per_side", o.samples_per_side, at_least(1));
  v.field("min_intensity", o.min_intensity, finite());
}

/// similarity_score()'s options. Not part of a run configuration: TeachMapBuilder scores patches
/// it reduces itself (TeachOptions::similarity_resolution_m), not through these.
template <typename V>
void for_each_field(V& v, SimilarityOptions& o) {
  v.field("half_resolution", o.half_resolution);
}

template <typename V>
void for_each_field(V& v, OdometryNoise& o) {
  v.field("translation_std_per_sqrt_m", o.translation_std_per_sqrt_m, non_negative());
  v.field("heading_std_per_sqrt_m", o.heading_std_per_sqrt_m, non_negative());
  v.field("min_distance_m", o.min_distance_m, non_negative());
}

template <typename V>
void for_each_field(V& v, TeachOptions& o) {
  v.field("policy", o.policy);
  v.nested("similarity", o.similarity);
  v.nested("distance", o.distance);
  v.nested("voxel", o.voxel);
  v.field("similarity_radius_m", o.similarity_radius_m, positive());
  v.field("similarity_resolution_m", o.similarity_resolution_m, positive());
  v.nested("odometry_noise", o.odometry_noise);
  v.field("global_spacing_m", o.global_spacing_m, positive());
}

// --- repeat

template <typename V>
void for_each_field(V& v, LiveImageOptions& o) {
  v.field("pixel_m", o.pixel_m, positive());
  v.field("radius_m", o.radius_m, positive());
  v.field("blur_sigma_m", o.blur_sigma_m, non_negative());
  v.field("occlusion_gating", o.occlusion_gating);
  v.field("occlusion_sectors", o.occlusion_sectors, at_least(8));
  v.field("occlusion_threshold", o.occlusion_threshold, finite());
  v.field("occlusion_margin_m", o.occlusion_margin_m, non_negative());
  v.field("occlusion_dark", o.occlusion_dark, finite());
  v.field("min_range_m", o.min_range_m, non_negative());
}

template <typename V>
void for_each_field(V& v, LocalizationProblemOptions& o) {
  v.field("sigma_m", o.sigma_m, positive());
  v.field("k_r", o.k_r, non_negative());
  v.field("max_range_m", o.max_range_m, positive());
  v.field("footprint_samples", o.footprint_samples, interval(1, 4));
}

template <typename V>
void for_each_field(V& v, DirectLocalizerOptions& o) {
  v.nested("problem", o.problem);
  v.field("max_iterations", o.max_iterations, at_least(1));
  v.field("step_tolerance", o.step_tolerance, positive());
  v.field("min_voxels", o.min_voxels, at_least(3));
  v.field("min_information_ratio", o.min_information_ratio, non_negative());
  v.field("min_correlation", o.min_correlation, at_most(1));
  v.field("regate_distance_m", o.regate_distance_m, non_negative());
}

template <typename V>
void for_each_field(V& v, NearestVertexQuery& o) {
  v.field("window_m", o.window_m, non_negative());                  // range check added here
  v.field("heading_weight_m", o.heading_weight_m, non_negative());  // range check added here
}

template <typename V>
void for_each_field(V& v, RepeatOptions& o) {
  // odometry: the run configuration's "odometry" section
  v.nested("live_image", o.live_image);
  v.nested("localizer", o.localizer);
  v.nested("vertex_query", o.vertex_query);
  v.field("initial_vertex", o.initial_vertex, non_negative());
  v.field("off_path_m", o.off_path_m, positive());
  v.field("max_jump_m", o.max_jump_m, positive());
  v.field("max_jump_deg", o.max_jump_deg, positive());
  v.field("jump_growth", o.jump_growth, non_negative());
  v.field("jump_growth_deg", o.jump_growth_deg, non_negative());
  v.field("reacquire_frames", o.reacquire_frames, non_negative());
  v.nested("dead_reckoning_noise", o.dead_reckoning_noise);
  v.field("acquisition_headings_deg", o.acquisition_headings_deg, finite());
}

// --- control

template <typename V>
void for_each_field(V& v, MpcOptions& o) {
  v.field("horizon", o.horizon, interval(1, 1000));
  v.field("step_s", o.step_s, positive());
  v.field("position_weight", o.position_weight, non_negative());
  v.field("heading_weight", o.heading_weight, non_negative());
  v.field("input_weight", o.input_weight, non_negative());
  v.field("input_change_weight", o.input_change_weight, non_negative());
  v.field("max_speed", o.max_speed, positive());
  v.field("max_yaw_rate", o.max_yaw_rate, positive());
  v.field("target_speed", o.target_speed, finite());
  v.field("min_scheduled_speed", o.min_scheduled_speed, non_negative());
  v.field("curvature_gain", o.curvature_gain, non_negative());
  v.field("blend_previous", o.blend_previous, interval(0, 1, false, true));
  v.field("max_iterations", o.max_iterations, at_least(1));
  v.field("step_tolerance", o.step_tolerance, positive());
}

// --- simulator (range checks added here; the generator and the simulator check them again)

template <typename V>
void for_each_field(V& v, sim::PathOptions& o) {
  v.field("turn_radius", o.turn_radius, positive());
  v.field("transition_length", o.transition_length, non_negative());
  v.field("sample_spacing", o.sample_spacing, positive());
}

template <typename V>
void for_each_field(V& v, sim::WorldOptions& o) {
  v.field("route_length", o.route_length, interval(100, 20000));
  v.field("density", o.density, interval(0, 20, true, false));
  v.field("clearance", o.clearance, non_negative());
  v.nested("path", o.path);
  v.field("block_pitch", o.block_pitch, positive());
  v.field("street_width", o.street_width, positive());
  v.field("sidewalk_width", o.sidewalk_width, positive());
  v.field("corridor_width", o.corridor_width, finite());  // <= 0: drawn in [8, 12] m
  v.field("corridor_approach_length", o.corridor_approach_length, at_least(30));
  v.field("terrain_scale", o.terrain_scale, non_negative());
}

template <typename V>
void for_each_field(V& v, sim::RouteVariant& o) {
  v.field("lateral_offset_m", o.lateral_offset_m, finite());
  v.field("oscillation_amplitude_m", o.oscillation_amplitude_m, finite());
  v.field("oscillation_period_m", o.oscillation_period_m, positive());
}

template <typename V>
void for_each_field(V& v, sim::SpeedProfileOptions& o) {
  v.field("stationary_start", o.stationary_start, non_negative());
  v.field("stationary_end", o.stationary_end, non_negative());
  v.field("max_speed", o.max_speed, positive());
  v.field("max_accel", o.max_accel, positive());
  v.field("max_decel", o.max_decel, positive());
  v.field("max_lateral_accel", o.max_lateral_accel, positive());
  v.field("min_speed", o.min_speed, positive());
  v.field("initial_speed", o.initial_speed, non_negative());  // > 0: the drive starts moving
}

template <typename V>
void for_each_field(V& v, sim::RadarModelOptions& o) {
  v.field("beam_width_deg", o.beam_width_deg, interval(0, 90, true, true));
  v.field("sub_rays", o.sub_rays, interval(1, 101).odd());
  v.field("beam_extent_sigmas", o.beam_extent_sigmas, positive());
  v.field("elevation_beam_width_deg", o.elevation_beam_width_deg, interval(0, 90, true, true));
  v.field("range_psf_sigma_bins", o.range_psf_sigma_bins, interval(0.25, 100));
  v.field("reference_range", o.reference_range, positive());
  v.field("target_power_db", o.target_power_db, finite());
  v.field("range_loss_exponent", o.range_loss_exponent, finite());
  v.field("atmospheric_loss_db_per_km", o.atmospheric_loss_db_per_km, non_negative());
  v.field("near_range_limit", o.near_range_limit, positive());
  v.field("wall_incidence_exponent", o.wall_incidence_exponent, non_negative());
  v.field("specular_lobe_deg", o.specular_lobe_deg, positive());
  v.field("specular_diffuse_fraction", o.specular_diffuse_fraction, non_negative());
  v.field("wall_transmission", o.wall_transmission, interval(0, 1));
  v.field("wall_texture_db", o.wall_texture_db, non_negative());
  v.field("wall_texture_m", o.wall_texture_m, positive());
  v.field("noise_floor_db", o.noise_floor_db, finite());
  v.field("noise_floor_knee_m", o.noise_floor_knee_m, positive());
  v.field("noise_floor_exponent", o.noise_floor_exponent, finite());
  v.field("noise_floor_texture_db", o.noise_floor_texture_db, non_negative());
  v.field("noise_floor_texture_m", o.noise_floor_texture_m, positive());
  v.field("noise_floor_shadowing", o.noise_floor_shadowing, interval(0, 1));
  v.field("thermal_noise_db", o.thermal_noise_db, finite());
  v.field("glint_density", o.glint_density, non_negative());
  v.field("glint_route_clearance_m", o.glint_route_clearance_m, non_negative());
  v.field("glint_rcs_db", o.glint_rcs_db, finite());
  v.field("glint_rcs_spread_db", o.glint_rcs_spread_db, non_negative());
  v.field("speckle", o.speckle);
  v.field("gain_jitter_db", o.gain_jitter_db, non_negative());
  v.field("down_chirp_gain_db", o.down_chirp_gain_db, finite());
  v.field("phase_noise_db", o.phase_noise_db, finite());
  v.field("phase_noise_range_exponent", o.phase_noise_range_exponent, finite());
  v.field("streak_probability", o.streak_probability, interval(0, 1));
  v.field("streak_max_azimuths", o.streak_max_azimuths, at_least(1));
  v.field("streak_mean_db", o.streak_mean_db, finite());
  v.field("range_ripple_db", o.range_ripple_db, non_negative());
  v.field("range_ripple_bins", o.range_ripple_bins, positive());
  v.field("leakage_db", o.leakage_db, finite());
  v.field("leakage_peak_m", o.leakage_peak_m, finite());
  v.field("leakage_decay_m", o.leakage_decay_m, positive());
  v.field("leakage_up_chirp_db", o.leakage_up_chirp_db, finite());
  v.field("range_sidelobe_db", o.range_sidelobe_db, finite());
  v.field("range_sidelobe_bins", o.range_sidelobe_bins, positive());
  v.field("saturation_db", o.saturation_db, finite());
  v.field("azimuth_sidelobe_db", o.azimuth_sidelobe_db, finite());
  v.field("azimuth_sidelobe_decay", o.azimuth_sidelobe_decay, interval(0, 1, false, true));
  v.field("output_bits", o.output_bits, one_of({0, 8, 16}));  // 0: the sensor's fft_bits
  v.field("output_units_per_db", o.output_units_per_db, positive());
  v.field("doppler", o.doppler);
  v.field("up_chirp_sign", o.up_chirp_sign, sign());
  v.field("constant_chirp_sign", o.constant_chirp_sign, sign());
  v.field("multipath", o.multipath);
  v.field("multipath_gain", o.multipath_gain, non_negative());
  v.field("ground_strike", o.ground_strike);
  v.field("mount_height", o.mount_height, positive());
  v.field("ground_gamma_db", o.ground_gamma_db, finite());
  v.field("ground_grazing_exponent", o.ground_grazing_exponent, finite());
  v.field("azimuth_time_jitter_us", o.azimuth_time_jitter_us, non_negative());
  v.field("max_range", o.max_range, non_negative());  // 0: the range of the sensor's last bin
  v.field("naming", o.naming);  // null: the sensor's convention (simulated_scan_naming)
}

template <typename V>
void for_each_field(V& v, sim::GyroModelOptions& o) {
  v.field("rate_hz", o.rate_hz, positive());
  v.field("bias", o.bias, finite());
  v.field("bias_drift", o.bias_drift, finite());  // [rad/s^2]
  v.field("noise_density", o.noise_density, non_negative());
  // seed: every drive derives it from its seed and run
}

template <typename V>
void for_each_field(V& v, sim::DriveOptions& o) {
  v.field("world", o.world);
  v.field("seed", o.seed, non_negative());
  v.field("run", o.run, non_negative());
  // sensor: the run configuration's "sensor" section
  v.field("duration_s", o.duration_s, finite());  // <= 0: the whole route
  v.field("start_us", o.start_us, finite());
  v.nested("variant", o.variant);
  v.nested("speed", o.speed);
  v.nested("world_options", o.world_options);
  v.nested("radar", o.radar);
  v.nested("gyro", o.gyro);
}

template <typename V>
void for_each_field(V& v, sim::VehicleModelOptions& o) {
  v.field("yaw_rate_lag", o.yaw_rate_lag);
  v.field("yaw_rate_time_constant", o.yaw_rate_time_constant, positive());
  v.field("blend_previous", o.blend_previous, interval(0, 1, false, true));
  v.field("speed_time_constant", o.speed_time_constant, non_negative());
  v.field("slip_gain", o.slip_gain, finite());
  v.field("speed_noise_std", o.speed_noise_std, non_negative());
  v.field("yaw_rate_noise_std", o.yaw_rate_noise_std, non_negative());
  v.field("max_speed", o.max_speed, positive());
  v.field("max_yaw_rate", o.max_yaw_rate, positive());
  v.field("internal_step", o.internal_step, positive());
  // seed: every mission derives it from its seed
}

// ------------------------------------------------------------------------------------------------
// Cross-field checks: the struct's own validation where it has one, the rules below where not.
// DomainCheck calls them after the fields and prefixes the struct's path to the message.

/// Structs without cross-field rules. The overloads below are found by ordinary lookup from the
/// visitors; one declared after them must be in its struct's namespace (found by ADL), as
/// sim::check_options(const sim::MissionOptions&) is.
template <typename Options>
void check_options(const Options&) {}

inline void check_options(const GradientAscentOptions& o) { o.validate(); }
inline void check_options(const NewtonOptions& o) { o.validate(); }
inline void check_options(const MotionSearchOptions& o) { o.validate(); }
inline void check_options(const ScanPairAlignmentOptions& o) { o.validate(); }
inline void check_options(const DopplerVelocityOptions& o) {
  ensure(o.fine_step_mps <= o.coarse_step_mps, ErrorCode::kInvalidArgument,
         "fine_step_mps (" + Domain::number_text(o.fine_step_mps) + ") must not exceed coarse_step_mps (" +
             Domain::number_text(o.coarse_step_mps) + ")");
}
/// The rules of the pipeline's constructor and of its parts (preprocess_scan, SmoothedScan), for
/// the values already resolved (sensor defaults are checked once a run configuration resolves them).
inline void check_options(const DirectRadarOdometryOptions& o) {
  if (o.min_range_m >= 0 && o.max_range_m >= 0)
    ensure(o.min_range_m < o.max_range_m, ErrorCode::kInvalidArgument,
           "min_range_m (" + Domain::number_text(o.min_range_m) + ") must be below max_range_m (" +
               Domain::number_text(o.max_range_m) + ")");
  if (o.map_resolution_m > 0 && o.map_radius_m > 0) {
    ensure(o.map_radius_m / o.map_resolution_m <= 10000, ErrorCode::kInvalidArgument,
           "map_radius_m / map_resolution_m must be at most 10000 pixels (got " +
               Domain::number_text(o.map_radius_m / o.map_resolution_m) + ")");
    ensure(o.map_recentre_distance_m < o.map_radius_m, ErrorCode::kInvalidArgument,
           "map_recentre_distance_m (" + Domain::number_text(o.map_recentre_distance_m) +
               ") must be below map_radius_m (" + Domain::number_text(o.map_radius_m) + ")");
  }
}
inline void check_options(const SimilarityPolicy::Options& o) { (void)SimilarityPolicy(o); }
inline void check_options(const DistancePolicy::Options& o) { (void)DistancePolicy(o); }
inline void check_options(const VoxelSubmapOptions& o) {
  ensure(o.radius_m >= o.voxel_m, ErrorCode::kInvalidArgument,
         "radius_m (" + Domain::number_text(o.radius_m) + ") must not be below voxel_m (" +
             Domain::number_text(o.voxel_m) + ")");
  o.validate();
}
inline void check_options(const OdometryNoise& o) { o.validate(); }
inline void check_options(const LiveImageOptions& o) {
  ensure(o.radius_m > o.pixel_m, ErrorCode::kInvalidArgument,
         "radius_m (" + Domain::number_text(o.radius_m) + ") must exceed pixel_m (" +
             Domain::number_text(o.pixel_m) + ")");
  o.validate();
}
inline void check_options(const LocalizationProblemOptions& o) { o.validate(); }
inline void check_options(const DirectLocalizerOptions& o) { o.validate(); }
inline void check_options(const RepeatOptions& o) { o.validate(); }
inline void check_options(const MpcOptions& o) { o.validate(); }
inline void check_options(const SensorParameters& o) {
  ensure(o.min_range < o.max_range, ErrorCode::kInvalidArgument,
         "min_range (" + Domain::number_text(o.min_range) + ") must be below max_range (" +
             Domain::number_text(o.max_range) + ")");
}

// ------------------------------------------------------------------------------------------------
// Visitors

namespace detail {

template <typename T>
struct IsOptional : std::false_type {};
template <typename T>
struct IsOptional<std::optional<T>> : std::true_type {};
template <typename T>
struct IsVector : std::false_type {};
template <typename T>
struct IsVector<std::vector<T>> : std::true_type {};
template <typename T>
struct IsFixedVector : std::false_type {};
template <int N>
struct IsFixedVector<Eigen::Matrix<double, N, 1>> : std::true_type {};

/// "a string (\"0.9\")", "a number (2.5)", ... for "expected X, got Y".
inline std::string describe_json(const nlohmann::json& j) {
  switch (j.type()) {
    case nlohmann::json::value_t::null: return "null";
    case nlohmann::json::value_t::boolean: return "a boolean (" + j.dump() + ")";
    case nlohmann::json::value_t::string: return "a string (" + j.dump() + ")";
    case nlohmann::json::value_t::array: return "an array";
    case nlohmann::json::value_t::object: return "an object";
    case nlohmann::json::value_t::number_integer:
    case nlohmann::json::value_t::number_unsigned:
    case nlohmann::json::value_t::number_float: return "a number (" + j.dump() + ")";
    default: return "a value";
  }
}

/// Levenshtein distance, for "did you mean".
inline std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

inline Error key_error(const std::string& where, const std::string& problem) {
  return Error(ErrorCode::kInvalidArgument, where + ": " + problem);
}

}  // namespace detail

/// Options -> JSON (Json: nlohmann::json, or nlohmann::ordered_json to keep the fields' order).
template <typename Json>
class JsonWriter {
 public:
  Json out = Json::object();

  template <typename T>
  void field(const char* key, const T& value, const Domain& domain) {
    if constexpr (detail::IsOptional<T>::value) {
      out[key] = value ? Json(*value) : Json(nullptr);
    } else if constexpr (detail::IsFixedVector<T>::value || detail::IsVector<T>::value) {
      Json array = Json::array();
      for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(value.size()); ++i)
        array.push_back(value[static_cast<std::size_t>(i)]);
      out[key] = array;
    } else if constexpr (std::is_floating_point_v<T>) {
      out[key] = domain.null_is_infinity && std::isinf(value) && value > 0 ? Json(nullptr) : Json(value);
    } else {
      out[key] = value;
    }
  }
  template <typename T>
  void field(const char* key, const T& value) {
    if constexpr (detail::IsOptional<T>::value)
      out[key] = value ? Json(enum_name(*value)) : Json(nullptr);
    else if constexpr (std::is_enum_v<T>)
      out[key] = enum_name(value);
    else
      out[key] = value;
  }
  void pose(const char* key, const SE2d& T) {
    out[key] = {
        {"x_m", T.translation().x()}, {"y_m", T.translation().y()}, {"theta_deg", T.angle() * 180.0 / M_PI}};
  }
  void sensor_model(const char* key, const SensorParameters& sensor) { out[key] = sensor.name; }
  template <typename S>
  void nested(const char* key, const S& options) {
    JsonWriter sub;
    S copy = options;
    for_each_field(sub, copy);
    out[key] = std::move(sub.out);
  }
};

/// JSON -> options, strictly (see the header comment). `path` is the object's key path ("" at
/// the top, "odometry.newton" below). Only the keys given change. Call finish() after the fields:
/// it refuses keys the list does not know.
class JsonReader {
 public:
  /// Throws naming `path` when `object` is not a JSON object.
  JsonReader(const nlohmann::json& object, std::string path) : object_(object), path_(std::move(path)) {
    if (!object_.is_object())
      throw detail::key_error(path_.empty() ? "the configuration" : path_,
                              "expected an object, got " + detail::describe_json(object_));
  }

  /// With a sensor whose model is already chosen (a --sensor flag wins over the file's name),
  /// "name" is checked (a known model) but does not replace the sensor's parameters.
  bool keep_sensor_model = false;

  template <typename T>
  void field(const char* key, T& value, const Domain& domain) {
    const nlohmann::json* j = find(key);
    if (!j) return;
    const std::string where = at(key);
    if constexpr (detail::IsOptional<T>::value) {
      if (j->is_null())
        value.reset();
      else
        value = read_number<typename T::value_type>(*j, where, domain);
    } else if constexpr (detail::IsFixedVector<T>::value || detail::IsVector<T>::value) {
      if (!j->is_array())
        throw detail::key_error(where, "expected an array of numbers, got " + detail::describe_json(*j));
      if constexpr (detail::IsFixedVector<T>::value) {
        if (static_cast<Eigen::Index>(j->size()) != value.size())
          throw detail::key_error(where, "expected an array of " + std::to_string(value.size()) +
                                             " numbers, got " + std::to_string(j->size()));
      } else {
        value.resize(j->size());
      }
      for (std::size_t i = 0; i < j->size(); ++i)
        value[static_cast<decltype(value.size())>(i)] =
            read_number<double>((*j)[i], where + "[" + std::to_string(i) + "]", domain);
    } else {
      value = read_number<T>(*j, where, domain);
    }
  }

  template <typename T>
  void field(const char* key, T& value) {
    const nlohmann::json* j = find(key);
    if (!j) return;
    if constexpr (detail::IsOptional<T>::value) {  // an optional enum: null unsets it
      if (j->is_null()) {
        value.reset();
      } else {
        typename T::value_type e{};
        field(key, e);
        value = e;
      }
    } else if constexpr (std::is_enum_v<T>) {
      if (!j->is_string())
        throw detail::key_error(
            at(key), "expected one of " + enum_spellings<T>() + ", got " + detail::describe_json(*j));
      value = enum_from_name<T>(j->get<std::string>(), at(key));
    } else {
      static_assert(std::is_same_v<T, bool>, "field(key, value) without a domain: bools and enums");
      if (!j->is_boolean())
        throw detail::key_error(at(key), "expected true or false, got " + detail::describe_json(*j));
      value = j->get<bool>();
    }
  }

  void pose(const char* key, SE2d& T) {
    const nlohmann::json* j = find(key);
    if (!j) return;
    JsonReader sub(*j, at(key));
    double x = T.translation().x(), y = T.translation().y(), theta_deg = T.angle() * 180.0 / M_PI;
    sub.field("x_m", x, finite());
    sub.field("y_m", y, finite());
    sub.field("theta_deg", theta_deg, finite());
    sub.finish();
    T = SE2d::from_xytheta(x, y, theta_deg * M_PI / 180.0);
  }

  void sensor_model(const char* key, SensorParameters& sensor) {
    const nlohmann::json* j = find(key);
    if (!j) return;
    if (!j->is_string())
      throw detail::key_error(at(key), "expected a sensor model name, got " + detail::describe_json(*j));
    SensorParameters model = sensor;
    try {
      model = sensor_by_name(j->get<std::string>());
    } catch (const Error& e) {
      throw detail::key_error(at(key), e.what());
    }
    if (!keep_sensor_model) sensor = model;
  }

  template <typename S>
  void nested(const char* key, S& options) {
    const nlohmann::json* j = find(key);
    if (!j) return;
    JsonReader sub(*j, at(key));
    sub.keep_sensor_model = keep_sensor_model;
    for_each_field(sub, options);
    sub.finish();
  }

  /// Refuses the first key the field list did not ask for, with the known keys.
  void finish() const {
    for (auto it = object_.begin(); it != object_.end(); ++it) {
      if (std::find(known_.begin(), known_.end(), it.key()) != known_.end()) continue;
      std::string known, nearest;
      std::size_t best = std::max<std::size_t>(2, it.key().size() / 3) + 1;
      for (const std::string& k : known_) {
        known += (known.empty() ? "" : ", ") + k;
        const std::size_t d = detail::edit_distance(it.key(), k);
        if (d < best) best = d, nearest = k;
      }
      throw detail::key_error(at(it.key()),
                              "unknown key" +
                                  (nearest.empty() ? std::string() : " (did you mean " + nearest + "?)") +
                                  "; known keys: " + known);
    }
  }

 private:
  std::string at(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  const nlohmann::json* find(const char* key) {
    known_.emplace_back(key);
    const auto it = object_.find(key);
    return it == object_.end() ? nullptr : &*it;
  }

  template <typename T>
  static T read_number(const nlohmann::json& j, const std::string& where, const Domain& domain) {
    if (j.is_null() && domain.null_is_infinity) {
      if constexpr (std::is_floating_point_v<T>) return std::numeric_limits<T>::infinity();
    }
    if (!j.is_number()) throw detail::key_error(where, "expected a number, got " + detail::describe_json(j));
    if constexpr (std::is_floating_point_v<T>) {
      const T x = j.get<T>();
      if (!std::isfinite(x))
        throw detail::key_error(where, "expected a finite number, got " + Domain::number_text(x));
      return x;
    } else {
      static_assert(std::is_integral_v<T>, "numbers are floating point or integers");
      if (!j.is_number_integer())
        throw detail::key_error(where, "expected an integer, got " + detail::describe_json(j));
      bool fits;
      if (j.is_number_unsigned())
        fits = j.get<std::uint64_t>() <= static_cast<std::uint64_t>(std::numeric_limits<T>::max());
      else if constexpr (std::is_unsigned_v<T>)
        fits = j.get<std::int64_t>() >= 0 &&
               static_cast<std::uint64_t>(j.get<std::int64_t>()) <= std::numeric_limits<T>::max();
      else
        fits = j.get<std::int64_t>() >= static_cast<std::int64_t>(std::numeric_limits<T>::min()) &&
               j.get<std::int64_t>() <= static_cast<std::int64_t>(std::numeric_limits<T>::max());
      if (!fits)
        throw detail::key_error(where, j.dump() + " is out of the range of its type [" +
                                           std::to_string(std::numeric_limits<T>::min()) + ", " +
                                           std::to_string(std::numeric_limits<T>::max()) + "]");
      return j.get<T>();
    }
  }

  const nlohmann::json& object_;
  std::string path_;
  std::vector<std::string> known_;
};

/// Every value inside its Domain, then each struct's check_options, naming the path of what fails.
class DomainCheck {
 public:
  explicit DomainCheck(std::string path = "") : path_(std::move(path)) {}

  template <typename T>
  void field(const char* key, const T& value, const Domain& domain) const {
    if constexpr (detail::IsOptional<T>::value) {
      if (value) check(at(key), static_cast<double>(*value), domain);
    } else if constexpr (detail::IsFixedVector<T>::value || detail::IsVector<T>::value) {
      for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(value.size()); ++i)
        check(at(key) + "[" + std::to_string(i) + "]", value[static_cast<std::size_t>(i)], domain);
    } else {
      check(at(key), static_cast<double>(value), domain);
    }
  }
  template <typename T>
  void field(const char*, const T&) const {}  // bools; enums hold their values by type
  void pose(const char* key, const SE2d& T) const {
    ensure(T.translation().allFinite() && std::isfinite(T.angle()), ErrorCode::kInvalidArgument,
           at(key) + ": the pose must be finite");
  }
  void sensor_model(const char*, const SensorParameters&) const {}
  template <typename S>
  void nested(const char* key, const S& options) const {
    DomainCheck sub(at(key));
    S copy = options;
    for_each_field(sub, copy);
    try {
      check_options(options);
    } catch (const Error& e) {
      throw Error(e.code(), at(key) + ": " + e.what());
    }
  }

 private:
  std::string at(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  static void check(const std::string& where, double x, const Domain& domain) {
    if (!domain.contains(x))
      throw detail::key_error(where, "must be " + domain.describe() + ", got " + Domain::number_text(x));
  }
  std::string path_;
};

// ------------------------------------------------------------------------------------------------
// Whole structs

/// `options` as a JSON object of its fields.
template <typename Json = nlohmann::ordered_json, typename Options>
Json options_to_json(const Options& options) {
  JsonWriter<Json> writer;
  Options copy = options;
  for_each_field(writer, copy);
  return std::move(writer.out);
}

/// Throws Error(kInvalidArgument) naming `path` and the field when a value is outside its domain
/// or the struct's own validation fails.
template <typename Options>
void validate_options(const Options& options, const std::string& path) {
  DomainCheck check(path);
  Options copy = options;
  for_each_field(check, copy);
  try {
    check_options(options);
  } catch (const Error& e) {
    throw Error(e.code(), (path.empty() ? "" : path + ": ") + e.what());
  }
}

/// The keys of `object` applied over `options` (the others keep their values), then validated;
/// throws Error(kInvalidArgument) naming `path` and the key of the first problem.
template <typename Options>
void options_from_json(const nlohmann::json& object, Options& options, const std::string& path = "") {
  JsonReader reader(object, path);
  for_each_field(reader, options);
  reader.finish();
  validate_options(options, path);
}

}  // namespace drtr
