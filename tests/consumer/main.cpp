// Uses the installed package: the math target (SE2) and the io target (PNG scan round trip in
// memory). Exits non-zero if anything disagrees.
#include <drtr/drtr.hpp>

#include <cmath>
#include <cstdio>

int main() {
  const drtr::SE2d T = drtr::SE2d::exp(drtr::SE2d::Tangent(1.0, -2.0, 0.3));
  const drtr::SE2d::Tangent xi = T.log();
  if (std::abs(xi[0] - 1.0) > 1e-12 || std::abs(xi[2] - 0.3) > 1e-12) return 1;

  auto scan = drtr::ScanImagef::zeros(drtr::sensor_parameters<drtr::RAS6>(), 400, 6848);
  for (int n = 0; n < scan.azimuths(); ++n) {
    scan.time_us[n] = 1733239501859565 + 625 * n;
    scan.intensity(n, n % 6848) = 200.0f;
  }
  const std::vector<std::uint8_t> png = drtr::encode_polar_png(scan);
  const drtr::ScanImagef back = drtr::decode_polar_png(png.data(), png.size(), "memory");
  if (back.azimuths() != 400 || back.intensity(7, 7) != 200.0f) return 2;
  std::printf("drtr consumer: ok\n");
  return 0;
}
