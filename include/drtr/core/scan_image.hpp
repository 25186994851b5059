// drtr/core/scan_image.hpp: one polar radar scan, as decoded from a file or a stream or simulated.
//
// N azimuth rows by M range bins of intensities, with per-azimuth time [us, UTC], encoder count,
// angle [rad] and chirp/valid flags, the parameters of the sensor that made it, and which
// azimuth's time names the scan (its name time: the key of the scan in a dataset's files, ground
// truth and every drtr output).
// Frames (ALGORITHMS.md section 0): radar x forward, y right, z down; azimuth alpha grows clockwise
// seen from above, from +x toward +y; a return at (alpha, r) lies at (r cos alpha, r sin alpha).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/sensor_traits.hpp"

namespace drtr {

template <typename Scalar>
using ImageX = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Radians of encoder count `count` for a sensor with `encoder_size` counts per revolution.
template <typename Scalar>
Scalar encoder_to_angle(int count, int encoder_size) {
  return static_cast<Scalar>(2.0 * M_PI * static_cast<double>(count) / encoder_size);
}

template <typename Scalar>
struct ScanImage {
  SensorParameters sensor;             ///< the sensor model that made the scan
  ImageX<Scalar> intensity;            ///< N x M intensities (raw units of the sensor, 0-255 for 8-bit)
  std::vector<std::int64_t> time_us;   ///< [us, UTC] time of each azimuth
  std::vector<std::uint16_t> encoder;  ///< encoder count of each azimuth
  std::vector<Scalar> angle;           ///< [rad] alpha_n = 2 pi encoder_n / encoder_size
  /// 1 on up-chirp azimuths (byte 10 == 255, Boreas devkit convention), 0 on down-chirp ones.
  /// For sensors without alternating chirps every entry is 1.
  std::vector<std::uint8_t> up_chirp;
  /// 1 on valid azimuths. Sensors whose byte 10 is a valid flag set it from that byte; chirp
  /// sensors mark every decoded azimuth valid.
  std::vector<std::uint8_t> valid;
  /// Which azimuth's time is the scan's name time (ALGORITHMS.md section 1), set by whoever made
  /// the scan: the decoders from the file name (or the dataset reader from the folder), the
  /// simulator from its options. Default: the first azimuth.
  ScanNaming naming = ScanNaming::kFirstAzimuth;

  int azimuths() const { return static_cast<int>(intensity.rows()); }
  int bins() const { return static_cast<int>(intensity.cols()); }

  /// [m] centre range of bin m.
  Scalar range_of_bin(Scalar m) const {
    return static_cast<Scalar>(sensor.range_of_bin(static_cast<double>(m)));
  }

  /// Allocates an N x M scan of zeros with uniformly spaced encoder counts starting at 0, up-chirp
  /// and valid flags set, and times left at 0.
  static ScanImage zeros(const SensorParameters& sensor, int azimuths, int bins) {
    ensure(azimuths > 0 && bins > 0, ErrorCode::kInvalidArgument,
           "a scan needs at least one azimuth and one bin");
    ScanImage scan;
    scan.sensor = sensor;
    scan.intensity = ImageX<Scalar>::Zero(azimuths, bins);
    scan.time_us.assign(azimuths, 0);
    scan.encoder.resize(azimuths);
    scan.angle.resize(azimuths);
    for (int n = 0; n < azimuths; ++n) {
      scan.encoder[n] = static_cast<std::uint16_t>(
          (static_cast<long long>(n) * sensor.encoder_size) / azimuths);
      scan.angle[n] = encoder_to_angle<Scalar>(scan.encoder[n], sensor.encoder_size);
    }
    scan.up_chirp.assign(azimuths, 1);
    scan.valid.assign(azimuths, 1);
    return scan;
  }

  /// Checks that the per-azimuth arrays match the image, times strictly increase, encoder counts
  /// are within the encoder and increase (at most one wrap), and intensities are finite.
  /// Throws Error naming `what` (a file name, say) and the first problem found.
  void validate(const std::string& what = "scan") const {
    const auto n = static_cast<std::size_t>(azimuths());
    ensure(n > 0 && bins() > 0, ErrorCode::kInconsistent, what + ": scan has no azimuths or bins");
    ensure(time_us.size() == n && encoder.size() == n && angle.size() == n &&
               up_chirp.size() == n && valid.size() == n,
           ErrorCode::kInconsistent,
           what + ": per-azimuth arrays do not have one entry per image row (" + std::to_string(n) +
               ")");
    // Plain branches: the messages are built only when something is wrong.
    int wraps = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (encoder[i] >= sensor.encoder_size)
        throw Error(ErrorCode::kInconsistent,
                    what + ": azimuth " + std::to_string(i) + " has encoder count " +
                        std::to_string(encoder[i]) + ", beyond the " + sensor.name +
                        " encoder size " + std::to_string(sensor.encoder_size));
      if (i == 0) continue;
      if (time_us[i] <= time_us[i - 1])
        throw Error(ErrorCode::kInconsistent,
                    what + ": azimuth times are not increasing at row " + std::to_string(i) +
                        " (" + std::to_string(time_us[i - 1]) + " us then " +
                        std::to_string(time_us[i]) + " us)");
      if (encoder[i] <= encoder[i - 1]) ++wraps;
    }
    ensure(wraps <= 1, ErrorCode::kInconsistent,
           what + ": encoder counts go backwards " + std::to_string(wraps) +
               " times; a scan covers at most one revolution");
    // x * 0 is 0 for every finite x and NaN for NaN and Inf: one vectorised sum checks them all
    // (allFinite() compares element by element, several times slower on a 1.5 M-bin scan).
    ensure(intensity.size() == 0 || (intensity.array() * Scalar(0)).sum() == Scalar(0),
           ErrorCode::kNumerical, what + ": intensities contain NaN or Inf");
  }

  /// [us, UTC] the scan's name time: the time of the azimuth `naming` says (the file name of a
  /// dataset scan, the key of its ground truth, and the time drtr reports the scan at).
  std::int64_t name_time() const { return name_time(naming); }

  /// [us, UTC] the time the scan would be named by under `convention`: row 0 for the first
  /// azimuth, row floor(N/2)-1 for mid-scan (row 0 for a single-azimuth scan).
  std::int64_t name_time(ScanNaming convention) const {
    if (time_us.empty()) return 0;
    return time_us[name_row(convention)];
  }

  /// The row whose time names the scan under `convention` (see name_time).
  std::size_t name_row(ScanNaming convention) const {
    if (convention == ScanNaming::kFirstAzimuth) return 0;
    return time_us.size() / 2 >= 1 ? time_us.size() / 2 - 1 : 0;
  }

  template <typename Other>
  ScanImage<Other> cast() const {
    ScanImage<Other> out;
    out.sensor = sensor;
    out.intensity = intensity.template cast<Other>();
    out.time_us = time_us;
    out.encoder = encoder;
    out.angle.assign(angle.begin(), angle.end());
    out.up_chirp = up_chirp;
    out.valid = valid;
    out.naming = naming;
    return out;
  }
};

using ScanImagef = ScanImage<float>;
using ScanImaged = ScanImage<double>;

}  // namespace drtr
