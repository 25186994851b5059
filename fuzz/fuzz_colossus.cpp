// libFuzzer entry point for the Colossus TCP decoding path: stream framing (resynchronising),
// the configuration and FFT payload parsers, and scan assembly.
//
// The input is split into chunks whose sizes come from its first byte, so the fuzzer also
// explores messages split across feed() calls. Every drtr::Error is an expected outcome for bad
// input; anything else (a crash, a sanitizer report, an uncaught exception, a hang) is a bug.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <optional>

#include "drtr/core/error.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/io/colossus_decoder.hpp"
#include "drtr/io/colossus_message.hpp"
#include "drtr/io/scan_assembler.hpp"

namespace {

/// A sensor small enough that random FFT payloads often have the right bin count.
drtr::SensorParameters tiny_sensor() {
  drtr::SensorParameters s = drtr::sensor_parameters<drtr::CTS350X>();
  s.name = "fuzz";
  s.bins = 8;
  s.encoder_size = 64;
  s.azimuths = 8;
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::size_t chunk = size > 0 ? 1 + data[0] % 97 : 1;
  drtr::ColossusStreamDecoder::Options options;
  options.resynchronise = true;
  options.max_payload_bytes = 1 << 16;  // keeps each run's memory small
  drtr::ColossusStreamDecoder decoder(options);
  drtr::ScanAssembler tiny(tiny_sensor());
  std::optional<drtr::ScanAssembler> configured;  // from the stream's configuration message

  auto consume = [&](const drtr::ColossusMessage& message) {
    try {
      if (message.type == drtr::ColossusMessageType::kConfiguration) {
        const drtr::ColossusConfiguration c = drtr::parse_colossus_configuration(message);
        if (configured)
          configured->configure(c);
        else
          configured.emplace(c);
      } else if (drtr::is_colossus_fft_type(message.type)) {
        const drtr::ColossusFftAzimuth azimuth = drtr::parse_colossus_fft(message);
        try {
          tiny.add(azimuth);
        } catch (const drtr::Error&) {
        }
        if (configured) configured->add(azimuth);
      }
    } catch (const drtr::Error& e) {
      decoder.record_malformed_payload(message, e.what());
    }
  };

  for (std::size_t pos = 0; pos < size; pos += chunk) {
    decoder.feed(data + pos, std::min(chunk, size - pos));
    while (auto message = decoder.next()) consume(*message);
  }
  decoder.finish();
  while (auto message = decoder.next()) consume(*message);
  tiny.flush();
  if (configured) configured->flush();
  // Invariants: every byte is accounted for and nothing is left buffered.
  if (decoder.bytes_consumed() != size || decoder.buffered_bytes() != 0) __builtin_trap();
  return 0;
}
