// drtr/io/colossus_message.hpp: the messages of the Navtech Colossus TCP protocol (port 6317),
// ALGORITHMS.md section 1, and the parsers and serialisers of the payloads drtr reads.
//
// Every message is a 22-byte header followed by a payload:
//   bytes 0-15   signature 00 01 03 03 07 07 0F 0F 1F 1F 3F 3F 7F 7F FE FE
//   byte 16      protocol version (1)
//   byte 17      message type (ColossusMessageType)
//   bytes 18-21  uint32 big-endian payload size [bytes]
//
// Configuration payload (type 10), big-endian like the header:
//   0-1 azimuth samples, 2-3 bin size [0.1 mm], 4-5 range in bins, 6-7 encoder size,
//   8-9 rotation speed [mHz], 10-11 packet rate [azimuths/s], 12-15 float32 range gain,
//   16-19 float32 range offset, 20.. an optional protocol buffer (Navtech IASDK message
//   Colossus.Protobuf.ConfigurationData) whose field 10, `rangeresolutionmetres`, is the exact
//   range resolution as a float (wire type 5: fixed32, little-endian as every protobuf fixed32).
//   The bin size field is rounded to 0.1 mm (0.04381 m is sent as 438), too coarse for ranges at
//   the far bins, which is why the protobuf value is preferred when present.
//
// FFT payload (type 30: 8-bit bins; type 31: 16-bit big-endian bins):
//   0-1 uint16 BE data offset (14: where the bins start), 2-3 uint16 BE sweep counter (+1 per
//   azimuth, wrapping at 65536), 4-5 uint16 BE encoder count, 6-9 uint32 seconds and
//   10-13 uint32 nanoseconds (UTC since 1970), then the bins.
//   The two time fields are LITTLE-endian on real radars, unlike every other field (the IASDK
//   reads them without a byte swap on little-endian hosts). The parser checks which reading is a
//   plausible epoch and says which it used.
//
// All byte decoding goes through memcpy/shifts on byte values, never pointer casts, so payloads
// at any alignment are fine.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"

namespace drtr {

/// The 16 bytes that start every Colossus message.
constexpr std::array<std::uint8_t, 16> kColossusSignature = {0x00, 0x01, 0x03, 0x03, 0x07, 0x07,
                                                             0x0F, 0x0F, 0x1F, 0x1F, 0x3F, 0x3F,
                                                             0x7F, 0x7F, 0xFE, 0xFE};
constexpr std::size_t kColossusSignatureBytes = 16;
/// The only protocol version drtr reads and writes.
constexpr std::uint8_t kColossusVersion = 1;
/// [bytes] signature + version + type + payload size.
constexpr std::size_t kColossusHeaderBytes = 22;
/// TCP port a Navtech radar serves the Colossus protocol on.
constexpr std::uint16_t kColossusPort = 6317;
/// [bytes] fixed part of an FFT payload before the bins (the usual data offset).
constexpr std::size_t kColossusFftHeaderBytes = 14;
/// [bytes] fixed big-endian part of a configuration payload before the protobuf.
constexpr std::size_t kColossusConfigurationBytes = 20;
/// Field number of `rangeresolutionmetres` (float) in the IASDK ConfigurationData protobuf.
constexpr std::uint32_t kColossusProtobufRangeResolutionField = 10;

/// Message types drtr knows. Other values can appear on the wire (the header byte is stored as
/// is); the decoder frames them like any other and consumers ignore them.
enum class ColossusMessageType : std::uint8_t {
  kKeepAlive = 1,
  kConfiguration = 10,
  kConfigurationRequest = 20,
  kStartFft = 21,
  kStopFft = 22,
  kFftData = 30,               ///< one azimuth, 8-bit bins
  kHighPrecisionFftData = 31,  ///< one azimuth, 16-bit big-endian bins
  kStartNonContourFft = 140,
};

inline const char* to_string(ColossusMessageType type) {
  switch (type) {
    case ColossusMessageType::kKeepAlive: return "keep-alive";
    case ColossusMessageType::kConfiguration: return "configuration";
    case ColossusMessageType::kConfigurationRequest: return "configuration request";
    case ColossusMessageType::kStartFft: return "start FFT";
    case ColossusMessageType::kStopFft: return "stop FFT";
    case ColossusMessageType::kFftData: return "FFT data";
    case ColossusMessageType::kHighPrecisionFftData: return "high-precision FFT data";
    case ColossusMessageType::kStartNonContourFft: return "start non-contour FFT";
  }
  return "unknown";
}

/// True for the two message types that carry one azimuth of FFT bins.
inline bool is_colossus_fft_type(ColossusMessageType type) {
  return type == ColossusMessageType::kFftData || type == ColossusMessageType::kHighPrecisionFftData;
}

/// The FFT message type of a bin width: 8 -> kFftData, 16 -> kHighPrecisionFftData.
/// Throws Error(kInvalidArgument) for any other width.
inline ColossusMessageType colossus_fft_type(int bit_width) {
  if (bit_width != 8 && bit_width != 16)
    throw Error(ErrorCode::kInvalidArgument,
                "Colossus FFT bins are 8 or 16 bits wide, not " + std::to_string(bit_width));
  return bit_width == 8 ? ColossusMessageType::kFftData : ColossusMessageType::kHighPrecisionFftData;
}

/// One framed message as cut from a byte stream.
struct ColossusMessage {
  ColossusMessageType type = ColossusMessageType::kKeepAlive;
  std::vector<std::uint8_t> payload;  ///< the payload bytes (header removed)
  std::uint64_t offset = 0;           ///< [bytes] stream offset of the first signature byte
};

/// The 22-byte message header.
struct ColossusHeader {
  std::uint8_t version = kColossusVersion;
  ColossusMessageType type = ColossusMessageType::kKeepAlive;
  std::uint32_t payload_size = 0;  ///< [bytes]
};

/// How the two FFT time fields are stored.
enum class ColossusTimeByteOrder {
  kAuto,          ///< little-endian if that is a plausible epoch, else big-endian if that is
  kLittleEndian,  ///< what real radars send
  kBigEndian,     ///< what the protocol documentation implies (every other field is big-endian)
};

/// Options of parse_colossus_fft.
struct ColossusFftParseOptions {
  ColossusTimeByteOrder time_byte_order = ColossusTimeByteOrder::kAuto;
  /// [s since 1970] with kAuto, a reading is plausible when seconds lie in
  /// [min_plausible_seconds, max_plausible_seconds); defaults are years 2000 .. 2100.
  std::uint32_t min_plausible_seconds = 946684800u;
  std::uint32_t max_plausible_seconds = 4102444800u;
};

/// Configuration payload (type 10). Units in each field's comment.
struct ColossusConfiguration {
  std::uint16_t azimuth_samples = 0;     ///< azimuths per revolution
  std::uint16_t bin_size = 0;            ///< [0.1 mm] range per bin, rounded
  std::uint16_t range_in_bins = 0;       ///< range bins per azimuth
  std::uint16_t encoder_size = 0;        ///< encoder counts per revolution
  std::uint16_t rotation_speed_mhz = 0;  ///< [mHz] revolutions per 1000 s
  std::uint16_t packet_rate = 0;         ///< [azimuth messages / s]
  float range_gain = 1.0f;               ///< radar-reported range scale (not applied by drtr)
  float range_offset = 0.0f;             ///< [m] radar-reported range offset (not applied by drtr)
  /// [m] exact range resolution from protobuf field 10 (`rangeresolutionmetres`), when sent.
  std::optional<float> range_resolution_m;

  /// [m] per bin: the protobuf value when present, else bin_size (rounded to 0.1 mm).
  double range_resolution() const {
    return range_resolution_m ? static_cast<double>(*range_resolution_m) : bin_size * 1e-4;
  }
  /// [Hz] revolutions per second.
  double rotation_hz() const { return rotation_speed_mhz * 1e-3; }

  bool operator==(const ColossusConfiguration& o) const {
    // Compare float fields bitwise so that NaN gains round-trip as equal.
    auto same = [](float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; };
    const bool res_same = range_resolution_m.has_value() == o.range_resolution_m.has_value() &&
                          (!range_resolution_m || same(*range_resolution_m, *o.range_resolution_m));
    return azimuth_samples == o.azimuth_samples && bin_size == o.bin_size &&
           range_in_bins == o.range_in_bins && encoder_size == o.encoder_size &&
           rotation_speed_mhz == o.rotation_speed_mhz && packet_rate == o.packet_rate &&
           same(range_gain, o.range_gain) && same(range_offset, o.range_offset) && res_same;
  }
  bool operator!=(const ColossusConfiguration& o) const { return !(*this == o); }
};

/// One azimuth of FFT data (types 30 and 31).
struct ColossusFftAzimuth {
  std::uint16_t data_offset = kColossusFftHeaderBytes;  ///< [bytes] payload offset of bin 0
  std::uint16_t sweep_counter = 0;   ///< +1 per azimuth, modulo 65536; a gap means lost azimuths
  std::uint16_t encoder_count = 0;   ///< alpha = 2 pi encoder_count / encoder_size
  std::uint32_t seconds = 0;         ///< [s] UTC since 1970
  std::uint32_t nanoseconds = 0;     ///< [ns] within the second, < 1e9
  int bit_width = 8;                 ///< 8 (type 30) or 16 (type 31)
  std::vector<std::uint16_t> bins;   ///< intensities, 0..255 or 0..65535
  /// How the time fields were (parse) or are to be (serialise) stored; never kAuto after parse.
  ColossusTimeByteOrder time_byte_order = ColossusTimeByteOrder::kLittleEndian;

  /// [us, UTC] the azimuth time, nanoseconds truncated to microseconds.
  std::int64_t time_us() const {
    return static_cast<std::int64_t>(seconds) * 1000000 + static_cast<std::int64_t>(nanoseconds / 1000);
  }
  /// Sets seconds/nanoseconds from a time in [us, UTC]. Throws Error(kInvalidArgument) for a time
  /// before 1970 or past the uint32 seconds field (year 2106).
  void set_time_us(std::int64_t t_us) {
    ensure(t_us >= 0 && t_us / 1000000 <= 0xFFFFFFFFll, ErrorCode::kInvalidArgument,
           "time " + std::to_string(t_us) +
               " us does not fit the Colossus uint32 seconds field (1970 .. 2106)");
    seconds = static_cast<std::uint32_t>(t_us / 1000000);
    nanoseconds = static_cast<std::uint32_t>((t_us % 1000000) * 1000);
  }
};

namespace colossus_detail {

inline std::uint16_t load_u16_be(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}
inline std::uint32_t load_u32_be(const std::uint8_t* p) {
  return (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) |
         std::uint32_t(p[3]);
}
inline std::uint32_t load_u32_le(const std::uint8_t* p) {
  return (std::uint32_t(p[3]) << 24) | (std::uint32_t(p[2]) << 16) | (std::uint32_t(p[1]) << 8) |
         std::uint32_t(p[0]);
}
inline float float_from_bits(std::uint32_t bits) {
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}
inline std::uint32_t bits_from_float(float f) {
  std::uint32_t bits;
  std::memcpy(&bits, &f, sizeof bits);
  return bits;
}
inline void store_u16_be(std::uint16_t v, std::uint8_t* p) {
  p[0] = static_cast<std::uint8_t>(v >> 8);
  p[1] = static_cast<std::uint8_t>(v);
}
inline void store_u32_be(std::uint32_t v, std::uint8_t* p) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (24 - 8 * i));
}
inline void store_u32_le(std::uint32_t v, std::uint8_t* p) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

inline std::string bytes_range(std::size_t first, std::size_t count) {
  return count <= 1 ? "byte " + std::to_string(first)
                    : "bytes " + std::to_string(first) + "-" + std::to_string(first + count - 1);
}

/// Approximate calendar year of a Unix time, for messages only.
inline int approximate_year(std::uint32_t seconds) {
  return 1970 + static_cast<int>(seconds / 31556952u);
}

/// Rethrows an Error with `prefix` in front of its message, keeping its code.
[[noreturn]] inline void rethrow_with_prefix(const Error& e, const std::string& prefix) {
  throw Error(e.code(), prefix + e.what());
}

/// A base-128 varint of the protobuf wire format at payload[*pos], at most 10 bytes (64 bits).
inline std::uint64_t read_protobuf_varint(const std::uint8_t* payload, std::size_t size,
                                          std::size_t* pos) {
  const std::size_t start = *pos;
  std::uint64_t value = 0;
  for (int i = 0; i < 10; ++i) {
    if (*pos >= size)
      throw Error(ErrorCode::kTruncated,
                  "Colossus configuration protobuf ends inside a varint that starts at payload "
                  "byte " + std::to_string(start));
    const std::uint8_t b = payload[(*pos)++];
    if (i == 9 && b > 1)
      throw Error(ErrorCode::kFormat, "Colossus configuration protobuf has a varint at payload "
                                      "byte " + std::to_string(start) + " that overflows 64 bits");
    value |= std::uint64_t(b & 0x7F) << (7 * i);
    if ((b & 0x80) == 0) return value;
  }
  throw Error(ErrorCode::kFormat, "Colossus configuration protobuf has a varint longer than 10 "
                                  "bytes at payload byte " + std::to_string(start));
}

/// Walks the ConfigurationData protobuf in payload[begin, size): reads field 10 (float range
/// resolution, fixed32) and skips every other field by its wire type. Groups (wire types 3/4,
/// deprecated and absent from ConfigurationData) and wire types 6/7 are malformed.
inline std::optional<float> read_protobuf_range_resolution(const std::uint8_t* payload,
                                                           std::size_t size, std::size_t begin) {
  std::optional<float> resolution;
  std::size_t pos = begin;
  while (pos < size) {
    const std::size_t field_at = pos;
    const std::uint64_t tag = read_protobuf_varint(payload, size, &pos);
    const std::uint64_t field = tag >> 3;
    const unsigned wire = static_cast<unsigned>(tag & 7u);
    if (field == 0 || field > 0x1FFFFFFFu)
      throw Error(ErrorCode::kFormat, "Colossus configuration protobuf has an invalid field number " +
                                          std::to_string(field) + " at payload byte " +
                                          std::to_string(field_at));
    auto need = [&](std::size_t n) {
      if (size - pos < n)
        throw Error(ErrorCode::kTruncated,
                    "Colossus configuration protobuf field " + std::to_string(field) +
                        " at payload byte " + std::to_string(field_at) + " needs " +
                        std::to_string(n) + " more bytes but the payload has " +
                        std::to_string(size - pos));
    };
    if (field == kColossusProtobufRangeResolutionField && wire != 5)
      throw Error(ErrorCode::kFormat,
                  "Colossus configuration protobuf field 10 (range resolution, a float) at payload "
                  "byte " + std::to_string(field_at) + " has wire type " + std::to_string(wire) +
                      " instead of 5 (fixed32)");
    switch (wire) {
      case 0: read_protobuf_varint(payload, size, &pos); break;
      case 1: need(8); pos += 8; break;
      case 2: {
        const std::uint64_t length = read_protobuf_varint(payload, size, &pos);
        if (length > size - pos)
          throw Error(ErrorCode::kTruncated,
                      "Colossus configuration protobuf field " + std::to_string(field) +
                          " at payload byte " + std::to_string(field_at) + " declares " +
                          std::to_string(length) + " bytes but the payload has " +
                          std::to_string(size - pos));
        pos += static_cast<std::size_t>(length);
        break;
      }
      case 5: {
        need(4);
        if (field == kColossusProtobufRangeResolutionField) {
          const float value = float_from_bits(load_u32_le(payload + pos));
          if (!(std::isfinite(value) && value > 0.0f))
            throw Error(ErrorCode::kFormat,
                        "Colossus configuration protobuf range resolution at payload " +
                            bytes_range(pos, 4) + " is " + std::to_string(value) +
                            " m; it must be a positive finite number");
          resolution = value;  // protobuf rule: the last occurrence of a scalar field wins
        }
        pos += 4;
        break;
      }
      default:
        throw Error(ErrorCode::kFormat, "Colossus configuration protobuf field " +
                                            std::to_string(field) + " at payload byte " +
                                            std::to_string(field_at) + " has unsupported wire type " +
                                            std::to_string(wire));
    }
  }
  return resolution;
}

}  // namespace colossus_detail

/// Parses a 22-byte header at `data`. Throws Error: kTruncated when fewer than 22 bytes are
/// given, kFormat when bytes 0-15 are not the signature or byte 16 is not version 1.
inline ColossusHeader parse_colossus_header(const std::uint8_t* data, std::size_t size) {
  ensure(size >= kColossusHeaderBytes, ErrorCode::kTruncated,
         "Colossus header needs 22 bytes, got " + std::to_string(size));
  for (std::size_t i = 0; i < kColossusSignatureBytes; ++i)
    if (data[i] != kColossusSignature[i])
      throw Error(ErrorCode::kFormat, "Colossus header byte " + std::to_string(i) + " is " +
                                          std::to_string(data[i]) + ", not the signature's " +
                                          std::to_string(kColossusSignature[i]));
  ColossusHeader header;
  header.version = data[16];
  ensure(header.version == kColossusVersion, ErrorCode::kFormat,
         "Colossus header byte 16 gives protocol version " + std::to_string(header.version) +
             "; drtr reads version 1");
  header.type = static_cast<ColossusMessageType>(data[17]);
  header.payload_size = colossus_detail::load_u32_be(data + 18);
  return header;
}

/// The 22 header bytes of `header`.
inline std::array<std::uint8_t, kColossusHeaderBytes> serialise_colossus_header(
    const ColossusHeader& header) {
  std::array<std::uint8_t, kColossusHeaderBytes> out{};
  std::memcpy(out.data(), kColossusSignature.data(), kColossusSignatureBytes);
  out[16] = header.version;
  out[17] = static_cast<std::uint8_t>(header.type);
  colossus_detail::store_u32_be(header.payload_size, out.data() + 18);
  return out;
}

/// Parses a configuration payload (type 10). Throws Error: kTruncated for fewer than 20 bytes or
/// a protobuf field that runs past the payload, kFormat for a malformed protobuf or a
/// non-positive range resolution in it. Messages name the payload byte offset of the problem.
inline ColossusConfiguration parse_colossus_configuration(const std::uint8_t* payload,
                                                          std::size_t size) {
  using namespace colossus_detail;
  ensure(size >= kColossusConfigurationBytes, ErrorCode::kTruncated,
         "Colossus configuration payload has " + std::to_string(size) +
             " bytes; its fixed part needs 20 (payload bytes 0-19)");
  ColossusConfiguration c;
  c.azimuth_samples = load_u16_be(payload + 0);
  c.bin_size = load_u16_be(payload + 2);
  c.range_in_bins = load_u16_be(payload + 4);
  c.encoder_size = load_u16_be(payload + 6);
  c.rotation_speed_mhz = load_u16_be(payload + 8);
  c.packet_rate = load_u16_be(payload + 10);
  c.range_gain = float_from_bits(load_u32_be(payload + 12));
  c.range_offset = float_from_bits(load_u32_be(payload + 16));
  c.range_resolution_m = read_protobuf_range_resolution(payload, size, kColossusConfigurationBytes);
  return c;
}

/// The payload bytes of a configuration: the 20 big-endian bytes, then, when range_resolution_m
/// is set, a protobuf holding field 10 only.
inline std::vector<std::uint8_t> serialise_colossus_configuration(const ColossusConfiguration& c) {
  using namespace colossus_detail;
  std::vector<std::uint8_t> out(kColossusConfigurationBytes);
  store_u16_be(c.azimuth_samples, out.data() + 0);
  store_u16_be(c.bin_size, out.data() + 2);
  store_u16_be(c.range_in_bins, out.data() + 4);
  store_u16_be(c.encoder_size, out.data() + 6);
  store_u16_be(c.rotation_speed_mhz, out.data() + 8);
  store_u16_be(c.packet_rate, out.data() + 10);
  store_u32_be(bits_from_float(c.range_gain), out.data() + 12);
  store_u32_be(bits_from_float(c.range_offset), out.data() + 16);
  if (c.range_resolution_m) {
    out.push_back(static_cast<std::uint8_t>((kColossusProtobufRangeResolutionField << 3) | 5u));
    std::uint8_t le[4];
    store_u32_le(bits_from_float(*c.range_resolution_m), le);
    out.insert(out.end(), le, le + 4);
  }
  return out;
}

/// Parses an FFT payload of message type 30 (8-bit bins) or 31 (16-bit big-endian bins).
/// Throws Error: kInvalidArgument for another message type; kTruncated for fewer than 14 bytes;
/// kFormat for a data offset below 14 or beyond the payload, an odd number of 16-bit bin bytes,
/// nanoseconds >= 1e9, or (kAuto) time fields that are a plausible epoch in neither byte order.
inline ColossusFftAzimuth parse_colossus_fft(ColossusMessageType type, const std::uint8_t* payload,
                                             std::size_t size,
                                             const ColossusFftParseOptions& options = {}) {
  using namespace colossus_detail;
  // Plain branches rather than ensure(): this runs per azimuth, so messages are built on failure
  // only.
  if (!is_colossus_fft_type(type))
    throw Error(ErrorCode::kInvalidArgument,
                std::string("a Colossus ") + to_string(type) + " message (type " +
                    std::to_string(static_cast<int>(type)) + ") is not FFT data (types 30, 31)");
  if (size < kColossusFftHeaderBytes)
    throw Error(ErrorCode::kTruncated, "Colossus FFT payload has " + std::to_string(size) +
                                           " bytes; its header needs 14 (payload bytes 0-13)");
  ColossusFftAzimuth a;
  a.bit_width = type == ColossusMessageType::kFftData ? 8 : 16;
  a.data_offset = load_u16_be(payload + 0);
  if (a.data_offset < kColossusFftHeaderBytes)
    throw Error(ErrorCode::kFormat, "Colossus FFT payload bytes 0-1 give data offset " +
                                        std::to_string(a.data_offset) +
                                        ", inside the 14-byte FFT header");
  if (a.data_offset > size)
    throw Error(ErrorCode::kFormat, "Colossus FFT payload bytes 0-1 give data offset " +
                                        std::to_string(a.data_offset) + ", beyond the " +
                                        std::to_string(size) + "-byte payload");
  a.sweep_counter = load_u16_be(payload + 2);
  a.encoder_count = load_u16_be(payload + 4);

  const std::uint32_t s_le = load_u32_le(payload + 6), ns_le = load_u32_le(payload + 10);
  const std::uint32_t s_be = load_u32_be(payload + 6), ns_be = load_u32_be(payload + 10);
  auto plausible = [&](std::uint32_t s, std::uint32_t ns) {
    return s >= options.min_plausible_seconds && s < options.max_plausible_seconds &&
           ns < 1000000000u;
  };
  ColossusTimeByteOrder order = options.time_byte_order;
  if (order == ColossusTimeByteOrder::kAuto) {
    if (plausible(s_le, ns_le)) {
      order = ColossusTimeByteOrder::kLittleEndian;  // real radars; preferred when both fit
    } else if (plausible(s_be, ns_be)) {
      order = ColossusTimeByteOrder::kBigEndian;
    } else {
      throw Error(ErrorCode::kFormat,
                  "Colossus FFT payload bytes 6-13 (seconds, nanoseconds) are no plausible time: "
                  "little-endian " + std::to_string(s_le) + " s (about year " +
                      std::to_string(approximate_year(s_le)) + "), " + std::to_string(ns_le) +
                      " ns; big-endian " + std::to_string(s_be) + " s (about year " +
                      std::to_string(approximate_year(s_be)) + "), " + std::to_string(ns_be) +
                      " ns; expected seconds since 1970 in [" +
                      std::to_string(options.min_plausible_seconds) + ", " +
                      std::to_string(options.max_plausible_seconds) +
                      ") and nanoseconds below 1e9");
    }
  }
  const bool le = order == ColossusTimeByteOrder::kLittleEndian;
  a.time_byte_order = order;
  a.seconds = le ? s_le : s_be;
  a.nanoseconds = le ? ns_le : ns_be;
  if (a.nanoseconds >= 1000000000u)
    throw Error(ErrorCode::kFormat, "Colossus FFT payload bytes 10-13 give " +
                                        std::to_string(a.nanoseconds) +
                                        " nanoseconds, not below 1e9");

  const std::size_t bin_bytes = size - a.data_offset;
  const std::uint8_t* bins = payload + a.data_offset;
  if (a.bit_width == 8) {
    a.bins.assign(bins, bins + bin_bytes);
  } else {
    if (bin_bytes % 2 != 0)
      throw Error(ErrorCode::kFormat,
                  "Colossus high-precision FFT payload has " + std::to_string(bin_bytes) +
                      " bin bytes from data offset " + std::to_string(a.data_offset) +
                      " (payload " + bytes_range(a.data_offset, bin_bytes) +
                      "), not a whole number of 16-bit bins");
    a.bins.resize(bin_bytes / 2);
    for (std::size_t m = 0; m < a.bins.size(); ++m) a.bins[m] = load_u16_be(bins + 2 * m);
  }
  return a;
}

/// The payload bytes of an FFT azimuth: data_offset is honoured (bytes between 14 and it are
/// zero), the time fields are stored in azimuth.time_byte_order (kAuto means little-endian, as
/// real radars). Throws Error(kInvalidArgument) for a bit width other than 8/16, a data offset
/// below 14, nanoseconds >= 1e9, or a bin above 255 in an 8-bit azimuth.
inline std::vector<std::uint8_t> serialise_colossus_fft(const ColossusFftAzimuth& a) {
  using namespace colossus_detail;
  colossus_fft_type(a.bit_width);  // validates the width
  if (a.data_offset < kColossusFftHeaderBytes)
    throw Error(ErrorCode::kInvalidArgument, "Colossus FFT data offset " +
                                                 std::to_string(a.data_offset) +
                                                 " is inside the 14-byte header");
  if (a.nanoseconds >= 1000000000u)
    throw Error(ErrorCode::kInvalidArgument, "Colossus FFT nanoseconds " +
                                                 std::to_string(a.nanoseconds) +
                                                 " are not below 1e9");
  const std::size_t bytes_per_bin = a.bit_width / 8;
  std::vector<std::uint8_t> out(a.data_offset + bytes_per_bin * a.bins.size(), 0);
  store_u16_be(a.data_offset, out.data() + 0);
  store_u16_be(a.sweep_counter, out.data() + 2);
  store_u16_be(a.encoder_count, out.data() + 4);
  if (a.time_byte_order == ColossusTimeByteOrder::kBigEndian) {
    store_u32_be(a.seconds, out.data() + 6);
    store_u32_be(a.nanoseconds, out.data() + 10);
  } else {
    store_u32_le(a.seconds, out.data() + 6);
    store_u32_le(a.nanoseconds, out.data() + 10);
  }
  std::uint8_t* bins = out.data() + a.data_offset;
  for (std::size_t m = 0; m < a.bins.size(); ++m) {
    if (a.bit_width == 8) {
      if (a.bins[m] > 255)
        throw Error(ErrorCode::kInvalidArgument, "bin " + std::to_string(m) + " = " +
                                                     std::to_string(a.bins[m]) +
                                                     " does not fit an 8-bit Colossus FFT message");
      bins[m] = static_cast<std::uint8_t>(a.bins[m]);
    } else {
      store_u16_be(a.bins[m], bins + 2 * m);
    }
  }
  return out;
}

/// Parses the payload of a framed configuration message; errors name its stream offset.
/// Throws Error(kInvalidArgument) when the message is of another type.
inline ColossusConfiguration parse_colossus_configuration(const ColossusMessage& message) {
  const std::string where = "Colossus message at stream byte " + std::to_string(message.offset) +
                            " (payload from stream byte " +
                            std::to_string(message.offset + kColossusHeaderBytes) + "): ";
  ensure(message.type == ColossusMessageType::kConfiguration, ErrorCode::kInvalidArgument,
         where + "type " + std::to_string(static_cast<int>(message.type)) +
             " is not a configuration (10)");
  try {
    return parse_colossus_configuration(message.payload.data(), message.payload.size());
  } catch (const Error& e) {
    colossus_detail::rethrow_with_prefix(e, where);
  }
}

/// Parses the payload of a framed FFT message; errors name its stream offset.
inline ColossusFftAzimuth parse_colossus_fft(const ColossusMessage& message,
                                             const ColossusFftParseOptions& options = {}) {
  const std::string where = "Colossus message at stream byte " + std::to_string(message.offset) +
                            " (payload from stream byte " +
                            std::to_string(message.offset + kColossusHeaderBytes) + "): ";
  try {
    return parse_colossus_fft(message.type, message.payload.data(), message.payload.size(),
                              options);
  } catch (const Error& e) {
    colossus_detail::rethrow_with_prefix(e, where);
  }
}

}  // namespace drtr
