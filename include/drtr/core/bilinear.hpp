// drtr/core/bilinear.hpp: bilinear sampling of an image with its gradient, optionally wrapping
// around in rows (the azimuth axis of a polar scan), and sampling a polar scan at (alpha, r).
//
// Pixel (r, c) has its centre at the integer coordinates (r, c). The interpolant inside the cell
// with corners I00 = I(r0,c0), I01 = I(r0,c1), I10 = I(r1,c0), I11 = I(r1,c1) and fractions
// (fr, fc) is
//   I = (1-fr)(1-fc) I00 + (1-fr) fc I01 + fr (1-fc) I10 + fr fc I11,
// whose partial derivatives are returned as d_row and d_col (per pixel). The sum of the squared
// bilinear weights, sum_i b_i^2, is returned too: DRL's weight (ALGORITHMS.md section 4) needs it.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "drtr/core/scan_image.hpp"

namespace drtr {

template <typename Scalar>
struct BilinearSample {
  Scalar value = 0;           ///< interpolated intensity (0 when outside)
  Scalar d_row = 0;           ///< d value / d row [intensity per pixel]
  Scalar d_col = 0;           ///< d value / d col [intensity per pixel]
  Scalar weight_sq_sum = 0;   ///< sum of the four squared bilinear weights, in [0.25, 1]
  bool inside = false;        ///< false when (row, col) is outside the image
};

enum class RowWrap { kNone, kWrap };

/// Samples `image` at fractional (row, col). Columns never wrap; rows wrap when `wrap` is kWrap
/// (row -0.5 then lies halfway between the last and the first row). The image must be at least
/// 2 x 2; outside samples have inside == false and zero value and gradient.
template <typename Derived, typename Scalar = typename Derived::Scalar>
BilinearSample<Scalar> sample_bilinear(const Eigen::MatrixBase<Derived>& image, Scalar row,
                                       Scalar col, RowWrap wrap = RowWrap::kNone) {
  BilinearSample<Scalar> s;
  const Eigen::Index rows = image.rows();
  const Eigen::Index cols = image.cols();
  if (rows < 2 || cols < 2 || !(col >= 0) || !(col <= Scalar(cols - 1))) return s;
  if (wrap == RowWrap::kNone && (!(row >= 0) || !(row <= Scalar(rows - 1)))) return s;
  if (!std::isfinite(row)) return s;

  Eigen::Index c0 = static_cast<Eigen::Index>(std::floor(col));
  if (c0 >= cols - 1) c0 = cols - 2;  // col == cols - 1: the last cell with fraction 1
  const Scalar fc = col - Scalar(c0);
  Eigen::Index r0;
  Eigen::Index r1;
  Scalar fr;
  if (wrap == RowWrap::kWrap) {
    const Scalar fl = std::floor(row);
    fr = row - fl;
    r0 = static_cast<Eigen::Index>(fl) % rows;
    if (r0 < 0) r0 += rows;
    r1 = r0 + 1 == rows ? 0 : r0 + 1;
  } else {
    r0 = static_cast<Eigen::Index>(std::floor(row));
    if (r0 >= rows - 1) r0 = rows - 2;
    fr = row - Scalar(r0);
    r1 = r0 + 1;
  }
  const Scalar i00 = image(r0, c0), i01 = image(r0, c0 + 1);
  const Scalar i10 = image(r1, c0), i11 = image(r1, c0 + 1);
  const Scalar w00 = (1 - fr) * (1 - fc), w01 = (1 - fr) * fc, w10 = fr * (1 - fc), w11 = fr * fc;
  s.value = w00 * i00 + w01 * i01 + w10 * i10 + w11 * i11;
  s.d_row = (1 - fc) * (i10 - i00) + fc * (i11 - i01);
  s.d_col = (1 - fr) * (i01 - i00) + fr * (i11 - i10);
  s.weight_sq_sum = w00 * w00 + w01 * w01 + w10 * w10 + w11 * w11;
  s.inside = true;
  return s;
}

/// Maps an azimuth angle to a fractional row of a scan using the scan's own per-row angles, so
/// scans with irregular or missing azimuths are handled. Rows are interpolated cyclically (the
/// last row's neighbour is row 0); a query falling in a gap wider than `max_gap_factor` times the
/// nominal spacing 2 pi / sensor.azimuths (lost azimuths, or the open end of a partial scan) is
/// reported as not covered.
template <typename Scalar>
class AzimuthIndex {
 public:
  explicit AzimuthIndex(const ScanImage<Scalar>& scan, Scalar max_gap_factor = Scalar(1.5))
      : start_(scan.angle.empty() ? Scalar(0) : scan.angle.front()) {
    const Scalar two_pi = Scalar(2 * M_PI);
    relative_.reserve(scan.angle.size() + 1);
    for (const Scalar a : scan.angle) {
      Scalar rel = a - start_;
      if (rel < 0) rel += two_pi;
      relative_.push_back(rel);
    }
    relative_.push_back(two_pi);  // row 0 again, one revolution on
    max_gap_ = max_gap_factor * two_pi / Scalar(std::max(1, scan.sensor.azimuths));
  }

  /// Fractional row of angle alpha [rad] (any value; taken modulo 2 pi), and d row / d alpha.
  /// Returns false when alpha falls in a gap wider than the allowed one.
  bool row_of(Scalar alpha, Scalar* row, Scalar* d_row_d_alpha = nullptr) const {
    const Scalar two_pi = Scalar(2 * M_PI);
    const std::size_t n_rows = relative_.size() - 1;
    if (n_rows < 2 || !std::isfinite(alpha)) return false;
    Scalar rel = std::fmod(alpha - start_, two_pi);
    if (rel < 0) rel += two_pi;
    if (rel >= two_pi) rel = 0;
    const auto it = std::upper_bound(relative_.begin(), relative_.end(), rel);
    const std::size_t n = static_cast<std::size_t>(it - relative_.begin()) - 1;
    const Scalar gap = relative_[n + 1] - relative_[n];
    if (!(gap > 0) || gap > max_gap_) return false;
    *row = Scalar(n) + (rel - relative_[n]) / gap;
    if (d_row_d_alpha) *d_row_d_alpha = Scalar(1) / gap;
    return true;
  }

 private:
  Scalar start_;
  Scalar max_gap_;
  std::vector<Scalar> relative_;  // row angles relative to row 0, increasing, then 2 pi
};

template <typename Scalar>
struct PolarSample {
  Scalar value = 0;        ///< interpolated intensity
  Scalar d_alpha = 0;      ///< d value / d alpha [intensity per rad]
  Scalar d_range = 0;      ///< d value / d r [intensity per m]
  Scalar weight_sq_sum = 0;
  bool inside = false;     ///< false outside the bins or in a gap of lost azimuths
};

/// Samples a polar scan at azimuth alpha [rad] and range r [m], bilinear in the (azimuth, range)
/// plane and wrapping across 2 pi.
template <typename Scalar>
PolarSample<Scalar> sample_polar(const ScanImage<Scalar>& scan, const AzimuthIndex<Scalar>& index,
                                 Scalar alpha, Scalar range) {
  PolarSample<Scalar> out;
  Scalar row, d_row_d_alpha;
  if (!index.row_of(alpha, &row, &d_row_d_alpha)) return out;
  const Scalar col = static_cast<Scalar>(scan.sensor.bin_of_range(static_cast<double>(range)));
  const BilinearSample<Scalar> s = sample_bilinear(scan.intensity, row, col, RowWrap::kWrap);
  if (!s.inside) return out;
  out.value = s.value;
  out.d_alpha = s.d_row * d_row_d_alpha;
  out.d_range = s.d_col / static_cast<Scalar>(scan.sensor.range_resolution);
  out.weight_sq_sum = s.weight_sq_sum;
  out.inside = true;
  return out;
}

}  // namespace drtr
