// drtr/io/boreas_sequence.hpp: reader of a Boreas-layout sequence folder (ALGORITHMS.md section 1,
// "Boreas sequence layout"): radar scans, ground-truth radar poses and gyroscope yaw rates.
//
//   <root>/radar/<t>.png                 polar scans, t = UTC microseconds (the PNG name)
//   <root>/applanix/radar_poses.csv      one GNSS/INS radar pose per scan, GPSTime = PNG name
//   <root>/applanix/imu.csv              Applanix IMU, microseconds, applanix frame (z up)
//   <root>/imu/dmu_imu.csv               Boreas-RT DMU IMU, NANOseconds, DMU frame
//   <root>/calib/T_applanix_dmu.txt      4x4 transform from the DMU frame to the applanix frame
//
// Pose convention (the reference behaviour, checked against the real Boreas file by the tests):
// a radar_poses.csv row gives T_enu_radar, which maps radar coordinates (x forward, y right,
// z down) to ENU (east, north, up). Its rotation block is C = Rx(roll) * Ry(pitch) * Rz(heading)
// with the PASSIVE (frame-rotation) elementary matrices
//   Rx(r) = [[1,0,0],[0,cos r,sin r],[0,-sin r,cos r]]
//   Ry(p) = [[cos p,0,-sin p],[0,1,0],[sin p,0,cos p]]
//   Rz(y) = [[cos y,sin y,0],[-sin y,cos y,0],[0,0,1]]
// used directly (not transposed), and its translation is (easting, northing, altitude). Because the
// radar z axis points down, roll is close to pi. Relative ground truth between two scans is
// T_r1_r2 = inv(T_enu_r1) * T_enu_r2 reduced to SE(2) about the radar z axis (down): x forward,
// y right, theta = atan2(R(1,0), R(0,0)), positive clockwise seen from above.
//
// Gyroscope convention: GyroSample::yaw_rate is the angular rate [rad/s] ABOUT THE RADAR z AXIS
// (down), i.e. positive when the vehicle turns clockwise seen from above (to the right). It is
// obtained from the z component of the angular velocity in the applanix frame (z up) by negation.
// Assumption: the radar z axis is anti-parallel to the applanix z axis (the radar is mounted
// level, z down, on a vehicle whose applanix frame is z up); a mounting tilt of a few degrees
// scales the yaw rate by its cosine and mixes in a little roll/pitch rate, which is ignored.
//
// Every reader throws drtr::Error naming the file (and line and column for a malformed row);
// a missing file is ErrorCode::kMissing with the file's full path.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/gyro_sample.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/io/polar_png.hpp"

namespace drtr {

/// One row of applanix/radar_poses.csv: the radar pose at the time of one scan.
struct RadarPoseRecord {
  std::int64_t time_us = 0;  ///< [us, UTC] GPSTime, equal to the scan's PNG name
  Eigen::Matrix4d T_enu_radar = Eigen::Matrix4d::Identity();  ///< radar -> ENU (see file header)
  Eigen::Vector3d velocity_enu = Eigen::Vector3d::Zero();  ///< [m/s] (vel_east, vel_north, vel_up)
  double roll = 0.0;                                       ///< [rad] close to pi (radar z down)
  double pitch = 0.0;                                      ///< [rad]
  double heading = 0.0;                                    ///< [rad]
  /// [rad/s] (angvel_x, angvel_y, angvel_z) in that order, values as in the file (the file stores
  /// them z, y, x). On the real Boreas data angvel_z is the yaw rate about the radar z axis (down):
  /// it matches the yaw of consecutive relative poses per second with slope +1.
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();
};

/// An interval between two consecutive samples that is longer than the reader's gap threshold
/// (a sensor drop-out).
struct TimeGap {
  std::int64_t from_us = 0;  ///< [us] time of the last sample before the gap
  std::int64_t to_us = 0;    ///< [us] time of the first sample after the gap
  std::size_t index = 0;     ///< index (into ImuReadResult::samples) of the sample at to_us
  /// [us] length of the interval.
  std::int64_t duration_us() const { return to_us - from_us; }
};

/// Options of read_applanix_imu / read_dmu_imu.
struct ImuReadOptions {
  /// An interval longer than gap_factor times the median sample interval is reported as a gap.
  /// 1.5 reports a single lost sample (an interval of twice the period) and not timing jitter.
  double gap_factor = 1.5;
};

/// Gyroscope samples of one file with the drop-outs found in it.
struct ImuReadResult {
  std::string path;                      ///< the file read
  std::vector<GyroSample> samples;       ///< strictly increasing in time
  std::vector<TimeGap> gaps;             ///< intervals longer than gap_factor * nominal_period_us
  std::int64_t nominal_period_us = 0;    ///< [us] median interval (0 with fewer than 2 samples)
  std::int64_t largest_interval_us = 0;  ///< [us] longest interval (0 with fewer than 2 samples)
};

/// First and last time of a stream.
struct TimeRange {
  std::int64_t first_us = 0;  ///< [us, UTC]
  std::int64_t last_us = 0;   ///< [us, UTC]
  /// [s] last minus first.
  double duration_s() const { return 1e-6 * static_cast<double>(last_us - first_us); }
};

/// Column names of applanix/radar_poses.csv, in file order.
inline const std::vector<std::string>& radar_poses_columns() {
  static const std::vector<std::string> columns = {
      "GPSTime", "easting", "northing", "altitude", "vel_east", "vel_north", "vel_up",
      "roll",    "pitch",   "heading",  "angvel_z", "angvel_y", "angvel_x"};
  return columns;
}

/// Column names of applanix/imu.csv, in file order.
inline const std::vector<std::string>& applanix_imu_columns() {
  static const std::vector<std::string> columns = {"GPSTime", "angvel_z", "angvel_y", "angvel_x",
                                                   "accelz",  "accely",   "accelx"};
  return columns;
}

/// Column names of imu/dmu_imu.csv, in file order.
inline const std::vector<std::string>& dmu_imu_columns() {
  static const std::vector<std::string> columns = {"time", "wx", "wy", "wz", "ax", "ay", "az"};
  return columns;
}

/// Passive (frame) rotation about x by r [rad]: [[1,0,0],[0,cos r,sin r],[0,-sin r,cos r]].
inline Eigen::Matrix3d passive_rot_x(double r) {
  const double c = std::cos(r), s = std::sin(r);
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, c, s, 0, -s, c;
  return R;
}

/// Passive (frame) rotation about y by p [rad]: [[cos p,0,-sin p],[0,1,0],[sin p,0,cos p]].
inline Eigen::Matrix3d passive_rot_y(double p) {
  const double c = std::cos(p), s = std::sin(p);
  Eigen::Matrix3d R;
  R << c, 0, -s, 0, 1, 0, s, 0, c;
  return R;
}

/// Passive (frame) rotation about z by y [rad]: [[cos y,sin y,0],[-sin y,cos y,0],[0,0,1]].
inline Eigen::Matrix3d passive_rot_z(double y) {
  const double c = std::cos(y), s = std::sin(y);
  Eigen::Matrix3d R;
  R << c, s, 0, -s, c, 0, 0, 0, 1;
  return R;
}

/// C_enu_radar = Rx(roll) * Ry(pitch) * Rz(heading), passive forms, angles in [rad].
inline Eigen::Matrix3d C_enu_radar_from_rpy(double roll, double pitch, double heading) {
  return passive_rot_x(roll) * passive_rot_y(pitch) * passive_rot_z(heading);
}

/// T_enu_radar of one radar_poses.csv row: rotation C_enu_radar_from_rpy(roll, pitch, heading)
/// used directly as the rotation block, translation (easting, northing, altitude) [m].
/// Arguments in file order: easting, northing, altitude [m], roll, pitch, heading [rad].
inline Eigen::Matrix4d T_enu_radar_from_rpy(double easting, double northing, double altitude,
                                            double roll, double pitch, double heading) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = C_enu_radar_from_rpy(roll, pitch, heading);
  T.topRightCorner<3, 1>() = Eigen::Vector3d(easting, northing, altitude);
  return T;
}

/// Inverse of C_enu_radar_from_rpy for |pitch| < pi/2: returns (roll, pitch, heading) [rad], roll
/// and heading in (-pi, pi]. With C = Rx Ry Rz (passive): C(0,2) = -sin p, C(0,1)/C(0,0) = tan y,
/// C(1,2)/C(2,2) = tan r. Used by writers of Boreas-layout sequences.
inline Eigen::Vector3d rpy_from_C_enu_radar(const Eigen::Matrix3d& C_enu_radar) {
  const double pitch = -std::asin(std::clamp(C_enu_radar(0, 2), -1.0, 1.0));
  const double heading = std::atan2(C_enu_radar(0, 1), C_enu_radar(0, 0));
  const double roll = std::atan2(C_enu_radar(1, 2), C_enu_radar(2, 2));
  return Eigen::Vector3d(roll, pitch, heading);
}

/// Inverse of a rigid 4x4 transform (rotation block assumed orthonormal).
inline Eigen::Matrix4d rigid_inverse(const Eigen::Matrix4d& T_a_b) {
  Eigen::Matrix4d T_b_a = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d R_b_a = T_a_b.topLeftCorner<3, 3>().transpose();
  T_b_a.topLeftCorner<3, 3>() = R_b_a;
  T_b_a.topRightCorner<3, 1>() = -R_b_a * T_a_b.topRightCorner<3, 1>();
  return T_b_a;
}

/// The planar part of a 3-D transform: translation (T(0,3), T(1,3)) [m], angle
/// atan2(R(1,0), R(0,0)) [rad] about the z axis of the frames (the radar's, pointing down).
inline SE2d reduce_to_se2(const Eigen::Matrix4d& T_a_b) {
  return SE2d::from_xytheta(T_a_b(0, 3), T_a_b(1, 3), std::atan2(T_a_b(1, 0), T_a_b(0, 0)));
}

/// Relative planar ground truth T_a_b = inv(T_enu_a) * T_enu_b reduced to SE(2)
/// (ALGORITHMS.md section 1): the pose of radar b in the frame of radar a.
inline SE2d relative_se2(const Eigen::Matrix4d& T_enu_a, const Eigen::Matrix4d& T_enu_b) {
  return reduce_to_se2(rigid_inverse(T_enu_a) * T_enu_b);
}

namespace detail {

inline std::string absolute_path_text(const std::filesystem::path& path) {
  std::error_code ec;
  const std::filesystem::path abs = std::filesystem::absolute(path, ec);
  return (ec ? path : abs.lexically_normal()).string();
}

/// Throws Error(kMissing) naming the full path unless `path` is an existing regular file.
inline void require_file(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw Error(ErrorCode::kMissing,
                what + " " + absolute_path_text(path) + " does not exist (or is not a file)");
}

inline std::string_view trim(std::string_view s) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

inline void split_commas(std::string_view line, std::vector<std::string_view>* fields) {
  fields->clear();
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      fields->push_back(trim(line.substr(start)));
      return;
    }
    fields->push_back(trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

inline std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ",") + n;
  return out;
}

/// Reads a comma-separated file with a fixed header, one row at a time, with errors that name
/// the file, the line and the column. Blank lines are accepted only at the end of the file.
class CsvReader {
 public:
  CsvReader(const std::string& path, const std::string& what,
            const std::vector<std::string>& columns)
      : path_(path), columns_(columns) {
    require_file(path, what);
    in_.open(path, std::ios::binary);
    if (!in_) throw Error(ErrorCode::kIo, path + ": cannot open " + what);
    if (!std::getline(in_, line_))
      throw Error(ErrorCode::kFormat,
                  path + ": file is empty; expected the header '" + join(columns) + "'");
    line_number_ = 1;
    std::string_view header(line_);
    if (header.size() >= 3 && header.substr(0, 3) == "\xEF\xBB\xBF") header.remove_prefix(3);
    split_commas(header, &fields_);
    if (fields_.size() != columns.size())
      throw Error(ErrorCode::kFormat, path + ":1: header has " + std::to_string(fields_.size()) +
                                          " columns '" + std::string(trim(header)) +
                                          "'; expected the " + std::to_string(columns.size()) +
                                          " columns '" + join(columns) + "'");
    for (std::size_t c = 0; c < columns.size(); ++c)
      if (fields_[c] != columns[c])
        throw Error(ErrorCode::kFormat, path + ":1: header column " + std::to_string(c + 1) +
                                            " is '" + std::string(fields_[c]) + "', expected '" +
                                            columns[c] + "' (expected header '" + join(columns) +
                                            "')");
  }

  /// Moves to the next data row; false at the end of the file. Checks the field count.
  bool next() {
    int blank_line = 0;
    while (std::getline(in_, line_)) {
      ++line_number_;
      if (trim(line_).empty()) {
        if (blank_line == 0) blank_line = line_number_;
        continue;
      }
      if (blank_line != 0)
        throw Error(ErrorCode::kFormat,
                    path_ + ":" + std::to_string(blank_line) + ": blank line inside the data rows");
      split_commas(line_, &fields_);
      if (fields_.size() != columns_.size())
        throw Error(fields_.size() < columns_.size() ? ErrorCode::kTruncated : ErrorCode::kFormat,
                    where() + "row has " + std::to_string(fields_.size()) + " fields, expected " +
                        std::to_string(columns_.size()) + " (" + join(columns_) + ")");
      return true;
    }
    if (in_.bad()) throw Error(ErrorCode::kIo, path_ + ": read failed");
    return false;
  }

  /// Field c of the current row as a finite double.
  double number(std::size_t c) const {
    const std::string_view text = fields_[c];
    double value = 0.0;
    if (!parse_double(text, &value))
      throw Error(ErrorCode::kFormat, where() + "column '" + columns_[c] + "' is '" +
                                          std::string(text) + "', not a number");
    if (!std::isfinite(value))
      throw Error(ErrorCode::kNumerical, where() + "column '" + columns_[c] + "' is '" +
                                             std::string(text) + "'; a finite number is required");
    return value;
  }

  /// Field c of the current row as an integer time. Plain integers are taken exactly; a decimal or
  /// exponent form is rounded to the nearest integer (exact below 2^53).
  std::int64_t integer(std::size_t c) const {
    const std::string_view text = fields_[c];
    std::int64_t value = 0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (ec == std::errc() && end == text.data() + text.size() && !text.empty()) return value;
    const double d = number(c);
    if (!(std::abs(d) < 9.2e18))
      throw Error(ErrorCode::kFormat, where() + "column '" + columns_[c] + "' is '" +
                                          std::string(text) + "', out of the int64 range");
    return std::llround(d);
  }

  /// "path:line: " of the current row.
  std::string where() const { return path_ + ":" + std::to_string(line_number_) + ": "; }
  int line_number() const { return line_number_; }
  const std::string& path() const { return path_; }

 private:
  static bool parse_double(std::string_view text, double* value) {
    if (!text.empty() && text.front() == '+') text.remove_prefix(1);
    if (text.empty()) return false;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), *value);
    // Text beyond the double range (1e999, 1e-999) is a number, but not a usable one: report it
    // as non-finite.
    if (ec == std::errc::result_out_of_range) {
      *value = std::numeric_limits<double>::infinity();
      return end == text.data() + text.size();
    }
    return ec == std::errc() && end == text.data() + text.size();
  }

  std::string path_;
  std::vector<std::string> columns_;
  std::ifstream in_;
  std::string line_;
  std::vector<std::string_view> fields_;
  int line_number_ = 0;
};

inline void check_time_order(const CsvReader& csv, std::int64_t previous_us, int previous_line,
                             std::int64_t time_us, const std::string& column) {
  if (previous_line > 0 && time_us <= previous_us)
    throw Error(ErrorCode::kInconsistent,
                csv.where() + column + " " + std::to_string(time_us) +
                    " is not after the previous row's " + std::to_string(previous_us) + " (line " +
                    std::to_string(previous_line) + "); times must strictly increase");
}

/// Median interval, gaps and largest interval of a finished sample list.
inline void find_gaps(const ImuReadOptions& options, ImuReadResult* result) {
  ensure(options.gap_factor > 1.0, ErrorCode::kInvalidArgument,
         "ImuReadOptions::gap_factor must exceed 1");
  const auto& s = result->samples;
  if (s.size() < 2) return;
  std::vector<std::int64_t> dt(s.size() - 1);
  for (std::size_t i = 1; i < s.size(); ++i) dt[i - 1] = s[i].time_us - s[i - 1].time_us;
  result->largest_interval_us = *std::max_element(dt.begin(), dt.end());
  std::vector<std::int64_t> sorted = dt;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  result->nominal_period_us = sorted[sorted.size() / 2];
  const double limit = options.gap_factor * static_cast<double>(result->nominal_period_us);
  for (std::size_t i = 1; i < s.size(); ++i)
    if (static_cast<double>(dt[i - 1]) > limit)
      result->gaps.push_back(TimeGap{s[i - 1].time_us, s[i].time_us, i});
}

}  // namespace detail

/// Reads applanix/radar_poses.csv. The header must be exactly radar_poses_columns(); every row
/// has 13 finite numbers; GPSTime [us] strictly increases. Throws Error: kMissing (file absent),
/// kFormat (header, non-number, field count), kTruncated (short row), kNumerical (NaN/Inf),
/// kInconsistent (time order), each naming the file and, for rows, line and column.
inline std::vector<RadarPoseRecord> read_radar_poses(const std::string& path) {
  detail::CsvReader csv(path, "radar pose file", radar_poses_columns());
  std::vector<RadarPoseRecord> records;
  std::int64_t previous_us = 0;
  int previous_line = 0;
  while (csv.next()) {
    RadarPoseRecord r;
    r.time_us = csv.integer(0);
    double v[13];
    for (std::size_t c = 1; c < 13; ++c) v[c] = csv.number(c);
    detail::check_time_order(csv, previous_us, previous_line, r.time_us, "GPSTime");
    r.roll = v[7];
    r.pitch = v[8];
    r.heading = v[9];
    r.T_enu_radar = T_enu_radar_from_rpy(v[1], v[2], v[3], r.roll, r.pitch, r.heading);
    r.velocity_enu = Eigen::Vector3d(v[4], v[5], v[6]);
    r.angular_velocity = Eigen::Vector3d(v[12], v[11], v[10]);
    records.push_back(r);
    previous_us = r.time_us;
    previous_line = csv.line_number();
  }
  ensure(!records.empty(), ErrorCode::kMissing, path + ": radar pose file has no data rows");
  return records;
}

/// The text of a radar_poses.csv holding `records` (rotation decomposed by
/// rpy_from_C_enu_radar, numbers with 17 significant digits so that they read back exactly).
inline std::string format_radar_poses(const std::vector<RadarPoseRecord>& records) {
  std::string out = detail::join(radar_poses_columns()) + "\n";
  char buffer[64];
  const auto put = [&](double x, char sep) {
    std::snprintf(buffer, sizeof buffer, "%.17g%c", x, sep);
    out += buffer;
  };
  for (const auto& r : records) {
    const Eigen::Vector3d rpy = rpy_from_C_enu_radar(r.T_enu_radar.topLeftCorner<3, 3>());
    out += std::to_string(r.time_us) + ",";
    for (int k = 0; k < 3; ++k) put(r.T_enu_radar(k, 3), ',');
    for (int k = 0; k < 3; ++k) put(r.velocity_enu[k], ',');
    for (int k = 0; k < 3; ++k) put(rpy[k], ',');
    put(r.angular_velocity[2], ',');
    put(r.angular_velocity[1], ',');
    put(r.angular_velocity[0], '\n');
  }
  return out;
}

/// Writes `records` as a radar_poses.csv at `path`, atomically.
inline void write_radar_poses(const std::string& path,
                              const std::vector<RadarPoseRecord>& records) {
  write_file_atomically(path, format_radar_poses(records));
}

/// Reads a 4x4 rigid transform stored as text (four lines of four numbers separated by whitespace
/// or commas, as the Boreas calib/T_*.txt files). Throws Error: kMissing (absent), kFormat (not 4x4
/// or not numbers), kNumerical (rotation block not orthonormal with determinant +1 to `tolerance`,
/// or a last row other than 0 0 0 1), naming the file.
inline Eigen::Matrix4d read_rigid_transform(const std::string& path, double tolerance = 1e-3) {
  detail::require_file(path, "calibration file");
  std::ifstream in(path);
  if (!in) throw Error(ErrorCode::kIo, path + ": cannot open calibration file");
  Eigen::Matrix4d T;
  std::string line;
  int rows = 0;
  int line_number = 0;
  std::vector<std::string_view> tokens;
  while (std::getline(in, line)) {
    ++line_number;
    tokens.clear();
    std::string_view rest(line);
    for (;;) {
      const std::size_t start = rest.find_first_not_of(" \t\r,");
      if (start == std::string_view::npos) break;
      rest.remove_prefix(start);
      const std::size_t end = std::min(rest.find_first_of(" \t\r,"), rest.size());
      tokens.push_back(rest.substr(0, end));
      rest.remove_prefix(end);
    }
    if (tokens.empty()) continue;
    const std::string where = path + ":" + std::to_string(line_number) + ": ";
    if (rows == 4 || tokens.size() != 4)
      throw Error(ErrorCode::kFormat,
                  where + "a 4x4 transform has 4 lines of 4 numbers; this " +
                      (rows == 4 ? std::string("is a fifth line")
                                 : "line has " + std::to_string(tokens.size()) + " values"));
    for (int c = 0; c < 4; ++c) {
      std::string_view t = tokens[c];
      if (!t.empty() && t.front() == '+') t.remove_prefix(1);
      double v = 0.0;
      const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
      if (ec != std::errc() || end != t.data() + t.size() || !std::isfinite(v))
        throw Error(ErrorCode::kFormat,
                    where + "'" + std::string(tokens[c]) + "' is not a finite number");
      T(rows, c) = v;
    }
    ++rows;
  }
  if (rows != 4)
    throw Error(ErrorCode::kFormat, path + ": has " + std::to_string(rows) +
                                        " lines of numbers; a 4x4 transform has 4");
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double orthonormality =
      (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R.determinant();
  if (!(orthonormality <= tolerance) || !(std::abs(det - 1.0) <= tolerance))
    throw Error(ErrorCode::kNumerical,
                path + ": rotation block is not a rotation (max |R^T R - I| = " +
                    std::to_string(orthonormality) + ", det = " + std::to_string(det) + ")");
  const double bottom = (T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff();
  if (!(bottom <= tolerance))
    throw Error(ErrorCode::kNumerical, path + ": last row is not 0 0 0 1");
  return T;
}

/// Reads applanix/imu.csv (GPSTime [us], angular rates [rad/s] about the applanix axes, z up):
/// yaw_rate = -angvel_z (radar z anti-parallel to applanix z, see the file header). Times must
/// strictly increase; intervals longer than options.gap_factor times the median are returned as
/// gaps. Throws Error like read_radar_poses.
inline ImuReadResult read_applanix_imu(const std::string& path,
                                       const ImuReadOptions& options = {}) {
  detail::CsvReader csv(path, "Applanix IMU file", applanix_imu_columns());
  ImuReadResult result;
  result.path = path;
  int previous_line = 0;
  while (csv.next()) {
    GyroSample s;
    s.time_us = csv.integer(0);
    const double angvel_z = csv.number(1);
    for (std::size_t c = 2; c < 7; ++c) csv.number(c);  // validated, not used
    detail::check_time_order(csv, previous_line ? result.samples.back().time_us : 0, previous_line,
                             s.time_us, "GPSTime");
    s.yaw_rate = -angvel_z;
    result.samples.push_back(s);
    previous_line = csv.line_number();
  }
  ensure(!result.samples.empty(), ErrorCode::kMissing, path + ": IMU file has no data rows");
  detail::find_gaps(options, &result);
  return result;
}

/// The text of an applanix/imu.csv holding yaw-rate samples: angvel_z = -yaw_rate (applanix z is
/// up, the radar z down, as read_applanix_imu assumes); the other rates and the accelerations are
/// written as 0 (a planar simulation has none to give). 17 significant digits read back exactly.
inline std::string format_applanix_imu(const std::vector<GyroSample>& samples) {
  std::string out = detail::join(applanix_imu_columns()) + "\n";
  char buffer[64];
  for (const auto& s : samples) {
    std::snprintf(buffer, sizeof buffer, ",%.17g,0,0,0,0,0\n", -s.yaw_rate);
    out += std::to_string(s.time_us) + buffer;
  }
  return out;
}

/// Writes yaw-rate samples as an applanix/imu.csv at `path`, atomically.
inline void write_applanix_imu(const std::string& path, const std::vector<GyroSample>& samples) {
  write_file_atomically(path, format_applanix_imu(samples));
}

/// Reads imu/dmu_imu.csv (time [ns], wx, wy, wz [rad/s] in the DMU frame, ax, ay, az) with the
/// DMU-to-applanix transform of `calib_path` (calib/T_applanix_dmu.txt): w_applanix =
/// R_applanix_dmu * w_dmu, yaw_rate = -w_applanix.z (radar z anti-parallel to applanix z). Times
/// are rounded to the nearest microsecond and must strictly increase in microseconds; drop-outs are
/// returned as gaps. Throws Error like read_radar_poses and read_rigid_transform.
inline ImuReadResult read_dmu_imu(const std::string& path, const std::string& calib_path,
                                  const ImuReadOptions& options = {}) {
  detail::CsvReader csv(path, "DMU IMU file", dmu_imu_columns());
  const Eigen::Matrix4d T_applanix_dmu = read_rigid_transform(calib_path);
  // Only the z row of R_applanix_dmu matters for the yaw rate.
  const Eigen::RowVector3d z_row = T_applanix_dmu.block<1, 3>(2, 0);
  ImuReadResult result;
  result.path = path;
  int previous_line = 0;
  while (csv.next()) {
    const std::int64_t time_ns = csv.integer(0);
    const Eigen::Vector3d w_dmu(csv.number(1), csv.number(2), csv.number(3));
    for (std::size_t c = 4; c < 7; ++c) csv.number(c);
    // Round half away from zero to the nearest microsecond (times are positive in practice).
    const std::int64_t time_us = time_ns >= 0 ? (time_ns + 500) / 1000 : -((-time_ns + 500) / 1000);
    detail::check_time_order(csv, previous_line ? result.samples.back().time_us : 0, previous_line,
                             time_us, "time (rounded to microseconds)");
    result.samples.push_back(GyroSample{time_us, -(z_row * w_dmu)(0)});
    previous_line = csv.line_number();
  }
  ensure(!result.samples.empty(), ErrorCode::kMissing, path + ": IMU file has no data rows");
  detail::find_gaps(options, &result);
  return result;
}

/// Which gyroscope BoreasSequence::gyro reads.
enum class GyroSource {
  kAuto,      ///< applanix/imu.csv when present, else imu/dmu_imu.csv
  kApplanix,  ///< applanix/imu.csv
  kDmu,       ///< imu/dmu_imu.csv with calib/T_applanix_dmu.txt
};

/// A Boreas-layout sequence folder: the sorted list of scans, the ground-truth radar poses (read
/// when open() finds them) and access to the gyroscopes. Immutable after open(); const member
/// functions are safe to call from several threads.
class BoreasSequence {
 public:
  /// Opens the sequence at `root`. Requires `root/radar/` holding at least one "<t>.png" (other
  /// files are ignored); reads applanix/radar_poses.csv when present. Throws Error: kMissing naming
  /// the missing folder; kFormat for a PNG whose name is not a time; kInconsistent for two PNGs of
  /// the same time; every error of read_radar_poses.
  static BoreasSequence open(const std::string& root) {
    namespace fs = std::filesystem;
    BoreasSequence seq;
    seq.root_ = fs::path(detail::absolute_path_text(root));
    std::error_code ec;
    if (!fs::is_directory(seq.root_, ec))
      throw Error(ErrorCode::kMissing, "sequence folder " + seq.root_.string() +
                                           " does not exist (expected " +
                                           (seq.root_ / "radar").string() + "/ inside it)");
    const fs::path radar = seq.root_ / "radar";
    if (!fs::is_directory(radar, ec))
      throw Error(ErrorCode::kMissing, "radar folder " + radar.string() +
                                           "/ does not exist; a Boreas sequence keeps its scans "
                                           "in radar/<microseconds>.png");
    std::vector<std::pair<std::int64_t, std::string>> scans;
    fs::directory_iterator it(radar, ec);
    if (ec) throw Error(ErrorCode::kIo, radar.string() + ": cannot list: " + ec.message());
    for (const fs::directory_iterator end; it != end; it.increment(ec)) {
      if (ec) throw Error(ErrorCode::kIo, radar.string() + ": cannot list: " + ec.message());
      std::error_code type_ec;
      if (it->path().extension() != ".png" || !it->is_regular_file(type_ec)) continue;
      scans.emplace_back(time_from_scan_file_name(it->path().string()), it->path().string());
    }
    if (ec) throw Error(ErrorCode::kIo, radar.string() + ": cannot list: " + ec.message());
    ensure(!scans.empty(), ErrorCode::kMissing,
           "radar folder " + radar.string() + "/ holds no <microseconds>.png scans");
    std::sort(scans.begin(), scans.end());
    for (std::size_t i = 1; i < scans.size(); ++i)
      ensure(scans[i].first != scans[i - 1].first, ErrorCode::kInconsistent,
             scans[i - 1].second + " and " + scans[i].second + " name the same time " +
                 std::to_string(scans[i].first));
    for (auto& s : scans) {
      seq.scan_times_.push_back(s.first);
      seq.scan_paths_.push_back(std::move(s.second));
    }
    seq.scan_pose_index_.assign(seq.scan_times_.size(), kNoPose);
    if (is_file(seq.poses_path())) {
      seq.poses_ = read_radar_poses(seq.poses_path());
      for (std::size_t i = 0; i < seq.scan_times_.size(); ++i) {
        const auto p = std::lower_bound(
            seq.poses_.begin(), seq.poses_.end(), seq.scan_times_[i],
            [](const RadarPoseRecord& r, std::int64_t t) { return r.time_us < t; });
        if (p != seq.poses_.end() && p->time_us == seq.scan_times_[i])
          seq.scan_pose_index_[i] = static_cast<std::size_t>(p - seq.poses_.begin());
      }
    }
    return seq;
  }

  /// The sequence folder (absolute).
  std::string root() const { return root_.string(); }
  /// Number of scans.
  std::size_t size() const { return scan_times_.size(); }
  /// [us, UTC] PNG-name time of every scan, strictly increasing.
  const std::vector<std::int64_t>& scan_times() const { return scan_times_; }
  /// Full path of scan i.
  const std::string& scan_path(std::size_t i) const {
    check_index(i);
    return scan_paths_[i];
  }
  /// Decodes scan i (errors of read_polar_png name its path).
  ScanImagef read_scan(std::size_t i, const PolarPngReadOptions& options = {}) const {
    return read_polar_png(scan_path(i), options);
  }
  /// [us] first and last scan time.
  TimeRange radar_time_range() const { return TimeRange{scan_times_.front(), scan_times_.back()}; }

  /// Paths of the optional files, whether present or not.
  std::string poses_path() const { return (root_ / "applanix" / "radar_poses.csv").string(); }
  std::string applanix_imu_path() const { return (root_ / "applanix" / "imu.csv").string(); }
  std::string dmu_imu_path() const { return (root_ / "imu" / "dmu_imu.csv").string(); }
  std::string dmu_calib_path() const { return (root_ / "calib" / "T_applanix_dmu.txt").string(); }

  /// True when applanix/radar_poses.csv existed when the sequence was opened (it was read then).
  bool has_poses() const { return !poses_.empty(); }
  /// All pose rows. Throws Error(kMissing) naming the file when the sequence has none.
  const std::vector<RadarPoseRecord>& poses() const {
    require_poses();
    return poses_;
  }
  /// [us] first and last pose time. Throws Error(kMissing) like poses().
  TimeRange poses_time_range() const {
    require_poses();
    return TimeRange{poses_.front().time_us, poses_.back().time_us};
  }
  /// True when scan i has a pose row of exactly its time.
  bool has_pose_at_scan(std::size_t i) const {
    check_index(i);
    return scan_pose_index_[i] != kNoPose;
  }
  /// The pose row whose GPSTime equals the PNG name of scan i. Throws Error(kMissing) naming the
  /// pose file when it is absent or has no row of that time.
  const RadarPoseRecord& pose_at_scan(std::size_t i) const {
    check_index(i);
    require_poses();
    if (scan_pose_index_[i] == kNoPose)
      throw Error(ErrorCode::kMissing, poses_path() + " has no row with GPSTime " +
                                           std::to_string(scan_times_[i]) + " (scan " +
                                           scan_paths_[i] + ")");
    return poses_[scan_pose_index_[i]];
  }
  /// Ground-truth planar motion T_prev_curr between scans i-1 and i (section 1), i >= 1.
  SE2d ground_truth_T_prev_curr(std::size_t i) const {
    ensure(i >= 1 && i < size(), ErrorCode::kInvalidArgument,
           "ground_truth_T_prev_curr needs 1 <= i < " + std::to_string(size()) + ", got " +
               std::to_string(i));
    return relative_se2(pose_at_scan(i - 1).T_enu_radar, pose_at_scan(i).T_enu_radar);
  }

  /// True when applanix/imu.csv exists.
  bool has_applanix_imu() const { return is_file(applanix_imu_path()); }
  /// True when imu/dmu_imu.csv exists (reading it also needs calib/T_applanix_dmu.txt).
  bool has_dmu_imu() const { return is_file(dmu_imu_path()); }
  /// True when some gyroscope file exists.
  bool has_gyro() const { return has_applanix_imu() || has_dmu_imu(); }
  /// Which file gyro(source) reads; kAuto prefers the Applanix IMU (a tactical-grade unit already
  /// in the applanix frame, no extrinsic needed) over the DMU. Throws Error(kMissing) naming the
  /// missing file(s).
  GyroSource resolve_gyro_source(GyroSource source = GyroSource::kAuto) const {
    if (source == GyroSource::kAuto) {
      if (has_applanix_imu()) return GyroSource::kApplanix;
      if (has_dmu_imu()) return GyroSource::kDmu;
      throw Error(ErrorCode::kMissing, "no gyroscope in the sequence: neither " +
                                           applanix_imu_path() + " nor " + dmu_imu_path() +
                                           " exists");
    }
    if (source == GyroSource::kApplanix)
      detail::require_file(applanix_imu_path(), "Applanix IMU file");
    if (source == GyroSource::kDmu) detail::require_file(dmu_imu_path(), "DMU IMU file");
    return source;
  }
  /// Reads the yaw rates [rad/s about radar z, down] of the chosen gyroscope (reads the file on
  /// every call; keep the result).
  ImuReadResult gyro(GyroSource source = GyroSource::kAuto,
                     const ImuReadOptions& options = {}) const {
    if (resolve_gyro_source(source) == GyroSource::kApplanix)
      return read_applanix_imu(applanix_imu_path(), options);
    return read_dmu_imu(dmu_imu_path(), dmu_calib_path(), options);
  }
  /// [us] first and last sample of gyro(source) (reads the file).
  TimeRange gyro_time_range(GyroSource source = GyroSource::kAuto) const {
    const ImuReadResult g = gyro(source);
    return TimeRange{g.samples.front().time_us, g.samples.back().time_us};
  }

  /// Summary of the folder for people and report files: which files exist, counts, time ranges
  /// [us] and gyro drop-outs. Reads the IMU files; an unreadable optional file is reported under
  /// "error" instead of throwing.
  nlohmann::json describe_json() const {
    nlohmann::json j;
    j["root"] = root();
    const TimeRange radar = radar_time_range();
    const auto range = [](const TimeRange& r) {
      return nlohmann::json{
          {"first_us", r.first_us}, {"last_us", r.last_us}, {"duration_s", r.duration_s()}};
    };
    j["radar"] = {{"folder", (root_ / "radar").string()}, {"scans", size()}};
    j["radar"].update(range(radar));
    j["poses"] = {{"path", poses_path()}, {"present", has_poses()}};
    if (has_poses()) {
      std::size_t matched = 0;
      for (std::size_t p : scan_pose_index_) matched += p != kNoPose;
      j["poses"]["rows"] = poses_.size();
      j["poses"]["scans_with_pose"] = matched;
      j["poses"].update(range(poses_time_range()));
    }
    const auto imu = [&](const std::string& path, bool present, GyroSource source) {
      nlohmann::json out = {{"path", path}, {"present", present}};
      if (!present) return out;
      try {
        const ImuReadResult g = gyro(source);
        out["samples"] = g.samples.size();
        out.update(range(TimeRange{g.samples.front().time_us, g.samples.back().time_us}));
        out["nominal_period_us"] = g.nominal_period_us;
        out["largest_interval_us"] = g.largest_interval_us;
        out["gaps"] = g.gaps.size();
      } catch (const Error& e) {
        out["error"] = e.what();
      }
      return out;
    };
    j["applanix_imu"] = imu(applanix_imu_path(), has_applanix_imu(), GyroSource::kApplanix);
    j["dmu_imu"] = imu(dmu_imu_path(), has_dmu_imu(), GyroSource::kDmu);
    j["dmu_imu"]["calib_path"] = dmu_calib_path();
    j["dmu_imu"]["calib_present"] = is_file(dmu_calib_path());
    j["gyro"] =
        has_gyro() ? (resolve_gyro_source() == GyroSource::kApplanix ? "applanix" : "dmu") : "none";
    return j;
  }
  /// describe_json() as indented JSON text.
  std::string describe() const { return describe_json().dump(2); }

 private:
  static constexpr std::size_t kNoPose = static_cast<std::size_t>(-1);

  BoreasSequence() = default;

  static bool is_file(const std::string& path) {
    std::error_code ec;
    return std::filesystem::is_regular_file(path, ec);
  }
  void check_index(std::size_t i) const {
    ensure(i < size(), ErrorCode::kInvalidArgument,
           "scan index " + std::to_string(i) + " out of range (sequence has " +
               std::to_string(size()) + " scans)");
  }
  void require_poses() const {
    if (poses_.empty())
      throw Error(ErrorCode::kMissing, "radar pose file " + poses_path() + " does not exist");
  }

  std::filesystem::path root_;
  std::vector<std::int64_t> scan_times_;
  std::vector<std::string> scan_paths_;
  std::vector<RadarPoseRecord> poses_;
  std::vector<std::size_t> scan_pose_index_;
};

}  // namespace drtr
