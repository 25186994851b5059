// drtr/io/colossus_encoder.hpp: writes Colossus TCP messages, the inverse of colossus_decoder.hpp
// and scan_assembler.hpp, so that tests and users can make the byte stream a radar would send.
//
// Round trip: encode_scan_stream -> ColossusStreamDecoder -> parse_colossus_fft -> ScanAssembler
// reproduces a scan exactly (times to the microsecond, encoder counts, integer intensities, chirp
// flags) when its encoder counts rise through one revolution and its sensor is one the assembler
// recognises (or is given to it).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/io/colossus_message.hpp"

namespace drtr {

/// Options of encode_scan_stream.
struct ColossusScanEncodeOptions {
  /// Start with a configuration message (configuration_for_sensor), as a radar answers a
  /// configuration request before it streams; off to append further scans to a stream.
  bool include_configuration = true;
  /// Chirp convention of alternating-chirp sensors; must match ScanAssembler::Options.
  bool even_sweep_is_up_chirp = true;
  /// For alternating-chirp sensors, require each azimuth's up_chirp flag to match the parity of
  /// its sweep counter (the only way the stream carries it); off sends the scan regardless.
  bool check_chirp_parity = true;
  /// Byte order of the FFT time fields; real radars send little-endian.
  ColossusTimeByteOrder time_byte_order = ColossusTimeByteOrder::kLittleEndian;
};

/// A whole message: header (version 1, `type`, payload size) and payload.
/// Throws Error(kInvalidArgument) for a payload larger than the uint32 size field.
inline std::vector<std::uint8_t> encode_colossus_message(ColossusMessageType type,
                                                         const std::uint8_t* payload,
                                                         std::size_t size) {
  if (size > 0xFFFFFFFFull)
    throw Error(ErrorCode::kInvalidArgument, "a Colossus payload of " + std::to_string(size) +
                                                 " bytes does not fit the size field");
  ColossusHeader header;
  header.type = type;
  header.payload_size = static_cast<std::uint32_t>(size);
  const auto head = serialise_colossus_header(header);
  std::vector<std::uint8_t> out;
  out.reserve(head.size() + size);
  out.insert(out.end(), head.begin(), head.end());
  if (size > 0) out.insert(out.end(), payload, payload + size);
  return out;
}

inline std::vector<std::uint8_t> encode_colossus_message(ColossusMessageType type,
                                                         const std::vector<std::uint8_t>& payload = {}) {
  return encode_colossus_message(type, payload.data(), payload.size());
}

/// A configuration message (type 10).
inline std::vector<std::uint8_t> encode_configuration(const ColossusConfiguration& configuration) {
  return encode_colossus_message(ColossusMessageType::kConfiguration,
                                 serialise_colossus_configuration(configuration));
}

/// An FFT message: type 30 for bit_width 8, 31 for 16. Throws like serialise_colossus_fft.
inline std::vector<std::uint8_t> encode_fft_azimuth(const ColossusFftAzimuth& azimuth) {
  return encode_colossus_message(colossus_fft_type(azimuth.bit_width),
                                 serialise_colossus_fft(azimuth));
}

/// The configuration a radar of `sensor` sends: its azimuths, bins, encoder size, rotation
/// [mHz], packet rate (azimuths per second), bin size rounded to 0.1 mm, gain 1, the sensor's
/// range offset, and the exact range resolution in the protobuf.
/// Throws Error(kInvalidArgument) when a value does not fit its uint16 field.
inline ColossusConfiguration configuration_for_sensor(const SensorParameters& sensor) {
  auto u16 = [&](double v, const char* what) {
    const long long r = std::llround(v);
    ensure(std::isfinite(v) && r >= 0 && r <= 65535, ErrorCode::kInvalidArgument,
           std::string(sensor.name) + " " + what + " " + std::to_string(v) +
               " does not fit a Colossus uint16 configuration field");
    return static_cast<std::uint16_t>(r);
  };
  ColossusConfiguration c;
  c.azimuth_samples = u16(sensor.azimuths, "azimuths");
  c.bin_size = u16(sensor.range_resolution * 1e4, "bin size [0.1 mm]");
  c.range_in_bins = u16(sensor.bins, "bins");
  c.encoder_size = u16(sensor.encoder_size, "encoder size");
  c.rotation_speed_mhz = u16(sensor.rotation_hz * 1e3, "rotation speed [mHz]");
  c.packet_rate = u16(sensor.azimuths * sensor.rotation_hz, "packet rate [azimuths/s]");
  c.range_gain = 1.0f;
  c.range_offset = static_cast<float>(sensor.range_offset);
  c.range_resolution_m = static_cast<float>(sensor.range_resolution);
  return c;
}

/// The bytes a radar sends for `scan`: optionally its configuration, then one FFT message per
/// azimuth with sweep counters first_sweep_counter, +1, ... (modulo 65536), the azimuth's encoder
/// count and time, and its intensities rounded to the nearest integer as `bits`-bit bins.
/// Throws Error(kInvalidArgument) when the scan fails ScanImage::validate, its bin count differs
/// from its sensor's, an intensity does not fit `bits` bits, a time lies outside the years
/// 2000-2100 that the decoder accepts by default, or (check_chirp_parity) a chirp flag
/// contradicts its sweep counter's parity.
template <typename Scalar>
std::vector<std::uint8_t> encode_scan_stream(const ScanImage<Scalar>& scan,
                                             std::uint16_t first_sweep_counter, int bits,
                                             const ColossusScanEncodeOptions& options = {}) {
  // Per-azimuth checks below are plain branches so that messages are built on failure only.
  colossus_fft_type(bits);  // validates the width
  try {
    scan.validate("scan to encode");
  } catch (const Error& e) {
    throw Error(ErrorCode::kInvalidArgument, e.what());
  }
  ensure(scan.bins() == scan.sensor.bins, ErrorCode::kInvalidArgument,
         "scan to encode has " + std::to_string(scan.bins()) + " bins but its sensor " +
             scan.sensor.name + " has " + std::to_string(scan.sensor.bins));
  const ColossusFftParseOptions limits;
  const double max_value = bits == 8 ? 255.0 : 65535.0;
  std::vector<std::uint8_t> out;
  if (options.include_configuration) out = encode_configuration(configuration_for_sensor(scan.sensor));
  const std::size_t message_bytes =
      kColossusHeaderBytes + kColossusFftHeaderBytes + static_cast<std::size_t>(scan.bins()) * (bits / 8);
  out.reserve(out.size() + message_bytes * static_cast<std::size_t>(scan.azimuths()));

  ColossusFftAzimuth a;
  a.bit_width = bits;
  a.time_byte_order = options.time_byte_order;
  a.bins.resize(static_cast<std::size_t>(scan.bins()));
  for (int n = 0; n < scan.azimuths(); ++n) {
    a.sweep_counter = static_cast<std::uint16_t>(first_sweep_counter + n);
    a.encoder_count = scan.encoder[n];
    const std::int64_t t = scan.time_us[n];
    if (t < static_cast<std::int64_t>(limits.min_plausible_seconds) * 1000000 ||
        t >= static_cast<std::int64_t>(limits.max_plausible_seconds) * 1000000)
      throw Error(ErrorCode::kInvalidArgument,
                  "azimuth " + std::to_string(n) + " of the scan to encode has time " +
                      std::to_string(t) + " us, outside the years 2000-2100 a Colossus decoder "
                      "accepts");
    a.set_time_us(t);
    if (scan.sensor.alternating_chirp && options.check_chirp_parity) {
      const bool up = (a.sweep_counter % 2 == 0) == options.even_sweep_is_up_chirp;
      if (up != (scan.up_chirp[n] != 0))
        throw Error(ErrorCode::kInvalidArgument,
                    "azimuth " + std::to_string(n) + " of the scan to encode is a" +
                        (scan.up_chirp[n] ? "n up" : " down") + "-chirp but gets sweep counter " +
                        std::to_string(a.sweep_counter) + ", which marks a" +
                        (up ? "n up" : " down") +
                        "-chirp; start the stream at a sweep counter of the other parity");
    }
    for (int m = 0; m < scan.bins(); ++m) {
      const double v = static_cast<double>(scan.intensity(n, m));
      if (!(v > -0.5 && v < max_value + 0.5))
        throw Error(ErrorCode::kInvalidArgument,
                    "intensity " + std::to_string(v) + " at azimuth " + std::to_string(n) +
                        ", bin " + std::to_string(m) + " does not fit a " + std::to_string(bits) +
                        "-bit Colossus FFT bin");
      a.bins[static_cast<std::size_t>(m)] = static_cast<std::uint16_t>(std::lround(v));
    }
    const std::vector<std::uint8_t> message = encode_fft_azimuth(a);
    out.insert(out.end(), message.begin(), message.end());
  }
  return out;
}

}  // namespace drtr
