// drtr/io/map_directory.hpp: saving and loading a topometric map (map/topometric_map.hpp) as a
// folder: a versioned JSON manifest plus one binary file per submap (map/voxel_submap.hpp (V2)).
//
//   MAPDIR/manifest.json
//     { "format": "drtr-topometric-map", "version": 1, "sensor": "RAS6",
//       "frame": "...", "attributes": { "policy": "similarity", ... },
//       "vertices": [ { "id": 0, "time_us": 1606417230000000, "arclength_m": 0.0,
//                       "pose": [x, y, cos(theta), sin(theta)],
//                       "submap": "submaps/000000.vox", "bytes": 9660,
//                       "checksum": "0123456789abcdef" }, ... ],
//       "edges": [ { "from": 0, "to": 1, "pose": [x, y, cos, sin],
//                    "covariance": [9 values, row-major] }, ... ] }
//   MAPDIR/submaps/000000.vox, ...
// Poses are stored as the unit complex so that a round trip is exact (JSON numbers are written
// with the shortest text that reads back to the same double). "checksum" is the submap file's own
// trailing FNV-1a (V2), so the manifest names exactly the bytes it was saved with.
//
// save_map is atomic for the whole folder: everything is written into a sibling temporary folder,
// each file fsynced, then the folder is renamed into place; an existing map is swapped with it in
// one step (renameat2 RENAME_EXCHANGE on Linux; elsewhere it is first renamed aside, a moment in
// which the folder is absent) and then removed. A crash at any moment leaves the old map or the
// new one, complete, plus possibly a hidden temporary folder (".NAME.tmpPID") that load_map never
// reads. It refuses to replace a folder that is not a drtr
// map. load_map checks the format, version and sensor, every submap file's presence, size and
// checksum, and the graph, and names the problem.
#pragma once

#include <nlohmann/json.hpp>

#include <fcntl.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <unistd.h>

#include "drtr/core/error.hpp"
#include "drtr/io/atomic_file.hpp"
#include "drtr/map/topometric_map.hpp"

namespace drtr {

inline constexpr const char* kMapFormat = "drtr-topometric-map";
inline constexpr int kMapVersion = 1;
inline constexpr const char* kMapManifest = "manifest.json";

namespace detail {

inline nlohmann::json pose_to_json(const SE2<double>& T) {
  return nlohmann::json::array(
      {T.translation().x(), T.translation().y(), T.unit_complex().x(), T.unit_complex().y()});
}

inline SE2<double> pose_from_json(const nlohmann::json& j, const std::string& what) {
  ensure(j.is_array() && j.size() == 4, ErrorCode::kFormat, what + ": a pose is [x, y, cos, sin]");
  double v[4];
  for (int k = 0; k < 4; ++k) {
    ensure(j[k].is_number(), ErrorCode::kFormat, what + ": a pose holds a non-number");
    v[k] = j[k].get<double>();
  }
  ensure(std::isfinite(v[0]) && std::isfinite(v[1]) && std::abs(std::hypot(v[2], v[3]) - 1) < 1e-9,
         ErrorCode::kFormat, what + ": a pose is not finite or its (cos, sin) is not a unit vector");
  return SE2<double>::from_unit_complex(Eigen::Vector2d(v[2], v[3]), Eigen::Vector2d(v[0], v[1]));
}

inline std::string hex64(std::uint64_t x) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(x));
  return text;
}

inline std::uint64_t trailing_checksum(const std::vector<std::uint8_t>& bytes) {
  std::uint64_t c = 0;
  if (bytes.size() >= 8) std::memcpy(&c, bytes.data() + bytes.size() - 8, 8);
  return c;
}

template <typename T>
T json_field(const nlohmann::json& j, const char* key, const std::string& what) {
  ensure(j.is_object() && j.contains(key), ErrorCode::kFormat, what + ": missing \"" + key + "\"");
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    throw Error(ErrorCode::kFormat, what + ": \"" + key + "\" has the wrong type");
  }
}

inline std::string submap_file_name(int id) {
  char name[32];
  std::snprintf(name, sizeof name, "submaps/%06d.vox", id);
  return name;
}

}  // namespace detail

/// Throws Error(kInvalidArgument) unless save_map may write to `dir`: absent, an empty folder
/// or a drtr map folder (one with a manifest). Programs call it before long work.
inline void check_map_destination(const std::string& dir) {
  namespace fs = std::filesystem;
  const fs::path target = fs::path(dir).lexically_normal();
  ensure(!target.empty() && target.filename() != "." && target.filename() != "..",
         ErrorCode::kInvalidArgument, "save map: '" + dir + "' is not a folder name");
  std::error_code ec;
  if (fs::exists(target, ec))
    ensure(fs::is_directory(target, ec) &&
               (fs::is_empty(target, ec) || fs::exists(target / kMapManifest, ec)),
           ErrorCode::kInvalidArgument,
           "save map: '" + dir + "' exists and is not a drtr map folder; not replacing it");
}

/// Writes `map` to folder `dir` atomically (see the header comment). Throws Error(kIo) naming
/// the path and reason; Error(kInvalidArgument) as check_map_destination.
inline void save_map(const TopometricMap& map, const std::string& dir) {
  namespace fs = std::filesystem;
  check_map_destination(dir);
  const fs::path target = fs::path(dir).lexically_normal();
  std::error_code ec;
  const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string stem = "." + target.filename().string();
  const fs::path tmp = parent / (stem + ".tmp" + std::to_string(::getpid()));
  const fs::path old = parent / (stem + ".old" + std::to_string(::getpid()));
  fs::remove_all(tmp, ec);
  try {
    fs::create_directories(tmp / "submaps");
    nlohmann::json vertices = nlohmann::json::array(), edges = nlohmann::json::array();
    for (const MapVertex& v : map.vertices()) {
      const std::vector<std::uint8_t> bytes = v.submap.encode();
      const std::string name = detail::submap_file_name(v.id);
      write_file_atomically((tmp / name).string(), bytes);
      vertices.push_back({{"id", v.id},
                          {"time_us", v.time_us},
                          {"arclength_m", v.arclength_m},
                          {"pose", detail::pose_to_json(v.T_map_vertex)},
                          {"submap", name},
                          {"bytes", bytes.size()},
                          {"checksum", detail::hex64(detail::trailing_checksum(bytes))}});
    }
    for (const MapEdge& e : map.edges()) {
      nlohmann::json cov = nlohmann::json::array();
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) cov.push_back(e.covariance(r, c));
      edges.push_back({{"from", e.from}, {"to", e.to}, {"pose", detail::pose_to_json(e.T_from_to)},
                       {"covariance", cov}});
    }
    nlohmann::json manifest = {
        {"format", kMapFormat},
        {"version", kMapVersion},
        {"sensor", map.sensor()},
        {"frame", "map frame: the radar at the first teach scan; vertex poses T_map_vertex, edge "
                  "poses T_from_to, covariance in the tangent (x, y, theta) of T_from_to"},
        {"attributes", map.attributes()},
        {"vertices", vertices},
        {"edges", edges}};
    write_file_atomically((tmp / kMapManifest).string(), manifest.dump(1) + "\n");
    detail::fsync_directory(tmp / "submaps");
    detail::fsync_directory(tmp);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  const bool replacing = fs::exists(target, ec);
  if (replacing) {
#ifdef RENAME_EXCHANGE
    // Linux: swap the two folders in one step, so that `dir` is a complete map at every moment.
    if (::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, target.c_str(), RENAME_EXCHANGE) == 0) {
      detail::fsync_directory(parent);
      fs::remove_all(tmp, ec);  // now the old map
      return;
    }
#endif
    if (::rename(target.c_str(), old.c_str()) != 0) {
      const std::string why = detail::errno_text();
      fs::remove_all(tmp, ec);
      throw Error(ErrorCode::kIo, dir + ": cannot move the old map aside: " + why);
    }
  }
  if (::rename(tmp.c_str(), target.c_str()) != 0) {
    const std::string why = detail::errno_text();
    if (replacing) ::rename(old.c_str(), target.c_str());
    fs::remove_all(tmp, ec);
    throw Error(ErrorCode::kIo, dir + ": rename into place failed: " + why);
  }
  detail::fsync_directory(parent);
  if (replacing) fs::remove_all(old, ec);
}

/// Reads the map in folder `dir`. `expected_sensor`, when given, must equal the map's sensor
/// (canonical name, e.g. "RAS6"). Throws Error naming the problem: kMissing (no manifest, a
/// missing submap file), kFormat (not JSON, another format or version, a bad field, a submap of
/// the wrong size or checksum), kInconsistent (another sensor, a broken graph).
inline TopometricMap load_map(const std::string& dir,
                              const std::optional<std::string>& expected_sensor = std::nullopt) {
  namespace fs = std::filesystem;
  const fs::path root(dir);
  const fs::path manifest_path = root / kMapManifest;
  std::error_code ec;
  ensure(fs::is_directory(root, ec), ErrorCode::kMissing, dir + ": no such map folder");
  ensure(fs::exists(manifest_path, ec), ErrorCode::kMissing,
         dir + ": no " + kMapManifest + " (not a drtr map, or a save that did not finish)");
  const std::vector<std::uint8_t> text = read_file_bytes(manifest_path.string());
  const std::string what = manifest_path.string();
  nlohmann::json m;
  try {
    m = nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::exception& e) {
    throw Error(ErrorCode::kFormat, what + ": not valid JSON (" + e.what() + ")");
  }
  ensure(m.is_object() && m.value("format", std::string()) == kMapFormat, ErrorCode::kFormat,
         what + ": not a drtr topometric map manifest");
  const int version = detail::json_field<int>(m, "version", what);
  ensure(version == kMapVersion, ErrorCode::kFormat,
         what + ": map version " + std::to_string(version) + ", this build reads version " +
             std::to_string(kMapVersion));
  const std::string sensor = detail::json_field<std::string>(m, "sensor", what);
  if (expected_sensor)
    ensure(sensor == *expected_sensor, ErrorCode::kInconsistent,
           dir + ": the map was taught with a " + sensor + " radar, this sequence is " + *expected_sensor);
  TopometricMap map(sensor);
  if (m.contains("attributes"))
    map.attributes() = detail::json_field<std::map<std::string, std::string>>(m, "attributes", what);
  const auto& vertices = m.contains("vertices") ? m["vertices"] : nlohmann::json();
  const auto& edges = m.contains("edges") ? m["edges"] : nlohmann::json();
  ensure(vertices.is_array() && edges.is_array(), ErrorCode::kFormat,
         what + ": \"vertices\" and \"edges\" must be arrays");
  try {
    for (const nlohmann::json& jv : vertices) {
      MapVertex v;
      v.id = detail::json_field<int>(jv, "id", what);
      const std::string vw = what + ": vertex " + std::to_string(v.id);
      v.time_us = detail::json_field<std::int64_t>(jv, "time_us", vw);
      v.arclength_m = detail::json_field<double>(jv, "arclength_m", vw);
      v.T_map_vertex = detail::pose_from_json(jv.contains("pose") ? jv["pose"] : nlohmann::json(), vw);
      const std::string name = detail::json_field<std::string>(jv, "submap", vw);
      ensure(name.find("..") == std::string::npos && !name.empty() && name[0] != '/',
             ErrorCode::kFormat, vw + ": submap path '" + name + "' leaves the map folder");
      const fs::path file = root / name;
      ensure(fs::exists(file, ec), ErrorCode::kMissing, vw + ": submap file " + file.string() + " is missing");
      const std::vector<std::uint8_t> bytes = read_file_bytes(file.string());
      const auto size = detail::json_field<std::size_t>(jv, "bytes", vw);
      ensure(bytes.size() == size, bytes.size() < size ? ErrorCode::kTruncated : ErrorCode::kFormat,
             file.string() + ": " + std::to_string(bytes.size()) + " bytes, the manifest says " +
                 std::to_string(size));
      ensure(detail::hex64(detail::trailing_checksum(bytes)) ==
                 detail::json_field<std::string>(jv, "checksum", vw),
             ErrorCode::kFormat,
             file.string() + ": checksum differs from the manifest's (a submap of another map?)");
      v.submap = VoxelSubmap::decode(bytes, file.string());
      map.add_vertex(std::move(v));
    }
    for (const nlohmann::json& je : edges) {
      MapEdge e;
      e.from = detail::json_field<int>(je, "from", what);
      e.to = detail::json_field<int>(je, "to", what);
      const std::string ew = what + ": edge " + std::to_string(e.from) + " -> " + std::to_string(e.to);
      e.T_from_to = detail::pose_from_json(je.contains("pose") ? je["pose"] : nlohmann::json(), ew);
      const auto cov = detail::json_field<std::vector<double>>(je, "covariance", ew);
      ensure(cov.size() == 9, ErrorCode::kFormat, ew + ": the covariance needs 9 values");
      for (int k = 0; k < 9; ++k) e.covariance(k / 3, k % 3) = cov[static_cast<std::size_t>(k)];
      map.add_edge(e);
    }
  } catch (const Error& e) {
    if (e.code() != ErrorCode::kInvalidArgument) throw;
    // add_vertex / add_edge refuse a graph that contradicts itself
    throw Error(ErrorCode::kInconsistent, what + ": " + e.what());
  }
  return map;
}

}  // namespace drtr
