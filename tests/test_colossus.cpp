// Tests of the Navtech Colossus TCP protocol: message payloads, stream framing with its issues,
// scan assembly, the encoder round trip and a fixed-seed random-input loop.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/io/colossus_decoder.hpp"
#include "drtr/io/colossus_encoder.hpp"
#include "drtr/io/colossus_message.hpp"
#include "drtr/io/scan_assembler.hpp"

namespace {

using drtr::ColossusConfiguration;
using drtr::ColossusFftAzimuth;
using drtr::ColossusMessage;
using drtr::ColossusMessageType;
using drtr::ColossusStreamDecoder;
using drtr::Error;
using drtr::ErrorCode;
using drtr::ScanAssembler;
using drtr::StreamIssueKind;
using Bytes = std::vector<std::uint8_t>;

constexpr std::int64_t kT0 = 1733239501859565;  // [us] a Boreas-RT time (2024-12-03)

ErrorCode code_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.code();
  }
  ADD_FAILURE() << "expected drtr::Error";
  return ErrorCode::kNumerical;
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected drtr::Error";
  return {};
}

Bytes concat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const Bytes& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

/// Decodes a whole buffer fed in one piece; returns the messages, the decoder keeps the issues.
std::vector<ColossusMessage> decode_all(ColossusStreamDecoder& decoder, const Bytes& bytes) {
  decoder.feed(bytes);
  std::vector<ColossusMessage> out;
  while (auto m = decoder.next()) out.push_back(*m);
  decoder.finish();
  while (auto m = decoder.next()) out.push_back(*m);
  return out;
}

/// A tiny sensor for fast assembly tests: 8 azimuths of 16 bins, encoder 64 counts.
drtr::SensorParameters tiny_sensor() {
  drtr::SensorParameters s = drtr::sensor_parameters<drtr::CTS350X>();
  s.name = "tiny";
  s.bins = 16;
  s.encoder_size = 64;
  s.azimuths = 8;
  return s;
}

/// One revolution of `sensor` starting at azimuth 0, 625 us apart (1600 azimuths/s), with
/// integer intensities below 2^bits drawn from `rng`.
drtr::ScanImagef make_scan(const drtr::SensorParameters& sensor, int bits, std::int64_t t0,
                           std::mt19937& rng, int first_sweep = 0) {
  auto scan = drtr::ScanImagef::zeros(sensor, sensor.azimuths, sensor.bins);
  std::uniform_int_distribution<int> value(0, bits == 8 ? 255 : 65535);
  for (int n = 0; n < scan.azimuths(); ++n) {
    scan.time_us[n] = t0 + 625 * n;
    for (int m = 0; m < scan.bins(); ++m) scan.intensity(n, m) = static_cast<float>(value(rng));
    if (sensor.alternating_chirp) scan.up_chirp[n] = ((first_sweep + n) & 1) == 0;
  }
  return scan;
}

/// Rows [first, first + count) of a scan.
drtr::ScanImagef slice(const drtr::ScanImagef& s, int first, int count) {
  drtr::ScanImagef out = s;
  out.intensity = s.intensity.middleRows(first, count);
  auto cut = [&](auto& v) {
    v = std::decay_t<decltype(v)>(v.begin() + first, v.begin() + first + count);
  };
  cut(out.time_us);
  cut(out.encoder);
  cut(out.angle);
  cut(out.up_chirp);
  cut(out.valid);
  return out;
}

ColossusFftAzimuth make_azimuth(std::uint16_t sweep, std::uint16_t encoder, std::int64_t t,
                                int bins, int bits = 8) {
  ColossusFftAzimuth a;
  a.sweep_counter = sweep;
  a.encoder_count = encoder;
  a.set_time_us(t);
  a.bit_width = bits;
  a.bins.assign(static_cast<std::size_t>(bins), static_cast<std::uint16_t>(sweep % 200));
  return a;
}

void expect_same_scan(const drtr::ScanImagef& a, const drtr::ScanImagef& b) {
  ASSERT_EQ(a.azimuths(), b.azimuths());
  ASSERT_EQ(a.bins(), b.bins());
  EXPECT_EQ(a.time_us, b.time_us);
  EXPECT_EQ(a.encoder, b.encoder);
  EXPECT_EQ(a.up_chirp, b.up_chirp);
  EXPECT_EQ(a.valid, b.valid);
  EXPECT_EQ(a.angle, b.angle);
  EXPECT_TRUE(a.intensity == b.intensity);
  EXPECT_STREQ(a.sensor.name, b.sensor.name);
  EXPECT_EQ(a.sensor.range_resolution, b.sensor.range_resolution);
}

// ---------------------------------------------------------------------------------------------
// Header

TEST(ColossusHeader, RoundTripAndLayout) {
  drtr::ColossusHeader h;
  h.type = ColossusMessageType::kHighPrecisionFftData;
  h.payload_size = 0x01020304u;
  const auto bytes = drtr::serialise_colossus_header(h);
  const Bytes expected = {0x00, 0x01, 0x03, 0x03, 0x07, 0x07, 0x0F, 0x0F, 0x1F, 0x1F, 0x3F,
                          0x3F, 0x7F, 0x7F, 0xFE, 0xFE, 0x01, 31,   0x01, 0x02, 0x03, 0x04};
  EXPECT_EQ(Bytes(bytes.begin(), bytes.end()), expected);
  const auto back = drtr::parse_colossus_header(bytes.data(), bytes.size());
  EXPECT_EQ(back.version, 1);
  EXPECT_EQ(back.type, ColossusMessageType::kHighPrecisionFftData);
  EXPECT_EQ(back.payload_size, 0x01020304u);
}

TEST(ColossusHeader, Errors) {
  auto bytes = drtr::serialise_colossus_header({});
  EXPECT_EQ(code_of([&] { drtr::parse_colossus_header(bytes.data(), 21); }), ErrorCode::kTruncated);
  auto bad_sig = bytes;
  bad_sig[5] = 0x08;
  const std::string m = message_of([&] { drtr::parse_colossus_header(bad_sig.data(), 22); });
  EXPECT_NE(m.find("byte 5"), std::string::npos) << m;
  auto bad_version = bytes;
  bad_version[16] = 2;
  EXPECT_EQ(code_of([&] { drtr::parse_colossus_header(bad_version.data(), 22); }),
            ErrorCode::kFormat);
}

TEST(ColossusMessageType, NamesAndFftTypes) {
  EXPECT_STREQ(drtr::to_string(ColossusMessageType::kStartNonContourFft), "start non-contour FFT");
  EXPECT_STREQ(drtr::to_string(static_cast<ColossusMessageType>(99)), "unknown");
  EXPECT_EQ(drtr::colossus_fft_type(8), ColossusMessageType::kFftData);
  EXPECT_EQ(drtr::colossus_fft_type(16), ColossusMessageType::kHighPrecisionFftData);
  EXPECT_EQ(code_of([] { drtr::colossus_fft_type(12); }), ErrorCode::kInvalidArgument);
  EXPECT_EQ(static_cast<int>(ColossusMessageType::kStartNonContourFft), 140);
  EXPECT_EQ(static_cast<int>(ColossusMessageType::kConfigurationRequest), 20);
}

// ---------------------------------------------------------------------------------------------
// Configuration

TEST(ColossusConfiguration, HandWrittenBytesWithProtobuf) {
  // RAS6: 400 azimuths, bin 438 (0.1 mm), 6848 bins, encoder 5600, 4000 mHz, 1600 /s,
  // gain 1.0f (3F800000), offset -0.31f (BE9EB852), then protobuf: field 2 string "ab"
  // (unknown, skipped), field 10 fixed32 0.04381f little-endian, field 7 varint 300.
  float res = 0.04381f;
  std::uint32_t rb;
  std::memcpy(&rb, &res, 4);
  const Bytes payload = {0x01, 0x90, 0x01, 0xB6, 0x1A, 0xC0, 0x15, 0xE0, 0x0F, 0xA0,
                         0x06, 0x40, 0x3F, 0x80, 0x00, 0x00, 0xBE, 0x9E, 0xB8, 0x52,
                         0x12, 0x02, 'a',  'b',  0x55, std::uint8_t(rb), std::uint8_t(rb >> 8),
                         std::uint8_t(rb >> 16), std::uint8_t(rb >> 24), 0x38, 0xAC, 0x02};
  const ColossusConfiguration c = drtr::parse_colossus_configuration(payload.data(), payload.size());
  EXPECT_EQ(c.azimuth_samples, 400);
  EXPECT_EQ(c.bin_size, 438);
  EXPECT_EQ(c.range_in_bins, 6848);
  EXPECT_EQ(c.encoder_size, 5600);
  EXPECT_EQ(c.rotation_speed_mhz, 4000);
  EXPECT_EQ(c.packet_rate, 1600);
  EXPECT_EQ(c.range_gain, 1.0f);
  EXPECT_EQ(c.range_offset, -0.31f);
  ASSERT_TRUE(c.range_resolution_m.has_value());
  EXPECT_EQ(*c.range_resolution_m, 0.04381f);
  EXPECT_DOUBLE_EQ(c.range_resolution(), static_cast<double>(0.04381f));
  EXPECT_DOUBLE_EQ(c.rotation_hz(), 4.0);
}

TEST(ColossusConfiguration, RoundTripWithAndWithoutProtobuf) {
  ColossusConfiguration c = drtr::configuration_for_sensor(drtr::sensor_parameters<drtr::RAS3>());
  EXPECT_EQ(c.bin_size, 403);
  EXPECT_EQ(c.encoder_size, 16000);
  const Bytes with = drtr::serialise_colossus_configuration(c);
  EXPECT_EQ(with.size(), 25u);  // 20 fixed + tag + fixed32
  EXPECT_EQ(drtr::parse_colossus_configuration(with.data(), with.size()), c);
  c.range_resolution_m.reset();
  const Bytes without = drtr::serialise_colossus_configuration(c);
  EXPECT_EQ(without.size(), 20u);
  const ColossusConfiguration back = drtr::parse_colossus_configuration(without.data(), without.size());
  EXPECT_EQ(back, c);
  EXPECT_FALSE(back.range_resolution_m);
  EXPECT_DOUBLE_EQ(back.range_resolution(), 0.0403);  // from the bin size, 0.1 mm units
}

TEST(ColossusConfiguration, ProtobufSkipsEveryWireTypeAndRejectsMalformed) {
  const Bytes fixed(20, 0);
  auto parse = [&](const Bytes& tail) {
    const Bytes p = concat({fixed, tail});
    return drtr::parse_colossus_configuration(p.data(), p.size());
  };
  // varint (field 1, 10-byte max value), fixed64 (field 3), fixed32 (field 5), bytes (field 4).
  const Bytes skip = {0x08, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x01,
                      0x19, 1,    2,    3,    4,    5,    6,    7,    8,    0x2D, 1,
                      2,    3,    4,    0x22, 0x00};
  EXPECT_FALSE(parse(skip).range_resolution_m);
  // Truncated varint, bytes field longer than the payload, truncated fixed32, fixed64.
  EXPECT_EQ(code_of([&] { parse({0x08, 0x80}); }), ErrorCode::kTruncated);
  EXPECT_EQ(code_of([&] { parse({0x22, 0x05, 1, 2}); }), ErrorCode::kTruncated);
  EXPECT_EQ(code_of([&] { parse({0x55, 1, 2}); }), ErrorCode::kTruncated);
  EXPECT_EQ(code_of([&] { parse({0x19, 1, 2, 3}); }), ErrorCode::kTruncated);
  // Group wire type, invalid wire type 7, field number 0, varint overflowing 64 bits.
  EXPECT_EQ(code_of([&] { parse({0x0B}); }), ErrorCode::kFormat);
  EXPECT_EQ(code_of([&] { parse({0x0F}); }), ErrorCode::kFormat);
  EXPECT_EQ(code_of([&] { parse({0x05, 0, 0, 0, 0}); }), ErrorCode::kFormat);
  EXPECT_EQ(code_of([&] { parse({0x08, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x02}); }),
            ErrorCode::kFormat);
  // Field 10 with the wrong wire type, or a non-positive resolution.
  const std::string m = message_of([&] { parse({0x50, 0x01}); });
  EXPECT_NE(m.find("wire type 0"), std::string::npos) << m;
  EXPECT_NE(m.find("payload byte 20"), std::string::npos) << m;
  EXPECT_EQ(code_of([&] { parse({0x55, 0, 0, 0, 0}); }), ErrorCode::kFormat);       // 0.0f
  EXPECT_EQ(code_of([&] { parse({0x55, 0, 0, 0xC0, 0x7F}); }), ErrorCode::kFormat);  // NaN
  // Fixed part too short.
  const std::string t = message_of([] {
    const Bytes p(19, 0);
    drtr::parse_colossus_configuration(p.data(), p.size());
  });
  EXPECT_NE(t.find("19 bytes"), std::string::npos) << t;
}

TEST(ColossusConfiguration, MessageOverloadNamesStreamOffset) {
  ColossusMessage m;
  m.type = ColossusMessageType::kConfiguration;
  m.offset = 1234;
  m.payload.assign(10, 0);
  const std::string what = message_of([&] { drtr::parse_colossus_configuration(m); });
  EXPECT_NE(what.find("stream byte 1234"), std::string::npos) << what;
  m.type = ColossusMessageType::kKeepAlive;
  EXPECT_EQ(code_of([&] { drtr::parse_colossus_configuration(m); }), ErrorCode::kInvalidArgument);
}

// ---------------------------------------------------------------------------------------------
// FFT payloads

TEST(ColossusFft, HandWritten8BitLittleEndianTime) {
  // 1733239501 s = 0x674F22CD, 859565000 ns = 0x333BEBC8: both little-endian as real radars.
  const Bytes payload = {0x00, 0x0E,              // data offset 14
                         0x12, 0x34,              // sweep counter 0x1234
                         0x15, 0xD7,              // encoder 5591
                         0xCD, 0x22, 0x4F, 0x67,  // seconds LE
                         0xC8, 0xEB, 0x3B, 0x33,  // nanoseconds LE
                         0,    7,    255,   128};  // bins
  const ColossusFftAzimuth a =
      drtr::parse_colossus_fft(ColossusMessageType::kFftData, payload.data(), payload.size());
  EXPECT_EQ(a.data_offset, 14);
  EXPECT_EQ(a.sweep_counter, 0x1234);
  EXPECT_EQ(a.encoder_count, 5591);
  EXPECT_EQ(a.seconds, 1733239501u);
  EXPECT_EQ(a.nanoseconds, 859565000u);
  EXPECT_EQ(a.time_us(), kT0);
  EXPECT_EQ(a.bit_width, 8);
  EXPECT_EQ(a.time_byte_order, drtr::ColossusTimeByteOrder::kLittleEndian);
  EXPECT_EQ(a.bins, (std::vector<std::uint16_t>{0, 7, 255, 128}));
  EXPECT_EQ(drtr::serialise_colossus_fft(a), payload);
}

TEST(ColossusFft, HandWritten16BitBigEndianTimeFallback) {
  // The same time big-endian (as the protocol's other fields): the little-endian reading is
  // implausible (0xCD224F67 s is year 2079 but 0xC8EB3B33 ns >= 1e9), so big-endian is used.
  const Bytes payload = {0x00, 0x0E, 0xFF, 0xFF, 0x00, 0x00, 0x67, 0x4F, 0x22, 0xCD,
                         0x33, 0x3B, 0xEB, 0xC8, 0x01, 0x02, 0xFF, 0xFE};
  const ColossusFftAzimuth a = drtr::parse_colossus_fft(ColossusMessageType::kHighPrecisionFftData,
                                                        payload.data(), payload.size());
  EXPECT_EQ(a.time_byte_order, drtr::ColossusTimeByteOrder::kBigEndian);
  EXPECT_EQ(a.time_us(), kT0);
  EXPECT_EQ(a.sweep_counter, 65535);
  EXPECT_EQ(a.bit_width, 16);
  EXPECT_EQ(a.bins, (std::vector<std::uint16_t>{0x0102, 0xFFFE}));
  EXPECT_EQ(drtr::serialise_colossus_fft(a), payload);
}

TEST(ColossusFft, RoundTrip8And16Bit) {
  std::mt19937 rng(7);
  for (int bits : {8, 16}) {
    ColossusFftAzimuth a = make_azimuth(65535, 123, kT0 + 17, 300, bits);
    std::uniform_int_distribution<int> v(0, bits == 8 ? 255 : 65535);
    for (auto& b : a.bins) b = static_cast<std::uint16_t>(v(rng));
    const Bytes p = drtr::serialise_colossus_fft(a);
    EXPECT_EQ(p.size(), 14u + 300u * (bits / 8));
    const auto back = drtr::parse_colossus_fft(drtr::colossus_fft_type(bits), p.data(), p.size());
    EXPECT_EQ(back.bins, a.bins);
    EXPECT_EQ(back.time_us(), kT0 + 17);
    EXPECT_EQ(back.sweep_counter, 65535);
    EXPECT_EQ(back.encoder_count, 123);
    EXPECT_EQ(back.bit_width, bits);
  }
}

TEST(ColossusFft, LargerDataOffsetSkipsExtensionBytes) {
  ColossusFftAzimuth a = make_azimuth(5, 6, kT0, 3);
  a.data_offset = 18;
  Bytes p = drtr::serialise_colossus_fft(a);
  ASSERT_EQ(p.size(), 21u);
  p[14] = 0xAA;  // unknown extension bytes are ignored
  const auto back = drtr::parse_colossus_fft(ColossusMessageType::kFftData, p.data(), p.size());
  EXPECT_EQ(back.bins.size(), 3u);
  EXPECT_EQ(back.data_offset, 18);
}

TEST(ColossusFft, Errors) {
  const ColossusFftAzimuth good = make_azimuth(1, 2, kT0, 4, 16);
  const Bytes p = drtr::serialise_colossus_fft(good);
  auto parse = [](const Bytes& b, ColossusMessageType t = ColossusMessageType::kHighPrecisionFftData) {
    return drtr::parse_colossus_fft(t, b.data(), b.size());
  };
  EXPECT_EQ(code_of([&] { parse(Bytes(p.begin(), p.begin() + 13)); }), ErrorCode::kTruncated);
  Bytes low = p;
  low[1] = 13;
  EXPECT_NE(message_of([&] { parse(low); }).find("data offset 13"), std::string::npos);
  Bytes high = p;
  high[1] = 200;
  EXPECT_NE(message_of([&] { parse(high); }).find("beyond the 22-byte payload"), std::string::npos);
  Bytes odd = p;
  odd.pop_back();
  EXPECT_NE(message_of([&] { parse(odd); }).find("not a whole number of 16-bit bins"),
            std::string::npos);
  Bytes no_time = p;
  std::fill(no_time.begin() + 6, no_time.begin() + 14, 0);
  EXPECT_NE(message_of([&] { parse(no_time); }).find("no plausible time"), std::string::npos);
  // Explicit byte order: no epoch check (a radar without a time source counts from 1970), but
  // nanoseconds must be below 1e9.
  drtr::ColossusFftParseOptions le;
  le.time_byte_order = drtr::ColossusTimeByteOrder::kLittleEndian;
  EXPECT_EQ(drtr::parse_colossus_fft(ColossusMessageType::kHighPrecisionFftData, no_time.data(),
                                     no_time.size(), le)
                .time_us(),
            0);
  Bytes big_ns = no_time;
  big_ns[13] = 0xFF;
  EXPECT_NE(message_of([&] {
              drtr::parse_colossus_fft(ColossusMessageType::kHighPrecisionFftData, big_ns.data(),
                                       big_ns.size(), le);
            }).find("bytes 10-13"),
            std::string::npos);
  EXPECT_EQ(code_of([&] { parse(p, ColossusMessageType::kConfiguration); }),
            ErrorCode::kInvalidArgument);
  ColossusFftAzimuth too_big = make_azimuth(1, 2, kT0, 1, 8);
  too_big.bins[0] = 256;
  EXPECT_EQ(code_of([&] { drtr::serialise_colossus_fft(too_big); }), ErrorCode::kInvalidArgument);
  ColossusMessage m;
  m.type = ColossusMessageType::kFftData;
  m.offset = 777;
  m.payload.assign(3, 0);
  EXPECT_NE(message_of([&] { drtr::parse_colossus_fft(m); }).find("stream byte 777"),
            std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Stream framing

Bytes sample_stream(std::mt19937& rng, int messages) {
  Bytes out = drtr::encode_configuration(drtr::configuration_for_sensor(tiny_sensor()));
  for (int i = 0; i < messages; ++i) {
    ColossusFftAzimuth a = make_azimuth(static_cast<std::uint16_t>(i), static_cast<std::uint16_t>((i * 8) % 64),
                                        kT0 + 625 * i, 16, i % 3 == 0 ? 16 : 8);
    for (auto& b : a.bins) b = static_cast<std::uint16_t>(rng() % 256);
    const Bytes m = drtr::encode_fft_azimuth(a);
    out.insert(out.end(), m.begin(), m.end());
    if (i % 5 == 0) {
      const Bytes k = drtr::encode_colossus_message(ColossusMessageType::kKeepAlive);
      out.insert(out.end(), k.begin(), k.end());
    }
  }
  return out;
}

TEST(ColossusStream, DecodesWholeStream) {
  std::mt19937 rng(1);
  const Bytes stream = sample_stream(rng, 20);
  ColossusStreamDecoder d;
  const auto messages = decode_all(d, stream);
  ASSERT_EQ(messages.size(), 1u + 20u + 4u);
  EXPECT_EQ(messages[0].type, ColossusMessageType::kConfiguration);
  EXPECT_EQ(messages[0].offset, 0u);
  EXPECT_EQ(messages[1].offset, 22u + 25u);
  EXPECT_EQ(messages[1].type, ColossusMessageType::kHighPrecisionFftData);
  EXPECT_EQ(messages[2].type, ColossusMessageType::kKeepAlive);
  EXPECT_TRUE(d.issues().empty());
  EXPECT_EQ(d.messages(), messages.size());
  EXPECT_EQ(d.bytes_consumed(), stream.size());
  EXPECT_EQ(d.bytes_skipped(), 0u);
  EXPECT_EQ(d.buffered_bytes(), 0u);
}

TEST(ColossusStream, RandomChunksDecodeIdentically) {
  std::mt19937 rng(2);
  Bytes stream = sample_stream(rng, 40);
  // Garbage in front, in the middle (including a lone signature prefix) and at the end.
  const Bytes junk = {0x00, 0x01, 0x03, 0x03, 0x07, 0x42, 0x00, 0x99};
  stream.insert(stream.begin() + 300, junk.begin(), junk.end());
  stream.insert(stream.begin(), junk.begin(), junk.end());
  ColossusStreamDecoder whole;
  const auto reference = decode_all(whole, stream);
  ASSERT_GT(reference.size(), 40u);
  for (int trial = 0; trial < 50; ++trial) {
    ColossusStreamDecoder d;
    std::vector<ColossusMessage> got;
    std::size_t pos = 0;
    std::uniform_int_distribution<std::size_t> chunk(0, trial < 25 ? 7 : 200);
    while (pos < stream.size()) {
      const std::size_t n = std::min(chunk(rng), stream.size() - pos);
      d.feed(stream.data() + pos, n);
      pos += n;
      while (auto m = d.next()) got.push_back(*m);
      EXPECT_LT(d.buffered_bytes(), 22u + 14u + 32u);  // less than one (largest) message
    }
    d.finish();
    while (auto m = d.next()) got.push_back(*m);
    ASSERT_EQ(got.size(), reference.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].type, reference[i].type);
      EXPECT_EQ(got[i].offset, reference[i].offset);
      EXPECT_EQ(got[i].payload, reference[i].payload);
    }
    ASSERT_EQ(d.issues().size(), whole.issues().size());
    for (std::size_t i = 0; i < d.issues().size(); ++i) {
      EXPECT_EQ(d.issues()[i].offset, whole.issues()[i].offset);
      EXPECT_EQ(d.issues()[i].kind, whole.issues()[i].kind);
      EXPECT_EQ(d.issues()[i].message, whole.issues()[i].message);
    }
    EXPECT_EQ(d.bytes_skipped(), whole.bytes_skipped());
  }
}

TEST(ColossusStream, GarbageBeforeAndBetweenMessagesIsReportedAtItsOffset) {
  const Bytes keep = drtr::encode_colossus_message(ColossusMessageType::kKeepAlive);
  const Bytes fft = drtr::encode_fft_azimuth(make_azimuth(1, 2, kT0, 5));
  const Bytes stream = concat({Bytes(5, 0xAB), keep, Bytes{0x00, 0x01, 0x03, 0x00}, fft, keep});
  ColossusStreamDecoder d;
  const auto messages = decode_all(d, stream);
  ASSERT_EQ(messages.size(), 3u);
  EXPECT_EQ(messages[0].offset, 5u);
  EXPECT_EQ(messages[1].offset, 5u + 22u + 4u);
  EXPECT_EQ(messages[1].type, ColossusMessageType::kFftData);
  ASSERT_EQ(d.issues().size(), 2u);
  EXPECT_EQ(d.issues()[0].kind, StreamIssueKind::kGarbageSkipped);
  EXPECT_EQ(d.issues()[0].offset, 0u);
  EXPECT_EQ(d.issues()[0].length, 5u);
  EXPECT_NE(d.issues()[0].message.find("stream bytes 0-4"), std::string::npos)
      << d.issues()[0].message;
  EXPECT_EQ(d.issues()[1].offset, 27u);
  EXPECT_EQ(d.issues()[1].length, 4u);
  EXPECT_EQ(d.bytes_skipped(), 9u);
  EXPECT_EQ(d.bytes_consumed(), stream.size());
}

TEST(ColossusStream, NoSignatureAtAll) {
  ColossusStreamDecoder d;
  const auto messages = decode_all(d, Bytes(1000, 0x5A));
  EXPECT_TRUE(messages.empty());
  ASSERT_EQ(d.issues().size(), 1u);
  EXPECT_EQ(d.issues()[0].kind, StreamIssueKind::kGarbageSkipped);
  EXPECT_EQ(d.issues()[0].length, 1000u);
  EXPECT_EQ(d.buffered_bytes(), 0u);
}

TEST(ColossusStream, OversizedPayloadIsReportedAndResynchronised) {
  const Bytes keep = drtr::encode_colossus_message(ColossusMessageType::kKeepAlive);
  Bytes bad = drtr::encode_colossus_message(ColossusMessageType::kFftData, Bytes(10, 1));
  bad[18] = 0x7F;  // payload size 0x7F00000A: 2 GiB
  const Bytes stream = concat({keep, bad, keep});
  ColossusStreamDecoder d;
  const auto messages = decode_all(d, stream);
  ASSERT_EQ(messages.size(), 2u);
  EXPECT_EQ(messages[1].offset, 22u + 32u);
  ASSERT_EQ(d.issues().size(), 2u);
  EXPECT_EQ(d.issues()[0].kind, StreamIssueKind::kOversizedPayload);
  EXPECT_EQ(d.issues()[0].offset, 22u);
  EXPECT_NE(d.issues()[0].message.find("2130706442"), std::string::npos) << d.issues()[0].message;
  // The rest of the bad header and its payload are skipped until the next signature.
  EXPECT_EQ(d.issues()[1].kind, StreamIssueKind::kGarbageSkipped);
  EXPECT_EQ(d.issues()[1].offset, 22u + 16u);
  EXPECT_EQ(d.issues()[1].length, 16u);
  EXPECT_EQ(d.bytes_skipped(), 32u);

  // A smaller limit applies to any payload above it.
  ColossusStreamDecoder::Options small;
  small.max_payload_bytes = 9;
  ColossusStreamDecoder d2(small);
  const Bytes ten = drtr::encode_colossus_message(ColossusMessageType::kFftData, Bytes(10, 1));
  decode_all(d2, ten);
  ASSERT_FALSE(d2.issues().empty());
  EXPECT_EQ(d2.issues()[0].kind, StreamIssueKind::kOversizedPayload);
}

TEST(ColossusStream, BadVersionIsReportedAndResynchronised) {
  const Bytes keep = drtr::encode_colossus_message(ColossusMessageType::kKeepAlive);
  Bytes bad = keep;
  bad[16] = 2;
  ColossusStreamDecoder d;
  const auto messages = decode_all(d, concat({bad, keep}));
  ASSERT_EQ(messages.size(), 1u);
  EXPECT_EQ(messages[0].offset, 22u);
  ASSERT_EQ(d.issues().size(), 2u);
  EXPECT_EQ(d.issues()[0].kind, StreamIssueKind::kBadVersion);
  EXPECT_EQ(d.issues()[0].offset, 0u);
  EXPECT_NE(d.issues()[0].message.find("version 2"), std::string::npos);
  EXPECT_EQ(d.issues()[1].kind, StreamIssueKind::kGarbageSkipped);
  EXPECT_EQ(d.issues()[1].offset, 16u);
}

TEST(ColossusStream, TruncatedTrailingMessageReportedByFinish) {
  const Bytes keep = drtr::encode_colossus_message(ColossusMessageType::kKeepAlive);
  const Bytes fft = drtr::encode_fft_azimuth(make_azimuth(1, 2, kT0, 100));
  const Bytes stream = concat({keep, Bytes(fft.begin(), fft.begin() + 60)});
  ColossusStreamDecoder d;
  d.feed(stream);
  ASSERT_TRUE(d.next().has_value());
  EXPECT_FALSE(d.next().has_value());
  EXPECT_TRUE(d.issues().empty());  // might still arrive
  d.finish();
  EXPECT_FALSE(d.next().has_value());
  ASSERT_EQ(d.issues().size(), 1u);
  EXPECT_EQ(d.issues()[0].kind, StreamIssueKind::kTruncatedMessage);
  EXPECT_EQ(d.issues()[0].offset, 22u);
  EXPECT_EQ(d.issues()[0].length, 60u);
  EXPECT_NE(d.issues()[0].message.find("60 bytes into the 136-byte FFT data message (type 30)"), std::string::npos)
      << d.issues()[0].message;
  EXPECT_EQ(code_of([&] { d.feed(keep); }), ErrorCode::kInvalidArgument);

  // Cut inside the header.
  ColossusStreamDecoder h;
  decode_all(h, concat({keep, Bytes(keep.begin(), keep.begin() + 10)}));
  ASSERT_EQ(h.issues().size(), 1u);
  EXPECT_EQ(h.issues()[0].kind, StreamIssueKind::kTruncatedMessage);
  EXPECT_NE(h.issues()[0].message.find("header"), std::string::npos);

  // finish() before draining keeps the complete messages.
  ColossusStreamDecoder early;
  early.feed(concat({keep, keep}));
  early.finish();
  EXPECT_TRUE(early.next().has_value());
  EXPECT_TRUE(early.next().has_value());
  EXPECT_FALSE(early.next().has_value());
  EXPECT_TRUE(early.issues().empty());
}

TEST(ColossusStream, StrictModeThrowsAtTheFirstIssue) {
  ColossusStreamDecoder::Options strict;
  strict.resynchronise = false;
  const Bytes keep = drtr::encode_colossus_message(ColossusMessageType::kKeepAlive);
  {
    ColossusStreamDecoder d(strict);
    d.feed(concat({keep, Bytes{0x42}, keep}));
    EXPECT_TRUE(d.next().has_value());
    const std::string m = message_of([&] { d.next(); });
    EXPECT_NE(m.find("stream byte 22"), std::string::npos) << m;
    EXPECT_EQ(message_of([&] { d.next(); }), m);  // stays at the issue, recorded once
    ASSERT_EQ(d.issues().size(), 1u);
    EXPECT_EQ(d.issue_count(), 1u);
    EXPECT_EQ(d.issues()[0].kind, StreamIssueKind::kGarbageSkipped);
  }
  {
    Bytes bad = keep;
    bad[16] = 9;
    ColossusStreamDecoder d(strict);
    d.feed(bad);
    EXPECT_EQ(code_of([&] { d.next(); }), ErrorCode::kFormat);
  }
  {
    Bytes big = keep;
    big[18] = 0x10;
    ColossusStreamDecoder d(strict);
    d.feed(big);
    EXPECT_NE(message_of([&] { d.next(); }).find("declares a payload"), std::string::npos);
  }
  {
    ColossusStreamDecoder d(strict);
    d.feed(Bytes(keep.begin(), keep.begin() + 20));
    EXPECT_FALSE(d.next().has_value());
    EXPECT_EQ(code_of([&] { d.finish(); }), ErrorCode::kTruncated);
  }
  {
    ColossusStreamDecoder d(strict);
    ColossusMessage m;
    m.offset = 99;
    EXPECT_EQ(code_of([&] { d.record_malformed_payload(m, "bad"); }), ErrorCode::kFormat);
  }
}

TEST(ColossusStream, MalformedPayloadRecordedByConsumerAndIssueCap) {
  ColossusStreamDecoder::Options o;
  o.max_recorded_issues = 3;
  ColossusStreamDecoder d(o);
  ColossusMessage m;
  m.type = ColossusMessageType::kFftData;
  m.offset = 44;
  d.record_malformed_payload(m, "data offset 3");
  ASSERT_EQ(d.issues().size(), 1u);
  EXPECT_EQ(d.issues()[0].kind, StreamIssueKind::kMalformedPayload);
  EXPECT_EQ(d.issues()[0].offset, 44u);
  EXPECT_NE(d.issues()[0].message.find("data offset 3"), std::string::npos);
  // Fake signatures with bad versions: one issue each, but only 3 recorded.
  Bytes bad = drtr::encode_colossus_message(ColossusMessageType::kKeepAlive);
  bad[16] = 0;
  Bytes stream;
  for (int i = 0; i < 50; ++i) stream.insert(stream.end(), bad.begin(), bad.end());
  decode_all(d, stream);
  EXPECT_EQ(d.issues().size(), 3u);
  // 1 malformed + 50 bad versions + 50 garbage runs (the 6 bytes after each bad signature; the
  // last run is 5 bytes) + 1 truncated header (the final 0x00, a possible signature start).
  EXPECT_EQ(d.issue_count(), 1u + 50u + 50u + 1u);
}

TEST(ColossusStream, MemoryStaysBoundedOverLongStreams) {
  std::mt19937 rng(3);
  const Bytes one = sample_stream(rng, 50);
  ColossusStreamDecoder d;
  std::size_t max_buffered = 0;
  std::uint64_t messages = 0;
  for (int rep = 0; rep < 200; ++rep) {
    for (std::size_t pos = 0; pos < one.size(); pos += 100) {
      d.feed(one.data() + pos, std::min<std::size_t>(100, one.size() - pos));
      while (d.next()) ++messages;
      max_buffered = std::max(max_buffered, d.buffered_bytes());
    }
  }
  d.finish();
  EXPECT_EQ(messages, 200u * 61u);
  EXPECT_LT(max_buffered, 200u);
  EXPECT_TRUE(d.issues().empty());
}

// ---------------------------------------------------------------------------------------------
// Scan assembly and the encoder round trip

std::vector<drtr::AssembledScan> assemble(const Bytes& stream,
                                          std::optional<drtr::SensorParameters> sensor = {},
                                          ScanAssembler::Options options = {}) {
  ColossusStreamDecoder d;
  d.feed(stream);
  d.finish();
  std::optional<ScanAssembler> assembler;
  if (sensor) assembler.emplace(*sensor, options);
  std::vector<drtr::AssembledScan> scans;
  while (auto m = d.next()) {
    if (m->type == ColossusMessageType::kConfiguration) {
      const auto c = drtr::parse_colossus_configuration(*m);
      if (assembler)
        assembler->configure(c);
      else
        assembler.emplace(c, options);
    } else if (drtr::is_colossus_fft_type(m->type)) {
      if (auto s = assembler->add(drtr::parse_colossus_fft(*m))) scans.push_back(std::move(*s));
    }
  }
  EXPECT_TRUE(d.issues().empty());
  if (assembler)
    if (auto s = assembler->flush()) scans.push_back(std::move(*s));
  return scans;
}

TEST(ScanAssembler, Ras6RoundTripAtEncoderWrap) {
  std::mt19937 rng(4);
  const auto ras6 = drtr::sensor_parameters<drtr::RAS6>();
  const auto s1 = make_scan(ras6, 8, kT0, rng, 100);
  const auto s2 = make_scan(ras6, 8, kT0 + 250000, rng, 500);
  // The stream joins the revolution before s1 mid-way: only its last 150 azimuths are sent.
  const auto s0 = make_scan(ras6, 8, kT0 - 250000, rng, 100 - 400);
  const auto head = slice(s0, 250, 150);
  drtr::ColossusScanEncodeOptions more;
  more.include_configuration = false;
  const Bytes stream = concat({drtr::encode_scan_stream(head, static_cast<std::uint16_t>(100 - 150), 8),
                               drtr::encode_scan_stream(s1, 100, 8, more),
                               drtr::encode_scan_stream(s2, 500, 8, more)});
  const auto scans = assemble(stream);
  ASSERT_EQ(scans.size(), 3u);
  EXPECT_FALSE(scans[0].complete);  // first, partial rotation
  EXPECT_EQ(scans[0].scan.azimuths(), 150);
  EXPECT_TRUE(scans[1].complete);
  EXPECT_TRUE(scans[2].complete);  // flushed, but a whole revolution
  EXPECT_EQ(scans[1].first_sweep_counter, 100);
  EXPECT_EQ(scans[1].last_sweep_counter, 499);
  EXPECT_EQ(scans[1].lost_azimuths, 0);
  EXPECT_EQ(scans[1].bit_width, 8);
  expect_same_scan(scans[1].scan, s1);
  expect_same_scan(scans[2].scan, s2);
  EXPECT_EQ(scans[1].scan.up_chirp[0], 1);  // sweep 100 is even: up-chirp
  EXPECT_EQ(scans[1].scan.up_chirp[1], 0);
  EXPECT_STREQ(scans[1].scan.sensor.name, "RAS6");
  EXPECT_EQ(scans[1].scan.encoder.front(), 0);
  EXPECT_EQ(scans[1].scan.encoder.back(), 5586);
  EXPECT_NO_THROW(scans[1].scan.validate());
}

TEST(ScanAssembler, Ras3SixteenBitRoundTrip) {
  std::mt19937 rng(5);
  const auto ras3 = drtr::sensor_parameters<drtr::RAS3>();
  const auto s = make_scan(ras3, 16, kT0, rng);
  const Bytes stream = drtr::encode_scan_stream(s, 65400, 16);  // crosses sweep counter 65535 -> 0
  const auto scans = assemble(stream);
  ASSERT_EQ(scans.size(), 1u);
  EXPECT_TRUE(scans[0].complete);
  EXPECT_EQ(scans[0].bit_width, 16);
  EXPECT_EQ(scans[0].lost_azimuths, 0);
  EXPECT_EQ(scans[0].first_sweep_counter, 65400);
  EXPECT_EQ(scans[0].last_sweep_counter, static_cast<std::uint16_t>(65400 + 399));
  expect_same_scan(scans[0].scan, s);
  EXPECT_GT(scans[0].scan.intensity.maxCoeff(), 255.0f);  // kept in 16-bit units
  EXPECT_EQ(scans[0].scan.encoder[1], 40);
  EXPECT_TRUE(std::all_of(scans[0].scan.up_chirp.begin(), scans[0].scan.up_chirp.end(),
                          [](std::uint8_t u) { return u == 1; }));
}

TEST(ScanAssembler, ChirpParityOption) {
  std::mt19937 rng(6);
  const auto ras6 = drtr::sensor_parameters<drtr::RAS6>();
  auto s = make_scan(ras6, 8, kT0, rng, 0);
  ScanAssembler::Options odd_up;
  odd_up.even_sweep_is_up_chirp = false;
  drtr::ColossusScanEncodeOptions enc;
  enc.even_sweep_is_up_chirp = false;
  for (auto& u : s.up_chirp) u = !u;
  const auto scans = assemble(drtr::encode_scan_stream(s, 0, 8, enc), {}, odd_up);
  ASSERT_EQ(scans.size(), 1u);
  EXPECT_EQ(scans[0].scan.up_chirp, s.up_chirp);
  EXPECT_EQ(scans[0].scan.up_chirp[0], 0);
  // A chirp pattern that contradicts the sweep parity cannot be sent.
  EXPECT_EQ(code_of([&] { drtr::encode_scan_stream(s, 0, 8); }), ErrorCode::kInvalidArgument);
}

TEST(ScanAssembler, LostAzimuthsCountedExactlyAcrossSweepWrap) {
  const auto sensor = tiny_sensor();  // 8 azimuths, encoder step 8
  ScanAssembler a(sensor);
  std::vector<drtr::AssembledScan> scans;
  auto add = [&](std::uint16_t sweep, int azimuth, std::int64_t t) {
    if (auto s = a.add(make_azimuth(sweep, static_cast<std::uint16_t>(azimuth * 8), t, 16)))
      scans.push_back(*s);
  };
  // Revolution 1: sweeps 65530..65537 (wrapping to 1) with 65533 and 0 lost.
  std::int64_t t = kT0;
  const int first[] = {65530, 65531, 65532, 65534, 65535, 1};
  const int first_az[] = {0, 1, 2, 4, 5, 7};
  for (int i = 0; i < 6; ++i) add(static_cast<std::uint16_t>(first[i]), first_az[i], t += 625);
  // Revolution 2 complete: sweeps 2..9.
  for (int i = 0; i < 8; ++i) add(static_cast<std::uint16_t>(2 + i), i, t += 625);
  // Revolution 3: sweeps 10..17 without 16; then sweep 18 (azimuth 0 of revolution 4) lost
  // over the wrap, and revolution 4 from azimuth 1 (sweep 19).
  for (int i = 0; i < 6; ++i) add(static_cast<std::uint16_t>(10 + i), i, t += 625);
  add(17, 7, t += 625);
  for (int i = 1; i < 8; ++i) add(static_cast<std::uint16_t>(18 + i), i, t += 625);
  if (auto s = a.flush()) scans.push_back(*s);
  ASSERT_EQ(scans.size(), 4u);
  EXPECT_EQ(scans[0].lost_azimuths, 2);
  EXPECT_EQ(scans[0].scan.azimuths(), 6);
  EXPECT_FALSE(scans[0].complete);
  EXPECT_EQ(scans[0].first_sweep_counter, 65530);
  EXPECT_EQ(scans[0].last_sweep_counter, 1);
  EXPECT_EQ(scans[1].lost_azimuths, 0);
  EXPECT_TRUE(scans[1].complete);
  EXPECT_EQ(scans[2].lost_azimuths, 1);  // sweep 16: azimuth 6
  EXPECT_EQ(scans[2].scan.azimuths(), 7);
  EXPECT_FALSE(scans[2].complete);
  // Sweep 18 (azimuth 0 of revolution 4) lost: it belongs to revolution 4.
  EXPECT_EQ(scans[3].lost_azimuths, 1);
  EXPECT_EQ(scans[3].scan.azimuths(), 7);
  EXPECT_FALSE(scans[3].complete);
  EXPECT_EQ(a.lost_azimuths(), 4u);
  EXPECT_EQ(a.scans_emitted(), 4u);
}

TEST(ScanAssembler, GapOverTheEncoderWrapIsSplitByEncoder) {
  const auto sensor = tiny_sensor();
  ScanAssembler a(sensor);
  std::int64_t t = kT0;
  for (int i = 0; i < 6; ++i) EXPECT_FALSE(a.add(make_azimuth(i, i * 8, t += 625, 16)));
  // Sweeps 6, 7 (azimuths 6, 7) and 8, 9 (azimuths 0, 1 of the next revolution) lost.
  auto s = a.add(make_azimuth(10, 16, t += 625, 16));
  ASSERT_TRUE(s);
  EXPECT_EQ(s->lost_azimuths, 2);
  auto rest = a.flush();
  ASSERT_TRUE(rest);
  EXPECT_EQ(rest->lost_azimuths, 2);
  EXPECT_EQ(rest->first_sweep_counter, 10);
}

TEST(ScanAssembler, SensorSelectionAndCrossChecks) {
  const auto ras6 = drtr::configuration_for_sensor(drtr::sensor_parameters<drtr::RAS6>());
  const auto ras3 = drtr::configuration_for_sensor(drtr::sensor_parameters<drtr::RAS3>());
  const auto cir = drtr::configuration_for_sensor(drtr::sensor_parameters<drtr::CIR204H>());
  EXPECT_STREQ(ScanAssembler::sensor_for_configuration(ras6).name, "RAS6");
  EXPECT_STREQ(ScanAssembler::sensor_for_configuration(ras3).name, "RAS3");
  EXPECT_STREQ(ScanAssembler::sensor_for_configuration(cir).name, "CIR204-H");
  auto odd = ras6;
  odd.range_in_bins = 1234;
  EXPECT_NE(message_of([&] { ScanAssembler::sensor_for_configuration(odd); }).find("no known sensor"),
            std::string::npos);
  auto ras3_wrong_bins = ras3;
  ras3_wrong_bins.range_in_bins = 6848;
  const std::string m = message_of([&] { ScanAssembler{ras3_wrong_bins}; });
  EXPECT_NE(m.find("6848 range bins, expected 1712"), std::string::npos) << m;
  EXPECT_EQ(code_of([&] { ScanAssembler::check_configuration(drtr::sensor_parameters<drtr::RAS6>(), ras3); }),
            ErrorCode::kInconsistent);
  auto few_azimuths = ras6;
  few_azimuths.azimuth_samples = 399;
  EXPECT_NE(message_of([&] { ScanAssembler{few_azimuths}; }).find("399 azimuth samples"),
            std::string::npos);
  // Exact protobuf resolution is adopted unless it is the table value at float precision.
  ScanAssembler same(ras6);
  EXPECT_EQ(same.sensor().range_resolution, drtr::RAS6::kRangeResolution);
  auto finer = ras6;
  finer.range_resolution_m = 0.0438f;
  ScanAssembler adopted(finer);
  EXPECT_EQ(adopted.sensor().range_resolution, static_cast<double>(0.0438f));
  ScanAssembler::Options keep;
  keep.adopt_configured_range_resolution = false;
  EXPECT_EQ(ScanAssembler(finer, keep).sensor().range_resolution, drtr::RAS6::kRangeResolution);
}

TEST(ScanAssembler, RejectsAzimuthsThatDoNotFitTheSensor) {
  ScanAssembler a(tiny_sensor());
  EXPECT_NE(message_of([&] { a.add(make_azimuth(0, 0, kT0, 15)); }).find("15 bins"), std::string::npos);
  EXPECT_EQ(code_of([&] { a.add(make_azimuth(0, 64, kT0, 16)); }), ErrorCode::kInconsistent);
  EXPECT_FALSE(a.add(make_azimuth(0, 0, kT0, 16, 8)));
  EXPECT_EQ(code_of([&] { a.add(make_azimuth(1, 8, kT0 + 1, 16, 16)); }), ErrorCode::kInconsistent);
  EXPECT_EQ(a.pending_azimuths(), 1);  // rejected azimuths are not added
}

TEST(ScanAssembler, StuckEncoderIsCutAtTheLimit) {
  ScanAssembler::Options o;
  o.max_azimuths_per_scan = 10;
  ScanAssembler a(tiny_sensor(), o);
  int emitted = 0;
  for (int i = 0; i < 35; ++i)
    if (auto s = a.add(make_azimuth(i, std::min(i, 63), kT0 + i, 16))) {
      ++emitted;
      EXPECT_EQ(s->scan.azimuths(), 10);
      EXPECT_FALSE(s->complete);
    }
  EXPECT_EQ(emitted, 3);
}

TEST(ColossusEncoder, RejectsWhatCannotBeSent) {
  std::mt19937 rng(8);
  auto s = make_scan(tiny_sensor(), 8, kT0, rng);
  s.intensity(3, 4) = 256.0f;
  EXPECT_NE(message_of([&] { drtr::encode_scan_stream(s, 0, 8); }).find("azimuth 3, bin 4"),
            std::string::npos);
  EXPECT_NO_THROW(drtr::encode_scan_stream(s, 0, 16));
  s.intensity(3, 4) = -0.5f;
  EXPECT_EQ(code_of([&] { drtr::encode_scan_stream(s, 0, 16); }), ErrorCode::kInvalidArgument);
  s.intensity(3, 4) = 0.0f;
  s.time_us[0] = 5;
  EXPECT_EQ(code_of([&] { drtr::encode_scan_stream(s, 0, 8); }), ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_of([&] { drtr::encode_scan_stream(s, 0, 12); }), ErrorCode::kInvalidArgument);
}

// ---------------------------------------------------------------------------------------------
// Random input must never crash, hang or read out of bounds (run under ASan in CI).

void consume(const Bytes& bytes, std::mt19937& rng) {
  ColossusStreamDecoder::Options o;
  o.max_payload_bytes = 4096;
  ColossusStreamDecoder d(o);
  ScanAssembler tiny(tiny_sensor());
  std::optional<ScanAssembler> configured;
  std::size_t pos = 0;
  while (pos < bytes.size()) {
    const std::size_t n = std::min<std::size_t>(1 + rng() % 64, bytes.size() - pos);
    d.feed(bytes.data() + pos, n);
    pos += n;
    while (auto m = d.next()) {
      try {
        if (m->type == ColossusMessageType::kConfiguration) {
          configured.emplace(drtr::parse_colossus_configuration(*m));
        } else if (drtr::is_colossus_fft_type(m->type)) {
          const auto a = drtr::parse_colossus_fft(*m);
          try {
            tiny.add(a);
          } catch (const Error&) {
          }
          if (configured) configured->add(a);
        }
      } catch (const Error& e) {
        d.record_malformed_payload(*m, e.what());
      }
    }
  }
  d.finish();
  while (d.next()) {
  }
  EXPECT_EQ(d.bytes_consumed(), bytes.size());
  EXPECT_EQ(d.buffered_bytes(), 0u);
}

TEST(ColossusFuzz, RandomAndMutatedBuffersNeverCrash) {
  std::mt19937 rng(20240601);
  std::mt19937 valid_rng(9);
  const Bytes valid = sample_stream(valid_rng, 12);
  const auto sig = drtr::kColossusSignature;
  for (int trial = 0; trial < 3000; ++trial) {
    Bytes b;
    switch (trial % 3) {
      case 0: {  // pure noise
        b.resize(rng() % 600);
        for (auto& x : b) x = static_cast<std::uint8_t>(rng());
        break;
      }
      case 1: {  // noise with signatures and plausible headers sprinkled in
        b.resize(rng() % 600);
        for (auto& x : b) x = static_cast<std::uint8_t>(rng() % 4 == 0 ? 0 : rng());
        for (int k = 0; k < 4 && b.size() > 40; ++k) {
          const std::size_t at = rng() % (b.size() - 30);
          std::copy(sig.begin(), sig.end(), b.begin() + static_cast<std::ptrdiff_t>(at));
          b[at + 16] = rng() % 8 == 0 ? 2 : 1;
          const std::uint8_t types[] = {1, 10, 30, 31, 99};
          b[at + 17] = types[rng() % 5];
          b[at + 18] = b[at + 19] = 0;
          b[at + 20] = static_cast<std::uint8_t>(rng() % 2);
        }
        break;
      }
      default: {  // a valid stream with a few bytes flipped, cut or duplicated
        b = valid;
        const int flips = 1 + static_cast<int>(rng() % 8);
        for (int k = 0; k < flips; ++k) b[rng() % b.size()] = static_cast<std::uint8_t>(rng());
        if (rng() % 2) b.resize(rng() % b.size());
        if (rng() % 4 == 0 && b.size() > 10) b.insert(b.end(), b.begin(), b.begin() + 10);
      }
    }
    consume(b, rng);
  }
}

}  // namespace
