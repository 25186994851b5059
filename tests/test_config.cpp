// The run configuration (io/options_json.hpp, io/run_config.hpp, io/run_config_json.hpp): every
// data member of every options struct has a key; non-default values of every field survive a
// round trip through JSON text; the printed configuration reads back to itself; bad files are
// refused naming the file, the key path and the problem; the layers stack in their order
// (defaults < sensor < file < flags) and resolve the sensor defaults as the odometry does; the
// README's example files read.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cctype>
#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "drtr/io/dataset_layout.hpp"
#include "drtr/io/run_config_json.hpp"
#include "expect_error.hpp"
#include "test_data.hpp"

namespace drtr {
namespace {

using test::expect_error;

std::string source_file(const std::string& relative) {
  std::ifstream in(std::string(DRTR_SOURCE_DIR) + "/" + relative);
  EXPECT_TRUE(in.good()) << relative;
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// ------------------------------------------------------------------------------------------------
// Visitors of the tests: the keys of a field list; every field set to a valid non-default value;
// two structs compared field by field.

struct KeyList {
  std::vector<std::string> keys;
  template <typename T>
  void field(const char* key, T&, const Domain&) {
    keys.emplace_back(key);
  }
  template <typename T>
  void field(const char* key, T&) {
    keys.emplace_back(key);
  }
  void pose(const char* key, SE2d&) { keys.emplace_back(key); }
  void sensor_model(const char* key, SensorParameters&) { keys.emplace_back(key); }
  template <typename S>
  void nested(const char* key, S&) {
    keys.emplace_back(key);
  }
};

template <typename Options>
std::set<std::string> keys_of() {
  KeyList list;
  Options o{};
  for_each_field(list, o);
  return {list.keys.begin(), list.keys.end()};
}

/// Sets every field to a value inside its domain and different from the one it had; records the
/// paths where it found none.
struct Perturb {
  std::string path;
  std::vector<std::string> unchanged;

  template <typename T>
  static bool pick(T& v, const Domain& d, const std::vector<double>& candidates) {
    for (double c : candidates) {
      if constexpr (std::is_integral_v<T>) {
        if (c != std::floor(c) || c < static_cast<double>(std::numeric_limits<T>::min()) ||
            c > static_cast<double>(std::numeric_limits<T>::max()))
          continue;
      }
      if (d.contains(c) && c != static_cast<double>(v)) {
        v = static_cast<T>(c);
        return true;
      }
    }
    return false;
  }
  template <typename T>
  static bool perturb_number(T& v, const Domain& d) {
    const double x = static_cast<double>(v);
    if (d.null_is_infinity && std::isfinite(x)) {
      v = std::numeric_limits<T>::infinity();  // exercises null
      return true;
    }
    if constexpr (std::is_same_v<T, std::uint64_t>) {
      v += 1234567890123ULL;  // beyond the 2^32 of a narrower integer
      return true;
    }
    return pick(v, d,
                {x + 0.5, x - 0.25, x + 1, x - 1, x + 2, x - 2, -x, x * 0.5, x * 1.5 + 0.125, 8, 16, 0.3, 0.7,
                 2 * x + 3, d.lo + 0.5, d.hi - 0.5});
  }

  template <typename T>
  void field(const char* key, T& v, const Domain& d) {
    bool changed = true;
    if constexpr (detail::IsOptional<T>::value) {
      if (v)
        v.reset();
      else {
        double x = 0;
        changed = perturb_number(x, d);
        v = x;
      }
    } else if constexpr (detail::IsFixedVector<T>::value) {
      for (Eigen::Index i = 0; i < v.size(); ++i) changed = changed && perturb_number(v[i], d);
    } else if constexpr (detail::IsVector<T>::value) {
      v = {1.5, -2.5, 7.0};
    } else {
      changed = perturb_number(v, d);
    }
    if (!changed) unchanged.push_back(path + key);
  }
  template <typename T>
  void field(const char* key, T& v) {
    if constexpr (detail::IsOptional<T>::value) {  // an optional enum: set <-> unset
      if (v)
        v.reset();
      else
        v = enum_names(typename T::value_type{})[0].value;
    } else if constexpr (std::is_enum_v<T>) {
      const auto& names = enum_names(T{});
      for (std::size_t i = 0; i < names.size(); ++i)
        if (names[i].value == v) {
          v = names[(i + 1) % names.size()].value;
          return;
        }
      unchanged.push_back(path + key);
    } else {
      v = !v;
    }
  }
  void pose(const char*, SE2d& T) { T = T * SE2d::from_xytheta(0.25, -0.5, 0.1); }
  void sensor_model(const char*, SensorParameters&) {}  // the model stays: reading it is tested below
  template <typename S>
  void nested(const char* key, S& s) {
    Perturb sub;
    sub.path = path + key + ".";
    for_each_field(sub, s);
    unchanged.insert(unchanged.end(), sub.unchanged.begin(), sub.unchanged.end());
  }
};

/// Every field's path and value (poses to 1e-12), in the order of the field list: two structs'
/// lists line up field by field.
struct Collect {
  std::vector<std::string> paths;
  std::vector<nlohmann::json> values;
  std::string path;
  template <typename T>
  void field(const char* key, T& v, const Domain&) {
    add(key, v);
  }
  template <typename T>
  void field(const char* key, T& v) {
    if constexpr (detail::IsOptional<T>::value)
      add(key, v ? nlohmann::json(enum_name(*v)) : nlohmann::json(nullptr));
    else if constexpr (std::is_enum_v<T>)
      add(key, std::string(enum_name(v)));
    else
      add(key, v);
  }
  void pose(const char* key, SE2d& T) {
    paths.push_back(path + key);
    values.push_back({std::round(T.translation().x() * 1e12), std::round(T.translation().y() * 1e12),
                      std::round(T.angle() * 1e12)});
  }
  void sensor_model(const char* key, SensorParameters& s) { add(key, std::string(s.name)); }
  template <typename S>
  void nested(const char* key, S& s) {
    Collect sub;
    sub.path = path + key + ".";
    for_each_field(sub, s);
    paths.insert(paths.end(), sub.paths.begin(), sub.paths.end());
    values.insert(values.end(), sub.values.begin(), sub.values.end());
  }
  template <typename T>
  void add(const char* key, const T& v) {
    paths.push_back(path + key);
    nlohmann::json j;
    if constexpr (detail::IsOptional<T>::value) {
      j = v ? nlohmann::json(*v) : nlohmann::json("unset");
    } else if constexpr (detail::IsFixedVector<T>::value || detail::IsVector<T>::value) {
      j = nlohmann::json::array();
      for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(v.size()); ++i)
        j.push_back(v[static_cast<std::size_t>(i)]);
    } else if constexpr (std::is_floating_point_v<T>) {
      j = std::isinf(v) ? nlohmann::json(v > 0 ? "+inf" : "-inf") : nlohmann::json(v);
    } else {
      j = v;
    }
    values.push_back(j);
  }
};

// Exact field-by-field comparison through the field list (JSON values of doubles compare exactly).
template <typename Options>
std::vector<std::string> differences(const Options& a, const Options& b) {
  Collect ca, cb;
  Options a_copy = a, b_copy = b;
  for_each_field(ca, a_copy);
  for_each_field(cb, b_copy);
  std::vector<std::string> out;
  for (std::size_t i = 0; i < ca.values.size(); ++i)
    if (ca.values[i] != cb.values[i])
      out.push_back(ca.paths[i] + ": " + ca.values[i].dump() + " vs " + cb.values[i].dump());
  return out;
}

template <typename Options>
std::size_t field_count(const Options& o) {
  Collect c;
  Options copy = o;
  for_each_field(c, copy);
  return c.values.size();
}

// ------------------------------------------------------------------------------------------------
// Every data member has a key: the members are read from the struct's source, independently of
// the field list, so a new option without a line in for_each_field fails here.

/// `text` without its // comments.
std::string without_comments(const std::string& text) {
  std::string out;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text.compare(i, 2, "//") == 0) {
      i = text.find('\n', i);
      if (i == std::string::npos) break;
    }
    out += text[i];
  }
  return out;
}

/// The identifier `declaration` ends with ("" when it ends with none).
std::string last_identifier(const std::string& declaration) {
  std::size_t end = declaration.find_last_not_of(" \t\n");
  if (end == std::string::npos) return "";
  std::size_t begin = end + 1;
  while (begin > 0 &&
         (std::isalnum(static_cast<unsigned char>(declaration[begin - 1])) || declaration[begin - 1] == '_'))
    --begin;
  return declaration.substr(begin, end + 1 - begin);
}

/// The names of the data members of the struct whose body follows `opening` (after `after`).
std::set<std::string> data_members(const std::string& header, const std::string& opening,
                                   const std::string& after = "") {
  const std::string text = without_comments(source_file("include/drtr/" + header));
  const std::size_t from = after.empty() ? 0 : text.find(after);
  EXPECT_NE(from, std::string::npos) << after;
  const std::size_t start = text.find(opening, from);
  EXPECT_NE(start, std::string::npos) << opening << " in " << header;
  if (start == std::string::npos) return {};
  std::set<std::string> members;
  int depth = 0;
  std::string statement;
  for (std::size_t i = text.find('{', start); i < text.size(); ++i) {
    const char c = text[i];
    if (c == '{') {
      ++depth;
      if (depth == 1) continue;
    } else if (c == '}') {
      --depth;
      if (depth == 0) break;
      // the end of a body inside the struct: a member function's (no '=' before its '(') is not a
      // data member; a brace or lambda initializer is part of its declaration
      if (depth == 1 && statement.find('(') != std::string::npos &&
          (statement.find('=') == std::string::npos || statement.find('(') < statement.find('=')))
        statement.clear();
      continue;
    }
    if (depth != 1) continue;
    if (c == ';') {
      const std::string declaration = statement.substr(0, statement.find('='));
      const std::size_t first = declaration.find_first_not_of(" \t\n");
      const std::string keyword =
          first == std::string::npos
              ? ""
              : declaration.substr(first, declaration.find_first_of(" \t\n", first) - first);
      const std::string name = last_identifier(declaration);
      if (keyword != "static" && keyword != "using" && keyword != "friend" && keyword != "template" &&
          !name.empty())
        members.insert(name);
      statement.clear();
    } else {
      statement += c;
    }
  }
  return members;
}

struct StructSource {
  std::string name;
  std::set<std::string> keys;
  std::string header, opening, after;
  std::set<std::string> not_keys;  // documented in options_json.hpp
};

/// `struct NAME {` in `header` (after `after`, for a nested struct), with its keys.
template <typename Options>
StructSource source(const std::string& header, const std::string& name, std::set<std::string> not_keys = {},
                    const std::string& after = "") {
  return {after.empty() ? name : after + "::" + name, keys_of<Options>(), header, "struct " + name + " {",
          after.empty() ? "" : "class " + after,      std::move(not_keys)};
}

TEST(ConfigFields, EveryDataMemberOfEveryOptionsStructHasAKey) {
  // clang-format off
  const std::vector<StructSource> structs = {
      source<SensorParameters>("core/sensor_traits.hpp", "SensorParameters", {"configuration"}),
      source<GradientAscentOptions>("odometry/odometry_solver.hpp", "GradientAscentOptions"),
      source<NewtonOptions>("odometry/odometry_solver.hpp", "NewtonOptions"),
      source<DopplerTermOptions>("odometry/doppler_term.hpp", "DopplerTermOptions"),
      source<DopplerVelocityOptions>("odometry/doppler_term.hpp", "DopplerVelocityOptions"),
      source<DirectRadarOdometryOptions>("odometry/direct_radar_odometry.hpp", "DirectRadarOdometryOptions"),
      source<MotionSearchOptions>("odometry/motion_search.hpp", "MotionSearchOptions"),
      source<ScanPairAlignmentOptions>("odometry/scan_pair_alignment.hpp", "ScanPairAlignmentOptions"),
      source<SimilarityPolicy::Options>("map/submap_policy.hpp", "Options", {}, "SimilarityPolicy"),
      source<DistancePolicy::Options>("map/submap_policy.hpp", "Options", {}, "DistancePolicy"),
      source<VoxelSubmapOptions>("map/voxel_submap.hpp", "VoxelSubmapOptions"),
      source<SimilarityOptions>("map/similarity.hpp", "SimilarityOptions"),
      source<OdometryNoise>("map/topometric_map.hpp", "OdometryNoise"),
      source<NearestVertexQuery>("map/topometric_map.hpp", "NearestVertexQuery"),
      source<TeachOptions>("map/teach_map_builder.hpp", "TeachOptions"),
      source<LiveImageOptions>("localization/live_image.hpp", "LiveImageOptions"),
      source<LocalizationProblemOptions>("localization/localization_problem.hpp", "LocalizationProblemOptions"),
      source<DirectLocalizerOptions>("localization/direct_localizer.hpp", "DirectLocalizerOptions"),
      source<RepeatOptions>("localization/repeat_localizer.hpp", "RepeatOptions", {"odometry"}),
      source<MpcOptions>("control/mpc_tracker.hpp", "MpcOptions"),
      source<sim::PathOptions>("sim/route.hpp", "PathOptions"),
      source<sim::SpeedProfileOptions>("sim/route.hpp", "SpeedProfileOptions"),
      source<sim::RouteVariant>("sim/route.hpp", "RouteVariant"),
      source<sim::WorldOptions>("sim/world_generator.hpp", "WorldOptions"),
      source<sim::RadarModelOptions>("sim/radar_model.hpp", "RadarModelOptions"),
      source<sim::GyroModelOptions>("sim/gyro_model.hpp", "GyroModelOptions", {"seed"}),
      source<sim::DriveOptions>("sim/drive.hpp", "DriveOptions", {"sensor"}),
      source<sim::FaultOptions>("sim/mission.hpp", "FaultOptions"),
      source<sim::MissionOptions>("sim/mission.hpp", "MissionOptions", {"world", "sensor", "teach", "repeat", "mpc"}),
      source<sim::VehicleModelOptions>("sim/vehicle_model.hpp", "VehicleModelOptions", {"seed"}),
  };
  // clang-format on
  for (const StructSource& s : structs) {
    const std::set<std::string> members = data_members(s.header, s.opening, s.after);
    EXPECT_GE(members.size(), s.keys.size()) << s.name << ": the source parser found too few members";
    for (const std::string& m : members) {
      if (!s.not_keys.count(m)) {
        EXPECT_TRUE(s.keys.count(m)) << s.name << "::" << m
                                     << " has no line in its for_each_field (options_json.hpp)";
      }
    }
    for (const std::string& k : s.keys)
      EXPECT_TRUE(members.count(k)) << s.name << ": key '" << k << "' is not a data member";
    for (const std::string& k : s.not_keys) EXPECT_TRUE(members.count(k)) << s.name << "::" << k;
  }
}

// ------------------------------------------------------------------------------------------------
// Round trips

/// `defaults` perturbed, written, read over `base` (the defaults unless given).
template <typename Options>
void expect_round_trip(const char* name, const Options& defaults = Options{},
                       const std::optional<Options>& base = std::nullopt) {
  SCOPED_TRACE(name);
  Options changed = defaults;
  Perturb perturb;
  for_each_field(perturb, changed);
  EXPECT_TRUE(perturb.unchanged.empty()) << "no non-default value found for " << perturb.unchanged.front();
  EXPECT_NO_THROW(validate_options(changed, name));
  // every field differs from its default, so that the round trip below shows each one
  // (but the sensor's model name: read over another model below)
  const std::size_t kept = std::is_same_v<Options, SensorParameters> ? 1 : 0;
  EXPECT_EQ(differences(changed, defaults).size() + kept, field_count(defaults));
  const std::string text = options_to_json(changed).dump(2);
  Options back = base.value_or(defaults);
  options_from_json(nlohmann::json::parse(text), back, name);
  const std::vector<std::string> lost = differences(changed, back);
  EXPECT_TRUE(lost.empty()) << "lost in the round trip: " << (lost.empty() ? "" : lost.front()) << "\n"
                            << text;
  // and back to JSON: the same text
  EXPECT_EQ(options_to_json(back).dump(2), text);
}

TEST(ConfigFields, NonDefaultValuesOfEveryFieldSurviveARoundTripThroughJsonText) {
  // the name chooses the model: read over another model, the rest of the fields over it
  expect_round_trip<SensorParameters>("sensor", sensor_parameters<RAS6>(), sensor_parameters<RAS3>());
  expect_round_trip<SensorParameters>("sensor", sensor_parameters<RAS3>(), sensor_parameters<CTS350X>());
  expect_round_trip<GradientAscentOptions>("gradient_ascent");
  expect_round_trip<NewtonOptions>("newton");
  expect_round_trip<DopplerTermOptions>("doppler_term");
  expect_round_trip<DopplerVelocityOptions>("doppler_velocity");
  expect_round_trip<DirectRadarOdometryOptions>("odometry");
  expect_round_trip<SimilarityPolicy::Options>("similarity");
  expect_round_trip<DistancePolicy::Options>("distance");
  expect_round_trip<VoxelSubmapOptions>("voxel");
  expect_round_trip<SimilarityOptions>("similarity_score");
  expect_round_trip<OdometryNoise>("odometry_noise");
  expect_round_trip<NearestVertexQuery>("vertex_query");
  expect_round_trip<TeachOptions>("teach");
  expect_round_trip<LiveImageOptions>("live_image");
  expect_round_trip<LocalizationProblemOptions>("problem");
  expect_round_trip<DirectLocalizerOptions>("localizer");
  expect_round_trip<RepeatOptions>("repeat");
  expect_round_trip<MpcOptions>("control");
  expect_round_trip<sim::PathOptions>("path");
  expect_round_trip<sim::SpeedProfileOptions>("speed");
  expect_round_trip<sim::RouteVariant>("variant");
  expect_round_trip<sim::WorldOptions>("world_options");
  expect_round_trip<sim::RadarModelOptions>("radar");
  expect_round_trip<sim::GyroModelOptions>("gyro");
  expect_round_trip<sim::DriveOptions>("simulation");
  expect_round_trip<sim::FaultOptions>("faults");
  expect_round_trip<sim::VehicleModelOptions>("vehicle");
  expect_round_trip<sim::MissionOptions>("mission");
}

TEST(ConfigFields, ValuesLandInTheRightFields) {
  // Spot checks by hand, independent of the visitors: the JSON shape of the special types.
  NewtonOptions newton;
  newton.max_step = Eigen::Vector3d(0.5, 0.25, 0.125);
  EXPECT_EQ(options_to_json<nlohmann::json>(newton)["max_step"], nlohmann::json::array({0.5, 0.25, 0.125}));
  DirectRadarOdometryOptions odometry;
  EXPECT_TRUE(options_to_json<nlohmann::json>(odometry)["doppler_beta"].is_null());
  options_from_json(nlohmann::json::parse(R"({"doppler_beta": 0.05, "solver": "reference",
                                              "newton": {"max_step": [2, 2, 0.5]}})"),
                    odometry);
  ASSERT_TRUE(odometry.doppler_beta.has_value());
  EXPECT_EQ(*odometry.doppler_beta, 0.05);
  EXPECT_EQ(odometry.solver, OdometrySolverKind::kGradientAscent);
  EXPECT_EQ(odometry.newton.max_step, Eigen::Vector3d(2, 2, 0.5));
  EXPECT_EQ(odometry.newton.max_iterations, NewtonOptions{}.max_iterations);  // not given: kept
  options_from_json(nlohmann::json::parse(R"({"doppler_beta": null})"), odometry);
  EXPECT_FALSE(odometry.doppler_beta.has_value());

  SimilarityPolicy::Options similarity;
  options_from_json(nlohmann::json::parse(R"({"max_spacing_m": null})"), similarity);
  EXPECT_EQ(similarity.max_spacing_m, std::numeric_limits<double>::infinity());
  EXPECT_TRUE(options_to_json<nlohmann::json>(similarity)["max_spacing_m"].is_null());

  sim::MissionOptions mission;
  options_from_json(nlohmann::json::parse(R"({"start_offset": {"x_m": 1.5, "theta_deg": 90}})"), mission);
  EXPECT_NEAR(mission.start_offset.translation().x(), 1.5, 1e-15);
  EXPECT_NEAR(mission.start_offset.translation().y(), 0.05, 1e-15);  // kept
  EXPECT_NEAR(mission.start_offset.angle(), M_PI / 2, 1e-15);

  sim::DriveOptions drive;
  options_from_json(
      nlohmann::json::parse(R"({"seed": 18446744073709551615, "start_us": -5, "run": 4294967295})"), drive);
  EXPECT_EQ(drive.seed, 18446744073709551615ULL);
  EXPECT_EQ(drive.start_us, -5);
  EXPECT_EQ(drive.run, 4294967295u);

  // "name" chooses the model the other sensor keys change.
  SensorParameters sensor = sensor_parameters<RAS6>();
  options_from_json(
      nlohmann::json::parse(R"({"name": "cts350x", "bins": 576, "range_resolution": 0.173611})"), sensor);
  EXPECT_STREQ(sensor.name, "CTS350-X");
  EXPECT_EQ(sensor.bins, 576);
  EXPECT_EQ(sensor.range_resolution, 0.173611);
  EXPECT_EQ(sensor.encoder_size, CTS350X::kEncoderSize);
  EXPECT_FALSE(sensor.alternating_chirp);
}

TEST(ConfigFields, EnumSpellingsAreTheCommandLines) {
  EXPECT_EQ(enum_from_name<OdometrySolverKind>("auto", "x"), OdometrySolverKind::kAuto);
  EXPECT_EQ(enum_from_name<OdometrySolverKind>("newton", "x"), OdometrySolverKind::kNewton);
  EXPECT_EQ(enum_from_name<OdometrySolverKind>("reference", "x"), OdometrySolverKind::kGradientAscent);
  for (const auto& n : enum_names(SubmapPolicyKind{})) EXPECT_STREQ(n.name, to_string(n.value));
  for (const auto& n : enum_names(sim::WorldKind{})) EXPECT_STREQ(n.name, sim::to_string(n.value));
  expect_error([] { enum_from_name<sim::YawRateLag>("second-order", "mission.vehicle.yaw_rate_lag"); },
               ErrorCode::kInvalidArgument,
               {"mission.vehicle.yaw_rate_lag: unknown value 'second-order'", "first-order, discrete-blend"});
}

// ------------------------------------------------------------------------------------------------
// The whole configuration

RunConfig finished(RunConfig c) {
  finish_run_config(c);
  return c;
}

RunConfig from_text(const std::string& text, const SensorParameters& model = sensor_parameters<RAS6>()) {
  RunConfig c = default_run_config(model);
  apply_config_file(c, ConfigFile::parse(text, "test.json"));
  return c;
}

TEST(RunConfig, ThePrintedDefaultConfigurationReadsBackToTheDefaults) {
  for (const SensorParameters& model : {sensor_parameters<RAS6>(), sensor_parameters<RAS3>()}) {
    SCOPED_TRACE(model.name);
    const RunConfig defaults = finished(default_run_config(model));
    const std::string text = run_config_to_json(defaults).dump(2);
    const RunConfig back = finished(from_text(text, model));
    const std::vector<std::string> lost = differences(defaults, back);
    EXPECT_TRUE(lost.empty()) << lost.front();
    EXPECT_EQ(run_config_to_json(back).dump(2), text);
    // the sections, in order, and nothing else
    const nlohmann::ordered_json j = run_config_to_json(defaults);
    std::vector<std::string> keys;
    for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
    EXPECT_EQ(keys, std::vector<std::string>(run_config_sections().begin(), run_config_sections().end()));
    // the composed options are the defaults of the structs, but for the mission's documented ones
    EXPECT_TRUE(differences(defaults.repeat_options().odometry, finished(default_run_config(model)).odometry)
                    .empty());
    const sim::MissionOptions mission = defaults.mission_options(sim::WorldKind::kCorridor);
    EXPECT_EQ(mission.world, sim::WorldKind::kCorridor);
    EXPECT_STREQ(mission.sensor.name, model.name);
    EXPECT_EQ(mission.faults.outage_at, 0.35);
    EXPECT_EQ(mission.faults.corrupt_at, 0.65);
    EXPECT_EQ(mission.radar.sub_rays, 5);
    EXPECT_TRUE(differences(mission.vehicle, sim::MissionOptions{}.vehicle).empty());
  }
}

TEST(RunConfig, PartialFilesChangeOnlyTheirKeys) {
  const RunConfig base = default_run_config();
  const RunConfig c =
      from_text(R"({"odometry": {"newton": {"max_iterations": 7}}, "control": {"horizon": 20}})");
  const std::vector<std::string> changed = differences(base, c);
  ASSERT_EQ(changed.size(), 2u);
  EXPECT_EQ(changed[0].rfind("odometry.newton.max_iterations: 30 vs 7", 0), 0u) << changed[0];
  EXPECT_EQ(changed[1].rfind("control.horizon: 15 vs 20", 0), 0u) << changed[1];
  EXPECT_TRUE(differences(base, from_text("{}")).empty());
  EXPECT_TRUE(differences(base, from_text(R"({"teach": {}, "mission": {"faults": {}}})")).empty());
}

TEST(RunConfig, UnknownKeysAreRefusedByTheirPathAtEveryDepth) {
  struct Case {
    const char* text;
    std::vector<std::string> parts;
  } cases[] = {
      {R"({"odometri": {}})",
       {"test.json: odometri: unknown key (did you mean odometry?)", "known keys: sensor, odometry"}},
      {R"({"odometry": {"newton": {"max_iteratons": 3}}})",
       {"test.json: odometry.newton.max_iteratons: unknown key (did you mean max_iterations?)",
        "known keys: step_tolerance, relative_tolerance, max_iterations, max_backtracks, noise_tolerance, max_step"}},
      {R"({"simulation": {"world_options": {"path": {"turn_radiu": 5}}}})",
       {"simulation.world_options.path.turn_radiu: unknown key",
        "turn_radius, transition_length, sample_spacing"}},
      {R"({"sensor": {"bin": 576}})", {"sensor.bin: unknown key (did you mean bins?)"}},
      {R"({"mission": {"start_offset": {"z_m": 1}}})",
       {"mission.start_offset.z_m: unknown key", "x_m, y_m, theta_deg"}},
      {R"({"repeat": {"odometry": {}}})", {"repeat.odometry: unknown key", "live_image"}},
      {R"({"simulation": {"gyro": {"seed": 3}}})",
       {"simulation.gyro.seed: unknown key", "rate_hz, bias, bias_drift, noise_density"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    expect_error([&] { from_text(c.text); }, ErrorCode::kInvalidArgument, c.parts);
  }
}

TEST(RunConfig, WrongTypesNonFiniteNumbersAndBadEnumsAreRefusedByName) {
  struct Case {
    const char* text;
    std::vector<std::string> parts;
  } cases[] = {
      {R"({"teach": {"similarity": {"tau": "0.9"}}})",
       {"teach.similarity.tau: expected a number, got a string (\"0.9\")"}},
      {R"({"odometry": {"use_gyro": 1}})", {"odometry.use_gyro: expected true or false, got a number (1)"}},
      {R"({"odometry": {"blur_taps": 9.5}})",
       {"odometry.blur_taps: expected an integer, got a number (9.5)"}},
      {R"({"odometry": {"solver": "fast"}})",
       {"odometry.solver: unknown value 'fast'; valid: auto, newton, reference"}},
      {R"({"teach": {"policy": 2}})",
       {"teach.policy: expected one of similarity, distance, global, got a number (2)"}},
      {R"({"odometry": {"newton": {"max_step": [1, 1]}}})",
       {"odometry.newton.max_step: expected an array of 3 numbers, got 2"}},
      {R"({"odometry": {"newton": {"max_step": [1, "a", 1]}}})",
       {"odometry.newton.max_step[1]: expected a number"}},
      {R"({"control": {"input_weight": 1}})",
       {"control.input_weight: expected an array of numbers, got a number (1)"}},
      {R"({"odometry": 3})", {"odometry: expected an object, got a number (3)"}},
      {R"({"odometry": {"doppler_term": []}})", {"odometry.doppler_term: expected an object, got an array"}},
      {R"({"sensor": {"name": 6}})", {"sensor.name: expected a sensor model name"}},
      {R"({"sensor": {"name": "RAS9"}})", {"sensor.name: unknown sensor 'RAS9'"}},
      {R"({"simulation": {"run": -1}})", {"simulation.run: -1 is out of the range of its type"}},
      {R"({"simulation": {"run": 4294967296}})", {"simulation.run: 4294967296 is out of the range"}},
      {R"({"odometry": {"min_pixels": 1e3}})", {"odometry.min_pixels: expected an integer, got a number"}},
      {R"({"odometry": {"beta_ema": null}})", {"odometry.beta_ema: expected a number, got null"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    expect_error([&] { from_text(c.text); }, ErrorCode::kInvalidArgument, c.parts);
  }
  // JSON text cannot spell NaN or infinity; a program can.
  for (const double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    DirectRadarOdometryOptions o;
    nlohmann::json j;
    j["beta_ema"] = bad;
    expect_error([&] { options_from_json(j, o, "odometry"); }, ErrorCode::kInvalidArgument,
                 {"odometry.beta_ema: expected a finite number, got"});
    sim::RadarModelOptions radar;
    nlohmann::json k;
    k["target_power_db"] = bad;
    expect_error([&] { options_from_json(k, radar, "simulation.radar"); }, ErrorCode::kInvalidArgument,
                 {"simulation.radar.target_power_db: expected a finite number"});
  }
}

TEST(RunConfig, ValuesOutsideTheirDomainAreRefusedByName) {
  struct Case {
    const char* text;
    std::vector<std::string> parts;
  } cases[] = {
      {R"({"odometry": {"beta_ema": 1.5}})", {"test.json: odometry.beta_ema: must be in (0, 1], got 1.5"}},
      {R"({"odometry": {"blur_taps": 4}})", {"odometry.blur_taps: must be odd and >= 1, got 4"}},
      {R"({"odometry": {"up_chirp_sign": 0.5}})", {"odometry.up_chirp_sign: must be +1 or -1, got 0.5"}},
      {R"({"odometry": {"newton": {"max_step": [1, 0, 1]}}})",
       {"odometry.newton.max_step[1]: must be > 0, got 0"}},
      {R"({"odometry": {"doppler_beta": -0.1}})", {"odometry.doppler_beta: must be >= 0, got -0.1"}},
      {R"({"odometry": {"max_time_gap_factor": 1}})", {"odometry.max_time_gap_factor: must be > 1, got 1"}},
      {R"({"odometry": {"doppler_velocity": {"fine_step_mps": 2}}})",
       {"odometry.doppler_velocity: fine_step_mps (2) must not exceed coarse_step_mps (1)"}},
      {R"({"sensor": {"fft_bits": 12}})", {"sensor.fft_bits: must be 8 or 16, got 12"}},
      {R"({"sensor": {"min_range": 80}})", {"sensor: min_range (80) must be below max_range (70)"}},
      {R"({"teach": {"similarity": {"tau": 0}}})", {"teach.similarity.tau: must be in (0, 1], got 0"}},
      {R"({"teach": {"voxel": {"voxel_m": 2, "radius_m": 1}}})",
       {"teach.voxel: radius_m (1) must not be below voxel_m (2)"}},
      {R"({"repeat": {"acquisition_headings_deg": []}})",
       {"repeat: repeat options: at least one acquisition heading"}},
      {R"({"repeat": {"live_image": {"radius_m": 0.1}}})",
       {"repeat.live_image: radius_m (0.1) must exceed pixel_m (0.2)"}},
      {R"({"repeat": {"localizer": {"problem": {"footprint_samples": 5}}}})",
       {"repeat.localizer.problem.footprint_samples: must be in [1, 4], got 5"}},
      {R"({"control": {"blend_previous": 1}})", {"control.blend_previous: must be in [0, 1), got 1"}},
      {R"({"simulation": {"world_options": {"route_length": 50}}})",
       {"simulation.world_options.route_length: must be in [100, 20000], got 50"}},
      {R"({"simulation": {"radar": {"sub_rays": 4}}})",
       {"simulation.radar.sub_rays: must be odd and in [1, 101], got 4"}},
      {R"({"mission": {"route_length_m": 10}})",
       {"mission.route_length_m: must be >= 20, or 0 (drtr demo: each route's own), got 10"}},
      {R"({"mission": {"stop_after_s": 0.5}})",
       {"mission: stop_after_s (0.5) must not be below slow_after_s (0.6)"}},
      {R"({"mission": {"faults": {"outage_at": 1}}})", {"mission.faults.outage_at: must be < 1, got 1"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    expect_error([&] { from_text(c.text); }, ErrorCode::kInvalidArgument, c.parts);
  }
  // Rules on resolved values are checked once the sensor defaults are known.
  RunConfig c = from_text(R"({"odometry": {"min_range_m": 75}})");
  expect_error([&] { finish_run_config(c); }, ErrorCode::kInvalidArgument,
               {"odometry: min_range_m (75) must be below max_range_m (70)"});
  RunConfig d = from_text(R"({"odometry": {"map_recentre_distance_m": 200}})");
  expect_error([&] { finish_run_config(d); }, ErrorCode::kInvalidArgument,
               {"odometry: map_recentre_distance_m (200) must be below map_radius_m (150)"});
}

TEST(RunConfig, FilesThatAreNotJsonOrRepeatAKeyAreRefusedWithTheirNameAndPlace) {
  expect_error([] { ConfigFile::parse("{\n  \"odometry\": {\n    \"beta_ema\": 0.3,\n  }\n}", "bad.json"); },
               ErrorCode::kFormat, {"bad.json: not JSON: parse error at line 4, column 3"});
  expect_error([] { ConfigFile::parse("{\"odometry\": {\n  \"beta_ema\": 1e400}}", "huge.json"); },
               ErrorCode::kFormat, {"huge.json", "line 2, column 15", "1e400"});
  expect_error(
      [] {
        ConfigFile::parse(R"({"odometry": {"newton": {"max_iterations": 3, "max_iterations": 4}}})",
                          "twice.json");
      },
      ErrorCode::kInvalidArgument, {"twice.json: odometry.newton.max_iterations: the key is given twice"});
  expect_error([] { ConfigFile::parse(R"({"teach": {}, "teach": {}})", "twice.json"); },
               ErrorCode::kInvalidArgument, {"twice.json: teach: the key is given twice"});
  // the same key in different objects is fine
  EXPECT_NO_THROW(
      ConfigFile::parse(R"({"control": {"max_iterations": 3}, "odometry": {"max_time_gap_factor": 2,
                                       "newton": {"max_iterations": 4}}})",
                        "ok.json"));
  expect_error([] { ConfigFile::parse("[1, 2]", "array.json"); }, ErrorCode::kInvalidArgument,
               {"array.json: a configuration is a JSON object of sections, got an array"});
  expect_error([] { ConfigFile::parse("", "empty.json"); }, ErrorCode::kFormat, {"empty.json: not JSON"});
  test::ScratchDir dir("config_missing");
  expect_error([&] { ConfigFile::read(dir.file("absent.json")); }, ErrorCode::kIo,
               {"absent.json", "cannot open"});
}

TEST(RunConfig, TheSensorDefaultsResolveAsTheOdometryResolvesThem) {
  const RunConfig ras3 = finished(default_run_config(sensor_parameters<RAS3>()));
  EXPECT_EQ(ras3.odometry.map_resolution_m, 0.05);
  EXPECT_EQ(ras3.odometry.map_radius_m, 80.0);
  EXPECT_EQ(ras3.odometry.min_range_m, 2.5);
  EXPECT_EQ(ras3.odometry.max_range_m, 68.0);
  EXPECT_EQ(ras3.simulation.speed.max_speed, 1.5);  // the sensor's speed profile
  EXPECT_EQ(ras3.mission.radar.output_bits, 16);    // 0: the RAS3's 16-bit FFT
  EXPECT_EQ(ras3.simulation.radar.output_bits, 8);  // drtr simulate's PNGs
  EXPECT_DOUBLE_EQ(ras3.simulation.radar.max_range,
                   RAS3::kRangeOffset + (RAS3::kBins - 0.5) * RAS3::kRangeResolution);
  const RunConfig ras6 = finished(default_run_config(sensor_parameters<RAS6>()));
  EXPECT_EQ(ras6.odometry.map_resolution_m, 0.1);
  EXPECT_EQ(ras6.odometry.map_radius_m, 150.0);
  EXPECT_EQ(ras6.odometry.min_range_m, 4.0);
  EXPECT_EQ(ras6.odometry.max_range_m, 70.0);
  EXPECT_EQ(ras6.simulation.speed.max_speed, 10.0);
  EXPECT_FALSE(ras6.odometry.doppler_beta.has_value());  // null: from sensor.doppler_kappa, printed beside it

  // The pipeline's own resolution is the same function (one rule): small maps to keep it cheap.
  for (const SensorParameters& sensor : {sensor_parameters<RAS3>(), sensor_parameters<RAS6>()}) {
    DirectRadarOdometryOptions fine;
    fine.map_radius_m = 25;  // the resolution is the sensor's
    DirectRadarOdometryOptions coarse;
    coarse.map_resolution_m = 1.0;  // the radius is the sensor's
    EXPECT_EQ(DirectRadarOdometry<float>(sensor, fine).smoothed_scan().options().resolution_m,
              resolve_sensor_defaults(fine, sensor).map_resolution_m);
    EXPECT_EQ(DirectRadarOdometry<float>(sensor, coarse).smoothed_scan().options().radius_m,
              resolve_sensor_defaults(coarse, sensor).map_radius_m);
  }
}

TEST(RunConfig, LayersStackDefaultsSensorFileFlags) {
  test::ScratchDir dir("config_layers");
  const auto file = [&](const std::string& name, const std::string& text) {
    write_file_atomically(dir.file(name), text);
    return dir.file(name);
  };
  RunConfigRequest request;
  request.sensor = sensor_parameters<RAS3>();
  EXPECT_EQ(effective_run_config(request).odometry.map_resolution_m, 0.05);  // the sensor's
  request.file = file("a.json", R"({"odometry": {"map_resolution_m": 0.07}})");
  EXPECT_EQ(effective_run_config(request).odometry.map_resolution_m, 0.07);  // the file over the sensor
  request.flags = [](RunConfig& c) { c.odometry.map_resolution_m = 0.08; };
  EXPECT_EQ(effective_run_config(request).odometry.map_resolution_m, 0.08);  // the flag over the file
  // a file's sensor value feeds the resolved odometry value it stands behind
  request.flags = nullptr;
  request.file = file("b.json", R"({"sensor": {"max_range": 50}})");
  EXPECT_EQ(effective_run_config(request).odometry.max_range_m, 50.0);
  // a file's speed over the sensor's profile keeps the rest of the profile
  request.file = file("c.json", R"({"simulation": {"speed": {"max_speed": 3}}})");
  const RunConfig speed = effective_run_config(request);
  EXPECT_EQ(speed.simulation.speed.max_speed, 3.0);
  EXPECT_EQ(speed.simulation.speed.max_accel, sim::SpeedProfileOptions::ras3_offroad().max_accel);
  // flags are validated with the rest
  request.file.clear();
  request.flags = [](RunConfig& c) { c.teach.voxel.voxel_m = 0; };
  expect_error([&] { effective_run_config(request); }, ErrorCode::kInvalidArgument,
               {"teach.voxel.voxel_m: must be > 0, got 0"});
}

TEST(RunConfig, TheModelIsTheFlagsThenTheFilesThenTheDatas) {
  test::ScratchDir dir("config_model");
  write_file_atomically(
      dir.file("oxford.json"),
      std::string(R"({"sensor": {"name": "CTS350-X", "bins": 3768, "range_resolution": 0.0432}})"));
  RunConfigRequest request;
  int detections = 0;
  request.detect_sensor = [&detections] {
    ++detections;
    return sensor_parameters<RAS3>();
  };
  EXPECT_STREQ(effective_run_config(request).sensor.name, "RAS3");  // from the data
  EXPECT_EQ(detections, 1);
  request.file = dir.file("oxford.json");
  const RunConfig oxford = effective_run_config(request);
  EXPECT_STREQ(oxford.sensor.name, "CTS350-X");  // the file's name, the data not asked
  EXPECT_EQ(detections, 1);
  EXPECT_EQ(oxford.sensor.bins, 3768);
  EXPECT_EQ(oxford.sensor.range_resolution, 0.0432);
  EXPECT_EQ(oxford.odometry.max_range_m, CTS350X::kMaxRange);
  request.sensor = sensor_parameters<RAS6>();  // --sensor RAS6: wins over the name, not the other keys
  const RunConfig flagged = effective_run_config(request);
  EXPECT_STREQ(flagged.sensor.name, "RAS6");
  EXPECT_EQ(flagged.sensor.bins, 3768);
  EXPECT_TRUE(flagged.sensor.alternating_chirp);
  request.sensor_required = true;  // drtr demo: the route's radar or nothing
  expect_error([&] { effective_run_config(request); }, ErrorCode::kInvalidArgument,
               {"oxford.json: sensor.name: the file configures a CTS350-X, this run uses the RAS6"});
  request = RunConfigRequest{};
  EXPECT_STREQ(effective_run_config(request).sensor.name, "RAS6");  // nothing named: RAS6
}

TEST(RunConfig, LayoutsGiveTheirSensorOrSayWhyNot) {
  EXPECT_STREQ(sensor_for_layout("boreas").name, "RAS6");
  EXPECT_EQ(sensor_for_layout("boreas").bins, RAS6::kBins);
  EXPECT_STREQ(sensor_for_layout("oxford").name, "CTS350-X");
  EXPECT_EQ(sensor_for_layout("oxford").range_resolution, 0.0432);
  EXPECT_EQ(sensor_for_layout("radiate").bins, 576);
  EXPECT_STREQ(sensor_for_layout("radiate").configuration, "RADIATE");
  EXPECT_EQ(sensor_for_layout("mulran").range_resolution, 0.0595238);
  expect_error([] { sensor_for_layout("kitti"); }, ErrorCode::kInvalidArgument,
               {"unknown layout 'kitti'", "boreas, oxford, mulran, radiate"});
}

// ------------------------------------------------------------------------------------------------
// The README's configuration files read with the strict reader, so the README cannot rot.

TEST(RunConfig, TheReadmesConfigurationFilesRead) {
  const std::string readme = source_file("README.md");
  const std::size_t begin = readme.find("\n## Configuration\n");
  ASSERT_NE(begin, std::string::npos) << "README.md has no '## Configuration' section";
  const std::size_t end = readme.find("\n## ", begin + 1);
  const std::string section =
      readme.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
  int blocks = 0;
  std::set<std::string> models;
  const std::string open = "```json\n";
  for (std::size_t at = section.find(open); at != std::string::npos; at = section.find(open, at)) {
    const std::size_t from = at + open.size(), to = section.find("```", from);
    ASSERT_NE(to, std::string::npos) << "an unclosed json block";
    const std::string text = section.substr(from, to - from);
    at = to + 3;
    ++blocks;
    SCOPED_TRACE(text);
    try {
      const ConfigFile file = ConfigFile::parse(text, "README.md block " + std::to_string(blocks));
      const std::optional<SensorParameters> model = file.sensor_model();
      RunConfig c = default_run_config(model.value_or(sensor_parameters<RAS6>()));
      apply_config_file(c, file);
      finish_run_config(c);
      models.insert(c.sensor.name);
    } catch (const Error& e) { ADD_FAILURE() << e.what(); }
  }
  EXPECT_GE(blocks, 6) << "one file per dataset: Boreas RAS6 and CIR204-H, Oxford, MulRan, RADIATE, Warthog";
  EXPECT_EQ(models, (std::set<std::string>{"RAS6", "RAS3", "CIR204-H", "CTS350-X"}));
}

}  // namespace
}  // namespace drtr
