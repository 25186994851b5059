// drtr/odometry/preprocessing.hpp: the per-azimuth scan preprocessing of DRO (ALGORITHMS.md
// section 2, "Scan preprocessing (reference behaviour)").
//
// Every azimuth row n of a polar scan is processed on its range window W = the bins m whose centre
// range r_m (section 0) lies in [min_range, max_range]; every bin outside W is 0 in the output.
//   (P1) row statistics over W:  mu_n = (1/|W|) sum_{m in W} z_nm,
//                                sigma_n = sqrt((1/|W|) sum_{m in W} (z_nm - mu_n)^2)
//        (population standard deviation, as the reference code: torch.std(unbiased=false));
//   (P2) threshold and clamp:    y_nm = max(0, z_nm - (mu_n + k * sigma_n)),  k = threshold_std;
//   (P3) Gaussian blur in range: b_nm = sum_{j=-h..h} g_j y_n(m+j),  g_j = exp(-j^2 / (2 s^2)) /
//        sum_i exp(-i^2 / (2 s^2)),  2h+1 = blur_taps, s = blur_sigma_bins, with y = 0 outside W
//        (zero padding at the window edges, so nothing leaks in from or out to ignored bins);
//   (P4) normalise by the row maximum: I_nm = b_nm / max_{m in W} b_nm. A row whose maximum is 0
//        (everything at or below its threshold) stays 0 and is counted as empty: no NaN ever.
// Only the non-zero pixels of I take part in the objective; PreprocessedScan::pixels lists them.
//
// Cost: O(N |W|) for the statistics and the threshold, plus taps per pixel above the threshold
// (the blur is spread from the sparse y, bit-identical to the dense sum); no allocation per row,
// and the overload taking a PreprocessedScan reuses its buffers, so a pipeline that keeps one
// allocates nothing once its pixel list has reached its largest size.
// Intensities must be finite (ScanImage::validate checks it); they are not re-checked here.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/sensor_traits.hpp"

namespace drtr {

/// Options of preprocess_scan. Defaults are the reference values of ALGORITHMS.md section 2.
struct PreprocessOptions {
  /// [m] nearest range used; bins whose centre range is below are 0. Negative (default -1): the
  /// scan's sensor.min_range (4 m on RAS6, 2.5 m on RAS3).
  double min_range_m = -1.0;
  /// [m] farthest range used; bins whose centre range is above are 0. Negative (default -1): the
  /// scan's sensor.max_range (70 m on RAS6, 68 m on RAS3). Must exceed the resolved min range.
  double max_range_m = -1.0;
  /// [row standard deviations] k of (P2): each row keeps what exceeds mean + k * std. Finite.
  /// Default 2.
  double threshold_std = 2.0;
  /// [bins] length 2h+1 of the Gaussian kernel of (P3), odd and >= 1 (1: no blur). Default 9.
  int blur_taps = 9;
  /// [bins] standard deviation s of the Gaussian kernel of (P3), > 0. Default 3.
  double blur_sigma_bins = 3.0;
};

/// One non-zero pixel of a preprocessed scan.
template <typename Scalar>
struct PreprocessedPixel {
  int row;       ///< azimuth index n
  int bin;       ///< range bin index m
  Scalar value;  ///< I_nm in (0, 1]
};

/// The output of preprocess_scan: the normalised image, its non-zero pixels and row statistics.
template <typename Scalar>
struct PreprocessedScan {
  using Pixel = PreprocessedPixel<Scalar>;

  /// N x M preprocessed intensities I_nm in [0, 1] (P4): 0 outside [first_bin, last_bin] and
  /// wherever the row did not exceed its threshold; each non-empty row has maximum exactly 1.
  ImageX<Scalar> image;
  /// The non-zero pixels of `image`, in row-major order (row n, then bin m increasing).
  std::vector<Pixel> pixels;
  /// First and last bin of the range window W (inclusive): the bins with centre range in
  /// [min_range, max_range].
  int first_bin = 0;
  int last_bin = -1;
  /// [m] the resolved range window.
  double min_range_m = 0.0;
  double max_range_m = 0.0;
  /// Per row n: mu_n and sigma_n of (P1) over W, in the scan's intensity units.
  std::vector<Scalar> row_mean;
  std::vector<Scalar> row_std;
  /// Per row n: max_{m in W} b_nm of (P4) before normalisation (0 on an empty row), in the scan's
  /// intensity units.
  std::vector<Scalar> row_max;
  /// Number of rows with no pixel above threshold (all 0 in `image`).
  int empty_rows = 0;

  /// Scratch of preprocess_scan (kernel g_j and the zero-padded row y), kept so that a reused
  /// PreprocessedScan allocates nothing; not part of the result.
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> scratch_kernel;
  std::vector<std::pair<int, int>> scratch_spans;  // [first, last] bins of a row that may be non-zero

  int azimuths() const { return static_cast<int>(image.rows()); }
  int bins() const { return static_cast<int>(image.cols()); }
  int window_bins() const { return last_bin - first_bin + 1; }
};

namespace detail {

/// Normalised Gaussian kernel g_j, j = -h..h, of (P3), computed in double then rounded.
template <typename Scalar>
void gaussian_kernel(int taps, double sigma, Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& kernel) {
  const int h = taps / 2;
  double sum = 0.0;
  for (int j = -h; j <= h; ++j)
    sum += std::exp(-static_cast<double>(j) * j / (2.0 * sigma * sigma));
  kernel.resize(taps);
  for (int j = -h; j <= h; ++j)
    kernel[j + h] =
        static_cast<Scalar>(std::exp(-static_cast<double>(j) * j / (2.0 * sigma * sigma)) / sum);
}

}  // namespace detail

/// Preprocesses `scan` into `out`, reusing its buffers (ALGORITHMS.md section 2, (P1)-(P4) above).
/// Throws Error(kInvalidArgument) for options outside their documented domain or a range window
/// that holds no bin of the scan.
template <typename Scalar>
void preprocess_scan(const ScanImage<Scalar>& scan, const PreprocessOptions& options,
                     PreprocessedScan<Scalar>& out) {
  ensure(options.blur_taps >= 1 && options.blur_taps % 2 == 1, ErrorCode::kInvalidArgument,
         "preprocessing: blur_taps must be odd and >= 1 (got " +
             std::to_string(options.blur_taps) + ")");
  ensure(std::isfinite(options.blur_sigma_bins) && options.blur_sigma_bins > 0,
         ErrorCode::kInvalidArgument,
         "preprocessing: blur_sigma_bins must be a positive number of bins (got " +
             std::to_string(options.blur_sigma_bins) + ")");
  ensure(std::isfinite(options.threshold_std), ErrorCode::kInvalidArgument,
         "preprocessing: threshold_std must be finite");
  const double min_range = options.min_range_m < 0 ? scan.sensor.min_range : options.min_range_m;
  const double max_range = options.max_range_m < 0 ? scan.sensor.max_range : options.max_range_m;
  ensure(std::isfinite(min_range) && std::isfinite(max_range) && min_range < max_range,
         ErrorCode::kInvalidArgument,
         "preprocessing: the range window needs min_range < max_range (got " +
             std::to_string(min_range) + " m and " + std::to_string(max_range) + " m)");

  const int rows = scan.azimuths();
  const int cols = scan.bins();
  ensure(rows > 0 && cols > 0, ErrorCode::kInvalidArgument,
         "preprocessing: the scan has no azimuths or no bins");
  // W = {m : min_range <= r_m <= max_range}; bin_of_range inverts r_m, and the 1e-9 bin slack
  // keeps a bin whose centre is exactly at a limit despite the rounding of that inverse.
  const int first = std::max(
      0, static_cast<int>(std::ceil(scan.sensor.bin_of_range(min_range) - 1e-9)));
  const int last = std::min(
      cols - 1, static_cast<int>(std::floor(scan.sensor.bin_of_range(max_range) + 1e-9)));
  ensure(first <= last, ErrorCode::kInvalidArgument,
         "preprocessing: the range window [" + std::to_string(min_range) + " m, " +
             std::to_string(max_range) + " m] holds no bin of a " + std::to_string(rows) + " x " +
             std::to_string(cols) + " scan");
  const int width = last - first + 1;
  const int h = options.blur_taps / 2;

  out.image.resize(rows, cols);
  out.pixels.clear();
  out.first_bin = first;
  out.last_bin = last;
  out.min_range_m = min_range;
  out.max_range_m = max_range;
  out.row_mean.assign(static_cast<std::size_t>(rows), Scalar(0));
  out.row_std.assign(static_cast<std::size_t>(rows), Scalar(0));
  out.row_max.assign(static_cast<std::size_t>(rows), Scalar(0));
  out.empty_rows = 0;

  auto& kernel = out.scratch_kernel;
  detail::gaussian_kernel(options.blur_taps, options.blur_sigma_bins, kernel);
  const Scalar* g = kernel.data();
  auto& spans = out.scratch_spans;

  for (int n = 0; n < rows; ++n) {
    const auto z = scan.intensity.row(n).segment(first, width);
    auto row = out.image.row(n);
    if (first > 0) row.head(first).setZero();
    if (last < cols - 1) row.tail(cols - 1 - last).setZero();
    auto b = row.segment(first, width);

    // (P1) in one pass, shifted by the row's first value against cancellation: Scalar sums over
    // blocks of 64 bins (vectorised; exact for 8-bit and 16-bit counts), double across blocks
    // (a 6848-bin float row loses digits in a single float sum).
    const Scalar shift = z[0];
    double s1 = 0, s2 = 0;
    for (int k = 0; k < width; k += 64) {
      const auto d = z.segment(k, std::min(64, width - k)).array() - shift;
      s1 += static_cast<double>(d.sum());
      s2 += static_cast<double>(d.square().sum());
    }
    const double mean_shifted = s1 / width;
    const double stddev = std::sqrt(std::max(0.0, s2 / width - mean_shifted * mean_shifted));
    const double mean = static_cast<double>(shift) + mean_shifted;
    out.row_mean[n] = static_cast<Scalar>(mean);
    out.row_std[n] = static_cast<Scalar>(stddev);

    // (P2) and (P3): y is sparse (a few percent of the bins exceed the threshold), so each
    // non-zero y_s is spread over b_{s-h..s+h} (zero padding: clipped to W). Every b_m receives
    // its terms in the order of the sum of (P3), g_j y_(m+j-h) for increasing j, so the result is
    // that of the dense sum to the last bit.
    const Scalar threshold = static_cast<Scalar>(mean + options.threshold_std * stddev);
    b.setZero();
    Scalar* bm = b.data();
    const Scalar* zm = z.data();
    // Blocks of 16 bins below the threshold are skipped; `spans` lists where b may be non-zero.
    spans.clear();
    for (int k = 0; k < width; k += 16) {
      const int k_end = std::min(width, k + 16);
      if (!(z.segment(k, k_end - k).maxCoeff() > threshold)) continue;
      const int lo = std::max(0, k - h), hi = std::min(width - 1, k_end - 1 + h);
      if (!spans.empty() && lo <= spans.back().second + 1)
        spans.back().second = hi;
      else
        spans.emplace_back(lo, hi);
      for (int s_bin = k; s_bin < k_end; ++s_bin) {
        const Scalar y = zm[s_bin] - threshold;
        if (!(y > Scalar(0))) continue;
        const int m0 = std::max(0, s_bin - h), m1 = std::min(width - 1, s_bin + h);
        for (int m = m0; m <= m1; ++m) bm[m] += g[s_bin + h - m] * y;
      }
    }

    // (P4) a division, not a product with the reciprocal, so the maximum becomes exactly 1.
    Scalar peak = 0;
    for (const auto& [lo, hi] : spans) peak = std::max(peak, b.segment(lo, hi - lo + 1).maxCoeff());
    if (!(peak > Scalar(0))) {
      ++out.empty_rows;
      continue;
    }
    out.row_max[n] = peak;
    // Listed from the stored values so the list and the image agree exactly (a float blur tail
    // can underflow to 0).
    for (const auto& [lo, hi] : spans) {
      b.segment(lo, hi - lo + 1) /= peak;
      for (int m = lo; m <= hi; ++m)
        if (bm[m] != Scalar(0)) out.pixels.push_back({n, first + m, bm[m]});
    }
  }
}

/// Preprocesses `scan` (ALGORITHMS.md section 2, (P1)-(P4) above) into a new PreprocessedScan.
/// Throws Error(kInvalidArgument) for options outside their documented domain.
template <typename Scalar>
PreprocessedScan<Scalar> preprocess_scan(const ScanImage<Scalar>& scan,
                                         const PreprocessOptions& options = {}) {
  PreprocessedScan<Scalar> out;
  preprocess_scan(scan, options, out);
  return out;
}

}  // namespace drtr
