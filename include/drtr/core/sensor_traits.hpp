// drtr/core/sensor_traits.hpp: the Navtech sensor models drtr supports, with every constant of
// ALGORITHMS.md section 1 (table) and section 0 (range offsets) in one place.
//
// Each model is a traits struct of constexpr members (for code that knows its sensor at compile
// time); SensorParameters is the same data as a runtime value, carried by every ScanImage.
// Nothing outside this header may hard-code a sensor number.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "drtr/core/error.hpp"

namespace drtr {

/// What byte 10 of a polar PNG row (and the chirp field of a scan) means for a sensor.
enum class AzimuthFlag {
  kValid,  ///< 255 = valid azimuth (Boreas before 2021-09-21, Oxford)
  kChirp,  ///< 255 = up-chirp, 0 = down-chirp (Boreas-RT RAS6 firmware with alternating chirps)
};

/// How a polar PNG file is named: by the time of its mid-scan row floor(N/2)-1 (Boreas) or of
/// its first row (Oxford and most other datasets).
enum class ScanNaming { kMidScan, kFirstAzimuth };

/// Runtime description of a sensor model. Units in each field's comment.
struct SensorParameters {
  const char* name;              ///< canonical model name, e.g. "RAS6"
  double range_resolution;       ///< [m] per range bin
  int bins;                      ///< range bins per azimuth
  int encoder_size;              ///< encoder counts per revolution
  int azimuths;                  ///< azimuths per revolution
  double rotation_hz;            ///< [Hz] revolutions per second
  bool alternating_chirp;        ///< true when successive azimuths alternate up/down chirps
  double range_offset;           ///< [m] r_m = (m + 0.5) * range_resolution + range_offset
  AzimuthFlag azimuth_flag;      ///< meaning of byte 10 of a polar PNG row
  ScanNaming naming;             ///< how the dataset that uses this sensor names its PNG files
  double min_range;              ///< [m] nearest range used by the odometry (section 2)
  double max_range;              ///< [m] farthest range used by the odometry (section 2)
  int fft_bits;                  ///< bit width the radar streams its FFT bins with (8 or 16)
  double doppler_kappa;          ///< firmware factor kappa of the Doppler constant beta (section 2)

  /// [m] centre range of bin m (section 0).
  double range_of_bin(double m) const { return (m + 0.5) * range_resolution + range_offset; }
  /// Fractional bin index whose centre is at range r [m]; inverse of range_of_bin.
  double bin_of_range(double r) const { return (r - range_offset) / range_resolution - 0.5; }
  /// [s] nominal time of one revolution.
  double scan_period() const { return 1.0 / rotation_hz; }
};

// Doppler constant of section 2: beta = kappa * (f_t + df/2) / (df * f_m), in seconds.
struct DopplerConstants {
  static constexpr double kCarrierHz = 76.04e9;        ///< f_t
  static constexpr double kSweepBandwidthHz = 893e6;   ///< df
  static constexpr double kSweepRateHz = 1600.0;       ///< f_m
  /// beta [s] for a firmware factor kappa.
  static constexpr double beta(double kappa) {
    return kappa * (kCarrierHz + kSweepBandwidthHz / 2.0) / (kSweepBandwidthHz * kSweepRateHz);
  }
};

/// Navtech RAS6 as on Boreas-RT (and Boreas after 2021-09-21): alternating chirps.
struct RAS6 {
  static constexpr const char* kName = "RAS6";
  static constexpr double kRangeResolution = 0.04381;
  static constexpr int kBins = 6848;
  static constexpr int kEncoderSize = 5600;
  static constexpr int kAzimuths = 400;
  static constexpr double kRotationHz = 4.0;
  static constexpr bool kAlternatingChirp = true;
  static constexpr double kRangeOffset = -0.31;
  static constexpr AzimuthFlag kAzimuthFlag = AzimuthFlag::kChirp;
  static constexpr ScanNaming kNaming = ScanNaming::kMidScan;
  static constexpr double kMinRange = 4.0;
  static constexpr double kMaxRange = 70.0;
  static constexpr int kFftBits = 8;
  static constexpr double kDopplerKappa = 0.944;
};

/// Navtech RAS3 as on the Clearpath Warthog (high-resolution mode, about 69 m): no Doppler.
struct RAS3 {
  static constexpr const char* kName = "RAS3";
  static constexpr double kRangeResolution = 0.040308;
  static constexpr int kBins = 1712;
  static constexpr int kEncoderSize = 16000;
  static constexpr int kAzimuths = 400;
  static constexpr double kRotationHz = 4.0;
  static constexpr bool kAlternatingChirp = false;
  static constexpr double kRangeOffset = -0.32;
  static constexpr AzimuthFlag kAzimuthFlag = AzimuthFlag::kValid;
  static constexpr ScanNaming kNaming = ScanNaming::kFirstAzimuth;
  static constexpr double kMinRange = 2.5;
  static constexpr double kMaxRange = 68.0;
  static constexpr int kFftBits = 16;
  static constexpr double kDopplerKappa = 0.944;
};

/// Navtech CIR204-H as on Boreas before 2021-09-21 (legacy, no Doppler).
struct CIR204H {
  static constexpr const char* kName = "CIR204-H";
  static constexpr double kRangeResolution = 0.0596;
  static constexpr int kBins = 3360;
  static constexpr int kEncoderSize = 5600;
  static constexpr int kAzimuths = 400;
  static constexpr double kRotationHz = 4.0;
  static constexpr bool kAlternatingChirp = false;
  // The specification gives no offset for the legacy sensors; 0 until a recording says otherwise.
  static constexpr double kRangeOffset = 0.0;
  static constexpr AzimuthFlag kAzimuthFlag = AzimuthFlag::kValid;
  static constexpr ScanNaming kNaming = ScanNaming::kMidScan;
  static constexpr double kMinRange = 4.0;
  static constexpr double kMaxRange = 120.0;
  static constexpr int kFftBits = 8;
  static constexpr double kDopplerKappa = 0.80;
};

/// Navtech CTS350-X as on the Oxford Radar RobotCar dataset (no Doppler).
struct CTS350X {
  static constexpr const char* kName = "CTS350-X";
  static constexpr double kRangeResolution = 0.0438;
  static constexpr int kBins = 3768;
  static constexpr int kEncoderSize = 5600;
  static constexpr int kAzimuths = 400;
  static constexpr double kRotationHz = 4.0;
  static constexpr bool kAlternatingChirp = false;
  static constexpr double kRangeOffset = 0.0;
  static constexpr AzimuthFlag kAzimuthFlag = AzimuthFlag::kValid;
  static constexpr ScanNaming kNaming = ScanNaming::kFirstAzimuth;
  static constexpr double kMinRange = 4.0;
  static constexpr double kMaxRange = 120.0;
  static constexpr int kFftBits = 8;
  static constexpr double kDopplerKappa = 0.80;
};

/// The runtime parameters of a traits struct.
template <typename Traits>
constexpr SensorParameters sensor_parameters() {
  return SensorParameters{Traits::kName,       Traits::kRangeResolution, Traits::kBins,
                          Traits::kEncoderSize, Traits::kAzimuths,       Traits::kRotationHz,
                          Traits::kAlternatingChirp, Traits::kRangeOffset, Traits::kAzimuthFlag,
                          Traits::kNaming,     Traits::kMinRange,        Traits::kMaxRange,
                          Traits::kFftBits,    Traits::kDopplerKappa};
}

/// Every supported model, in the order of the table of ALGORITHMS.md section 1.
inline const std::array<SensorParameters, 4>& all_sensors() {
  static const std::array<SensorParameters, 4> sensors = {
      sensor_parameters<RAS6>(), sensor_parameters<RAS3>(), sensor_parameters<CIR204H>(),
      sensor_parameters<CTS350X>()};
  return sensors;
}

namespace detail {
inline std::string normalise_sensor_name(const std::string& name) {
  std::string out;
  for (char c : name) {
    if (c == '-' || c == '_' || c == ' ') continue;
    out += static_cast<char>((c >= 'a' && c <= 'z') ? c - 'a' + 'A' : c);
  }
  return out;
}
}  // namespace detail

/// Looks a model up by name, case-insensitively and ignoring '-' and '_' ("ras6", "cir204h").
/// Throws Error(kInvalidArgument) listing the known names for an unknown one.
inline SensorParameters sensor_by_name(const std::string& name) {
  const std::string key = detail::normalise_sensor_name(name);
  std::string known;
  for (const auto& s : all_sensors()) {
    if (detail::normalise_sensor_name(s.name) == key) return s;
    known += known.empty() ? s.name : std::string(", ") + s.name;
  }
  throw Error(ErrorCode::kInvalidArgument,
              "unknown sensor '" + name + "' (known sensors: " + known + ")");
}

/// The model whose bin count is `bins`, for files that do not say which sensor made them.
/// Throws Error(kFormat) when no model has that many bins.
inline SensorParameters sensor_by_bins(int bins) {
  for (const auto& s : all_sensors())
    if (s.bins == bins) return s;
  throw Error(ErrorCode::kFormat, std::to_string(bins) +
                                      " range bins per azimuth match no known sensor; name the "
                                      "sensor explicitly (e.g. --sensor RAS3)");
}

}  // namespace drtr
