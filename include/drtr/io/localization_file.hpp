// drtr/io/localization_file.hpp: the localization file `loc.txt` of `drtr repeat`
// (ARCHITECTURE.md, "File formats"; ALGORITHMS.md section 4, output per live frame; Boreas
// localization benchmark style).
//
// One line per live frame, values separated by spaces:
//     <live_us> <ref_us> <12 values: T00 .. T23> [36 values: I00 I01 .. I55]
// live_us is the live scan time, strictly increasing from line to line; ref_us is the teach scan
// time of the reference submap vertex (any order: the vertex changes along the path). Both are
// integer microseconds. The 12 values are the first three rows, row-major, of the 4x4 pose
// T_ref_live of the live radar in the reference vertex's radar frame; a planar pose is lifted as
// in odometry_file.hpp (rotation about z, z translation 0).
// The optional 36 values are the 6x6 inverse covariance (information matrix), row-major, over the
// SE(3) tangent (x, y, z, rx, ry, rz). drtr estimates SE(2), so its 3x3 information over
// (x, y, theta) fills rows/columns 0, 1 and 5 (theta is rz); every other entry is 0: z, rx and ry
// are unobserved (zero information). A file has the 36 values on every line or on none, so a line
// has 14 or 50 values.
// Numbers are written by std::to_chars (shortest text that reads back to the same double), so
// write then read gives back the same bits.
//
// The reader accepts any run of spaces or tabs between values, CR LF line ends, and blank lines at
// the end of the file only. Every error is a drtr::Error whose message names the file and, for a
// line, "path:line:".
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/io/atomic_file.hpp"
#include "drtr/io/odometry_file.hpp"

namespace drtr {

/// One line of a localization file.
struct LocalizationRecord {
  std::int64_t live_us = 0;  ///< [us, UTC] live scan time
  std::int64_t ref_us = 0;   ///< [us, UTC] teach scan time of the reference submap vertex
  SE2d T_ref_live;           ///< live radar pose in the reference vertex's radar frame
  /// Inverse covariance of T_ref_live over the SE(2) tangent (x [m], y [m], theta [rad]), symmetric;
  /// absent when the file has no 36 information values.
  std::optional<Eigen::Matrix3d> information;
};

/// Options of read_localization_file / parse_localization.
struct LocalizationReadOptions {
  /// Largest accepted max |R^T R - I| and |det R - 1| of a rotation block [-] (as
  /// OdometryReadOptions::rotation_tolerance).
  double rotation_tolerance = 1e-6;
  /// Largest accepted |R02|, |R12|, |R20|, |R21|, |R22 - 1| [-] and |z| [m] of a pose, which must be
  /// planar (as OdometryReadOptions::planar_tolerance).
  double planar_tolerance = 1e-6;
  /// Largest accepted |entry| outside rows/columns 0, 1, 5 of the 6x6 information and
  /// |I_ij - I_ji| of its planar 3x3 block, relative to the largest |entry| of that block [-].
  /// The writer checks symmetry with the default.
  double information_tolerance = 1e-9;
};

namespace detail {
/// Rows/columns of the 6x6 SE(3)-tangent information (x, y, z, rx, ry, rz) that hold the planar
/// (x, y, theta) ones.
inline constexpr int kPlanarInSe3[3] = {0, 1, 5};
inline constexpr bool is_planar_in_se3(int i) {
  return i == kPlanarInSe3[0] || i == kPlanarInSe3[1] || i == kPlanarInSe3[2];
}

/// Empty string when `information` is symmetric to `tolerance` relative to its largest |entry|,
/// else the reason.
inline std::string asymmetry_defect(const Eigen::Matrix3d& information, double tolerance) {
  const double scale = information.cwiseAbs().maxCoeff();
  const double asymmetry = (information - information.transpose()).cwiseAbs().maxCoeff();
  if (asymmetry <= tolerance * scale) return {};
  return "the information matrix is not symmetric (max |I_ij - I_ji| = " +
         std::to_string(asymmetry) + ", largest |I_ij| = " + std::to_string(scale) + ")";
}
}  // namespace detail

/// The 6x6 information over the SE(3) tangent (x, y, z, rx, ry, rz) of a planar 3x3 information
/// over (x, y, theta): the 3x3 at rows/columns 0, 1, 5, zeros (unobserved) elsewhere.
inline Eigen::Matrix<double, 6, 6> lift_information_to_6x6(const Eigen::Matrix3d& information) {
  Eigen::Matrix<double, 6, 6> m = Eigen::Matrix<double, 6, 6>::Zero();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      m(detail::kPlanarInSe3[r], detail::kPlanarInSe3[c]) = information(r, c);
  return m;
}

/// The text of a localization file: one line per record, in order. Throws Error naming `name`
/// (used in messages only): kInvalidArgument when `records` is empty, kInconsistent when the live
/// times do not strictly increase, when some records have an information matrix and others not,
/// or when an information matrix is not symmetric (LocalizationReadOptions::information_tolerance),
/// kNumerical for a non-finite pose or information matrix. The reader accepts everything this
/// writes.
inline std::string format_localization(const std::vector<LocalizationRecord>& records,
                                       const std::string& name = "localization file") {
  ensure(!records.empty(), ErrorCode::kInvalidArgument,
         name + ": no records to write (a localization file has one line per live frame)");
  const bool with_information = records.front().information.has_value();
  const double tolerance = LocalizationReadOptions{}.information_tolerance;
  std::string out;
  out.reserve(records.size() * (with_information ? 600 : 220));
  for (std::size_t k = 0; k < records.size(); ++k) {
    const LocalizationRecord& record = records[k];
    const std::string which =
        name + ": record " + std::to_string(k) + " (live time " + std::to_string(record.live_us) +
        " us)";
    if (k > 0)
      ensure(record.live_us > records[k - 1].live_us, ErrorCode::kInconsistent,
             which + " is not after " + std::to_string(records[k - 1].live_us) +
                 " us; live times must strictly increase");
    ensure(record.information.has_value() == with_information, ErrorCode::kInconsistent,
           which + (with_information ? " has no information matrix but record 0 has one"
                                     : " has an information matrix but record 0 has none") +
               "; all records of a file must have one or none");
    const Eigen::Matrix<double, 3, 4> m = lift_to_3x4(record.T_ref_live);
    ensure(m.allFinite(), ErrorCode::kNumerical, which + ": the pose is not finite");
    out += std::to_string(record.live_us);
    out += ' ';
    out += std::to_string(record.ref_us);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        out += ' ';
        detail::append_shortest(m(r, c), &out);
      }
    if (with_information) {
      const Eigen::Matrix3d& information = *record.information;
      ensure(information.allFinite(), ErrorCode::kNumerical,
             which + ": the information matrix is not finite");
      const std::string why = detail::asymmetry_defect(information, tolerance);
      ensure(why.empty(), ErrorCode::kInconsistent, which + ": " + why);
      const Eigen::Matrix<double, 6, 6> m6 = lift_information_to_6x6(information);
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c < 6; ++c) {
          out += ' ';
          detail::append_shortest(m6(r, c), &out);
        }
    }
    out += '\n';
  }
  return out;
}

/// Writes a localization file at `path` atomically (complete or absent, never half written).
/// Throws Error like format_localization (naming the path) and kIo when the file cannot be written
/// (e.g. the folder does not exist); then nothing is left at `path`.
inline void write_localization_file(const std::string& path,
                                    const std::vector<LocalizationRecord>& records) {
  write_file_atomically(path, format_localization(records, path));
}

/// Parses the text of a localization file; `name` (the file's path) prefixes every message.
/// Throws Error like read_localization_file.
inline std::vector<LocalizationRecord> parse_localization(
    std::string_view text, const std::string& name, const LocalizationReadOptions& options = {}) {
  constexpr std::size_t kWithout = 14, kWith = 50;
  std::vector<LocalizationRecord> records;
  std::string_view tokens[kWith];
  int line_number = 0;
  int blank_line = 0;
  int previous_line = 0;
  std::size_t file_count = 0;  // values per line of this file: that of its first line
  while (!text.empty()) {
    const std::size_t newline = text.find('\n');
    std::string_view line = text.substr(0, newline);
    text.remove_prefix(newline == std::string_view::npos ? text.size() : newline + 1);
    ++line_number;
    const std::string where = name + ":" + std::to_string(line_number) + ": ";
    const std::size_t count = detail::split_fields(line, tokens, kWith);
    if (count == 0) {
      if (blank_line == 0) blank_line = line_number;
      continue;
    }
    if (blank_line != 0)
      throw Error(ErrorCode::kFormat,
                  name + ":" + std::to_string(blank_line) + ": blank line between data lines");
    if (count != kWithout && count != kWith)
      throw Error(count < kWithout ? ErrorCode::kTruncated : ErrorCode::kFormat,
                  where + "line has " + std::to_string(count) +
                      " values, expected 14 (<live_us> <ref_us> and the 12 values of the first "
                      "three rows of T_ref_live) or 50 (and the 36 values of the 6x6 inverse "
                      "covariance)");
    // Blank lines are only allowed at the end, so the first data line is line 1.
    if (file_count == 0) file_count = count;
    if (count != file_count)
      throw Error(ErrorCode::kInconsistent,
                  where + "line has " + std::to_string(count) + " values but line 1 has " +
                      std::to_string(file_count) +
                      "; all lines must have the 36 inverse covariance values or none");
    LocalizationRecord record;
    const char* const time_names[2] = {"live time", "reference time"};
    std::int64_t* const times[2] = {&record.live_us, &record.ref_us};
    for (int i = 0; i < 2; ++i) {
      const std::string_view t = tokens[i];
      const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), *times[i]);
      if (ec != std::errc() || end != t.data() + t.size())
        throw Error(ErrorCode::kFormat, where + time_names[i] + " '" + std::string(t) +
                                            "' is not an integer number of microseconds");
    }
    double values[kWith - 2];
    for (std::size_t v = 0; v + 2 < count; ++v) values[v] = detail::parse_finite_field(tokens[v + 2], where, v + 3);
    if (!records.empty() && record.live_us <= records.back().live_us)
      throw Error(ErrorCode::kInconsistent,
                  where + "live time " + std::to_string(record.live_us) +
                      " us is not after the previous line's " +
                      std::to_string(records.back().live_us) + " us (line " +
                      std::to_string(previous_line) + "); live times must strictly increase");
    Eigen::Matrix<double, 3, 4> T;
    for (int v = 0; v < 12; ++v) T(v / 4, v % 4) = values[v];
    double orthonormality = 0.0, det = 0.0;
    detail::rotation_defect(T, &orthonormality, &det);
    if (!(orthonormality <= options.rotation_tolerance) ||
        !(std::abs(det - 1.0) <= options.rotation_tolerance))
      throw Error(ErrorCode::kNumerical,
                  where + "the rotation block is not a rotation (max |R^T R - I| = " +
                      std::to_string(orthonormality) + ", det = " + std::to_string(det) +
                      "; tolerance " + std::to_string(options.rotation_tolerance) + ")");
    const std::string why = detail::planar_defect(T, options.planar_tolerance);
    if (!why.empty()) throw Error(ErrorCode::kInconsistent, where + "pose is not planar: " + why);
    record.T_ref_live = detail::planar_from_3x4(T);
    if (count == kWith) {
      Eigen::Matrix<double, 6, 6> m6;
      for (int v = 0; v < 36; ++v) m6(v / 6, v % 6) = values[12 + v];
      Eigen::Matrix3d information;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          information(r, c) = m6(detail::kPlanarInSe3[r], detail::kPlanarInSe3[c]);
      const double limit = options.information_tolerance * information.cwiseAbs().maxCoeff();
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c < 6; ++c) {
          if (!(detail::is_planar_in_se3(r) && detail::is_planar_in_se3(c)) && !(std::abs(m6(r, c)) <= limit))
            throw Error(ErrorCode::kInconsistent,
                        where + "inverse covariance entry (" + std::to_string(r) + ", " +
                            std::to_string(c) + ") (value " + std::to_string(15 + 6 * r + c) +
                            ") is " + std::to_string(m6(r, c)) +
                            ", not 0; a planar localization has information only in rows and "
                            "columns 0, 1, 5 (x, y, rz)");
        }
      const std::string asymmetric =
          detail::asymmetry_defect(information, options.information_tolerance);
      if (!asymmetric.empty()) throw Error(ErrorCode::kInconsistent, where + asymmetric);
      record.information = information;
    }
    records.push_back(record);
    previous_line = line_number;
  }
  ensure(!records.empty(), ErrorCode::kMissing,
         name + ": localization file is empty; expected one line '<live_us> <ref_us> <12 values> "
                "[36 values]' per live frame");
  return records;
}

/// Reads a localization file. Throws Error naming the file and the line: kMissing (no such file,
/// or no data line), kIo (unreadable), kTruncated (fewer than 14 values), kFormat (another count
/// than 14 or 50, a time that is not an integer, a value that is not a number, a blank line
/// between data lines), kNumerical (NaN or Inf, a rotation block that is not orthonormal with
/// det +1 to options.rotation_tolerance), kInconsistent (a live time not after the previous
/// line's, a line with 14 values in a file of 50 or the reverse, a pose that is not planar to
/// options.planar_tolerance, an inverse covariance with nonzero entries outside rows/columns
/// 0, 1, 5 or not symmetric, to options.information_tolerance).
inline std::vector<LocalizationRecord> read_localization_file(
    const std::string& path, const LocalizationReadOptions& options = {}) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw Error(ErrorCode::kMissing,
                "localization file " + path + " does not exist (or is not a file)");
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  return parse_localization(
      std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), path, options);
}

}  // namespace drtr
