// drtr/io/odometry_file.hpp: the odometry file `odom.txt` (ARCHITECTURE.md, "File formats";
// Boreas odometry benchmark style).
//
// One line per scan, values separated by spaces:
//     <t_us> <T00 T01 T02 T03 T10 T11 T12 T13 T20 T21 T22 T23>
// t_us is the scan time (the PNG name) in integer microseconds, strictly increasing from line to
// line; the 12 values are the first three rows, row-major, of the 4x4 homogeneous radar pose
// T_first_k at that time in the radar frame of the first scan (x forward, y right, z down).
// A planar pose (theta, x, y) is written as rotation by theta about z, z translation 0:
//     cos -sin 0 x   sin cos 0 y   0 0 1 0.
// Numbers are written by std::to_chars (the shortest text that reads back to the same double,
// independent of the C locale), so write then read gives back the same bits.
//
// The reader accepts any run of spaces or tabs between values, CR LF line ends, and blank lines at
// the end of the file only. Every error is a drtr::Error whose message names the file and, for a
// line, "path:line:".
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/io/atomic_file.hpp"

namespace drtr {

/// One line of an odometry file.
struct OdometryRecord {
  std::int64_t time_us = 0;  ///< [us, UTC] scan time
  /// First three rows of the 4x4 pose T_first_k (rotation block, translation column [m]).
  Eigen::Matrix<double, 3, 4> T_first_k = Eigen::Matrix<double, 3, 4>::Identity();
};

/// A whole odometry file as planar poses.
struct PlanarOdometry {
  std::vector<std::int64_t> times_us;  ///< [us, UTC] strictly increasing
  std::vector<SE2d> T_first_k;         ///< planar pose of each scan in the first scan's frame
};

/// Options of read_odometry_file / read_planar_odometry_file.
struct OdometryReadOptions {
  /// Largest accepted max |R^T R - I| and |det R - 1| of a rotation block [-]. 1e-6 admits files
  /// written with 7 significant digits; drtr's own files are orthonormal to rounding (1e-15).
  double rotation_tolerance = 1e-6;
  /// Largest accepted |R02|, |R12|, |R20|, |R21|, |R22 - 1| [-] and |z| [m] when a record is
  /// taken as planar (planar_pose, read_planar_odometry_file).
  double planar_tolerance = 1e-6;
};

/// The 3x4 block of the 4x4 lift of a planar pose: rotation by theta about z, z = 0.
inline Eigen::Matrix<double, 3, 4> lift_to_3x4(const SE2d& T) {
  const double c = T.unit_complex()[0], s = T.unit_complex()[1];
  Eigen::Matrix<double, 3, 4> m;
  m << c, -s, 0.0, T.x(),  //
      s, c, 0.0, T.y(),    //
      0.0, 0.0, 1.0, 0.0;
  return m;
}

namespace detail {

inline void append_shortest(double v, std::string* out) {
  char buffer[32];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  // 32 characters hold every double's shortest form (at most 24), so ec is always success.
  (void)ec;
  out->append(buffer, end);
}

/// max |R^T R - I| and det R of the rotation block.
inline void rotation_defect(const Eigen::Matrix<double, 3, 4>& T, double* orthonormality,
                            double* det) {
  const Eigen::Matrix3d R = T.leftCols<3>();
  *orthonormality = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  *det = R.determinant();
}

/// Empty string when the record is planar to `tolerance`, else the reason.
inline std::string planar_defect(const Eigen::Matrix<double, 3, 4>& T, double tolerance) {
  const double off_axis = std::max({std::abs(T(0, 2)), std::abs(T(1, 2)), std::abs(T(2, 0)),
                                    std::abs(T(2, 1)), std::abs(T(2, 2) - 1.0)});
  // The negations make NaN fail the checks.
  if (!(off_axis <= tolerance))
    return "the rotation is not about z only (largest of |R02|, |R12|, |R20|, |R21|, |R22 - 1| "
           "is " + std::to_string(off_axis) + ")";
  if (!(std::abs(T(2, 3)) <= tolerance))
    return "the z translation is " + std::to_string(T(2, 3)) + " m, not 0";
  double orthonormality = 0.0, det = 0.0;
  rotation_defect(T, &orthonormality, &det);
  if (!(orthonormality <= tolerance) || !(std::abs(det - 1.0) <= tolerance))
    return "the rotation block is not a rotation (max |R^T R - I| = " +
           std::to_string(orthonormality) + ", det = " + std::to_string(det) + ")";
  return {};
}

inline SE2d planar_from_3x4(const Eigen::Matrix<double, 3, 4>& T) {
  return SE2d::from_unit_complex(SE2d::UnitComplex(T(0, 0), T(1, 0)),
                                 SE2d::Point(T(0, 3), T(1, 3)));
}

inline bool parse_finite_or_not(std::string_view text, double* value, bool* out_of_range) {
  *out_of_range = false;
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  if (text.empty()) return false;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), *value);
  if (end != text.data() + text.size()) return false;
  if (ec == std::errc::result_out_of_range) {
    *out_of_range = true;
    return true;
  }
  return ec == std::errc();
}

/// Splits one line of a text table (its newline removed; a trailing CR is dropped) into fields
/// separated by spaces or tabs; the first `capacity` go to `fields`. Returns how many there are.
inline std::size_t split_fields(std::string_view line, std::string_view* fields, std::size_t capacity) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  std::size_t count = 0;
  for (;;) {
    const std::size_t start = line.find_first_not_of(" \t");
    if (start == std::string_view::npos) break;
    line.remove_prefix(start);
    const std::size_t end = std::min(line.find_first_of(" \t"), line.size());
    if (count < capacity) fields[count] = line.substr(0, end);
    ++count;
    line.remove_prefix(end);
  }
  return count;
}

/// The finite number in field `token`, value number `index` (1-based) of the line `where`
/// ("file:line: "); throws Error kFormat when it is not a number, kNumerical when not finite.
inline double parse_finite_field(std::string_view token, const std::string& where, std::size_t index) {
  double value = 0.0;
  bool out_of_range = false;
  if (!parse_finite_or_not(token, &value, &out_of_range))
    throw Error(ErrorCode::kFormat,
                where + "value " + std::to_string(index) + " '" + std::string(token) + "' is not a number");
  if (out_of_range || !std::isfinite(value))
    throw Error(ErrorCode::kNumerical, where + "value " + std::to_string(index) + " '" + std::string(token) +
                                           "' is not finite; a finite number is required");
  return value;
}

}  // namespace detail

/// The planar pose of a record. Throws Error(kInconsistent) naming the record's time when it is not
/// planar to `tolerance` (see OdometryReadOptions::planar_tolerance) or its rotation block is not
/// a rotation, and Error(kNumerical) when it holds NaN or Inf.
inline SE2d planar_pose(const OdometryRecord& record, double tolerance = 1e-6) {
  ensure(record.T_first_k.allFinite(), ErrorCode::kNumerical,
         "odometry pose at time " + std::to_string(record.time_us) + " us is not finite");
  const std::string why = detail::planar_defect(record.T_first_k, tolerance);
  ensure(why.empty(), ErrorCode::kInconsistent,
         "odometry pose at time " + std::to_string(record.time_us) + " us is not planar: " + why);
  return detail::planar_from_3x4(record.T_first_k);
}

/// The text of an odometry file: line k holds times_us[k] and lift_to_3x4(T_first_k[k]).
/// Throws Error naming `name` (used in messages only): kInvalidArgument when the input is empty or
/// the sizes differ, kInconsistent when the times do not strictly increase, kNumerical for a
/// non-finite pose. The reader accepts everything this writes.
inline std::string format_odometry(const std::vector<std::int64_t>& times_us,
                                   const std::vector<SE2d>& T_first_k,
                                   const std::string& name = "odometry file") {
  ensure(!times_us.empty(), ErrorCode::kInvalidArgument,
         name + ": no poses to write (an odometry file has one line per scan)");
  ensure(times_us.size() == T_first_k.size(), ErrorCode::kInvalidArgument,
         name + ": " + std::to_string(times_us.size()) + " times but " +
             std::to_string(T_first_k.size()) + " poses");
  std::string out;
  out.reserve(times_us.size() * 200);
  for (std::size_t k = 0; k < times_us.size(); ++k) {
    if (k > 0)
      ensure(times_us[k] > times_us[k - 1], ErrorCode::kInconsistent,
             name + ": time " + std::to_string(times_us[k]) + " us of pose " + std::to_string(k) +
                 " is not after " + std::to_string(times_us[k - 1]) +
                 " us; times must strictly increase");
    const Eigen::Matrix<double, 3, 4> m = lift_to_3x4(T_first_k[k]);
    ensure(m.allFinite(), ErrorCode::kNumerical,
           name + ": pose " + std::to_string(k) + " (time " + std::to_string(times_us[k]) +
               " us) is not finite");
    out += std::to_string(times_us[k]);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        out += ' ';
        detail::append_shortest(m(r, c), &out);
      }
    out += '\n';
  }
  return out;
}

/// Writes an odometry file at `path` atomically (complete or absent, never half written).
/// Throws Error like format_odometry (naming the path) and kIo when the file cannot be written
/// (e.g. the folder does not exist); then nothing is left at `path`.
inline void write_odometry_file(const std::string& path, const std::vector<std::int64_t>& times_us,
                                const std::vector<SE2d>& T_first_k) {
  write_file_atomically(path, format_odometry(times_us, T_first_k, path));
}

/// Parses the text of an odometry file; `name` (the file's path) prefixes every message.
/// Throws Error like read_odometry_file.
inline std::vector<OdometryRecord> parse_odometry(std::string_view text, const std::string& name,
                                                  const OdometryReadOptions& options = {}) {
  std::vector<OdometryRecord> records;
  std::string_view tokens[14];
  int line_number = 0;
  int blank_line = 0;
  int previous_line = 0;
  while (!text.empty()) {
    const std::size_t newline = text.find('\n');
    std::string_view line = text.substr(0, newline);
    text.remove_prefix(newline == std::string_view::npos ? text.size() : newline + 1);
    ++line_number;
    const std::string where = name + ":" + std::to_string(line_number) + ": ";
    const std::size_t count = detail::split_fields(line, tokens, 14);
    if (count == 0) {
      if (blank_line == 0) blank_line = line_number;
      continue;
    }
    if (blank_line != 0)
      throw Error(ErrorCode::kFormat,
                  name + ":" + std::to_string(blank_line) + ": blank line between data lines");
    if (count != 13)
      throw Error(count < 13 ? ErrorCode::kTruncated : ErrorCode::kFormat,
                  where + "line has " + std::to_string(count) +
                      " values, expected 13 (<t_us> and the 12 values of the first three rows of "
                      "T_first_k)");
    OdometryRecord record;
    {
      const std::string_view t = tokens[0];
      const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), record.time_us);
      if (ec != std::errc() || end != t.data() + t.size())
        throw Error(ErrorCode::kFormat, where + "time '" + std::string(t) +
                                            "' is not an integer number of microseconds");
    }
    for (int v = 0; v < 12; ++v)
      record.T_first_k(v / 4, v % 4) = detail::parse_finite_field(tokens[v + 1], where, static_cast<std::size_t>(v + 1));
    if (!records.empty() && record.time_us <= records.back().time_us)
      throw Error(ErrorCode::kInconsistent,
                  where + "time " + std::to_string(record.time_us) +
                      " us is not after the previous line's " +
                      std::to_string(records.back().time_us) + " us (line " +
                      std::to_string(previous_line) + "); times must strictly increase");
    double orthonormality = 0.0, det = 0.0;
    detail::rotation_defect(record.T_first_k, &orthonormality, &det);
    if (!(orthonormality <= options.rotation_tolerance) ||
        !(std::abs(det - 1.0) <= options.rotation_tolerance))
      throw Error(ErrorCode::kNumerical,
                  where + "the rotation block is not a rotation (max |R^T R - I| = " +
                      std::to_string(orthonormality) + ", det = " + std::to_string(det) +
                      "; tolerance " + std::to_string(options.rotation_tolerance) + ")");
    records.push_back(record);
    previous_line = line_number;
  }
  ensure(!records.empty(), ErrorCode::kMissing,
         name + ": odometry file is empty; expected one line '<t_us> <12 values>' per scan");
  return records;
}

/// Reads an odometry file. Throws Error naming the file and the line: kMissing (no such file, or
/// no data line), kIo (unreadable), kTruncated (fewer than 13 values), kFormat (more than 13
/// values, a time that is not an integer, a value that is not a number, a blank line between
/// data lines), kNumerical (NaN or Inf, a rotation block that is not orthonormal with det +1 to
/// options.rotation_tolerance), kInconsistent (a time not after the previous line's).
inline std::vector<OdometryRecord> read_odometry_file(const std::string& path,
                                                      const OdometryReadOptions& options = {}) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw Error(ErrorCode::kMissing, "odometry file " + path + " does not exist (or is not a file)");
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  return parse_odometry(
      std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), path, options);
}

/// Reads an odometry file and takes every record as planar (planar_pose). Throws Error like
/// read_odometry_file, and kInconsistent naming the file and line of a record that is not planar
/// to options.planar_tolerance.
inline PlanarOdometry read_planar_odometry_file(const std::string& path,
                                                const OdometryReadOptions& options = {}) {
  const std::vector<OdometryRecord> records = read_odometry_file(path, options);
  PlanarOdometry out;
  out.times_us.reserve(records.size());
  out.T_first_k.reserve(records.size());
  for (std::size_t k = 0; k < records.size(); ++k) {
    const std::string why = detail::planar_defect(records[k].T_first_k, options.planar_tolerance);
    // Blank lines are only allowed at the end, so record k sits on line k + 1.
    ensure(why.empty(), ErrorCode::kInconsistent,
           path + ":" + std::to_string(k + 1) + ": pose is not planar: " + why);
    out.times_us.push_back(records[k].time_us);
    out.T_first_k.push_back(detail::planar_from_3x4(records[k].T_first_k));
  }
  return out;
}

}  // namespace drtr
