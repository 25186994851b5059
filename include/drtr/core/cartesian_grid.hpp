// drtr/core/cartesian_grid.hpp: the square Cartesian image centred on the radar that smoothed
// scans and submaps live on, and polar-to-Cartesian conversion.
//
// Pixel (i, j) is the point x = -(i - c) * res, y = (j - c) * res (ALGORITHMS.md section 2): row i
// grows backwards (image up = radar forward), column j grows to the right (radar +y).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "drtr/core/bilinear.hpp"
#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"

namespace drtr {

template <typename Scalar>
struct CartesianGrid {
  using Point = Eigen::Matrix<Scalar, 2, 1>;

  Scalar resolution = Scalar(0.1);  ///< [m] per pixel
  int half = 1500;                  ///< pixels from the centre to the edge; size = 2 half + 1

  /// The grid covering a disc of `radius` [m] at `resolution` [m/pixel].
  static CartesianGrid from_radius(Scalar radius, Scalar resolution) {
    ensure(resolution > 0 && radius > 0 && std::isfinite(radius) && std::isfinite(resolution),
           ErrorCode::kInvalidArgument, "Cartesian grid radius and resolution must be positive");
    CartesianGrid grid;
    grid.resolution = resolution;
    grid.half = static_cast<int>(std::ceil(radius / resolution - Scalar(1e-6)));
    return grid;
  }

  int size() const { return 2 * half + 1; }
  Scalar center() const { return Scalar(half); }
  Scalar radius() const { return Scalar(half) * resolution; }

  /// [m] radar-frame point at the centre of pixel (i, j) (fractional indices allowed).
  Point point(Scalar i, Scalar j) const {
    return Point(-(i - center()) * resolution, (j - center()) * resolution);
  }
  /// Fractional pixel (i, j) of a radar-frame point [m]; the inverse of point().
  Eigen::Matrix<Scalar, 2, 1> pixel(const Point& p) const {
    return Eigen::Matrix<Scalar, 2, 1>(center() - p.x() / resolution,
                                       center() + p.y() / resolution);
  }
};

/// Converts a polar scan to the Cartesian grid: each pixel samples the scan bilinearly in the
/// (azimuth, range) plane at its (alpha, r), wrapping across 2 pi. Pixels beyond `max_range` [m],
/// beyond the last bin, before the first bin, or in lost azimuths are 0.
template <typename Scalar>
ImageX<Scalar> polar_to_cartesian(const ScanImage<Scalar>& scan, const CartesianGrid<Scalar>& grid,
                                  Scalar max_range = std::numeric_limits<Scalar>::infinity()) {
  const AzimuthIndex<Scalar> index(scan);
  const int n = grid.size();
  ImageX<Scalar> out = ImageX<Scalar>::Zero(n, n);
  const Scalar two_pi = Scalar(2 * M_PI);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const auto p = grid.point(Scalar(i), Scalar(j));
      const Scalar r = p.norm();
      if (r > max_range) continue;
      Scalar alpha = std::atan2(p.y(), p.x());  // clockwise from +x toward +y (y is right)
      if (alpha < 0) alpha += two_pi;
      const PolarSample<Scalar> s = sample_polar(scan, index, alpha, r);
      if (s.inside) out(i, j) = s.value;
    }
  }
  return out;
}

}  // namespace drtr
