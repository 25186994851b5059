// libFuzzer target: the polar PNG decoder must turn any bytes into a scan or a drtr::Error,
// never a crash, a hang, an out-of-bounds access or unbounded memory.
#include <cstddef>
#include <cstdint>

#include "drtr/io/polar_png.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  for (const bool full_rotation : {true, false}) {
    drtr::PolarPngReadOptions options;
    options.require_full_rotation = full_rotation;
    try {
      const drtr::ScanImagef scan = drtr::decode_polar_png(data, size, "fuzz", options);
      // A decoded scan must satisfy its own invariants and survive re-encoding.
      scan.validate("fuzz");
      (void)drtr::encode_polar_png(scan, drtr::PolarPngWriteOptions{0});
    } catch (const drtr::Error&) {
    }
  }
  return 0;
}
