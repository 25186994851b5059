// drtr/sim/radiometry.hpp: the radiometric statistics a simulated scan is calibrated on, computed
// the same way for a real and a simulated scan (issue 3, point 8).
//
// The statistics of shared/data/navtech/boreas_rt_ras6_single_frame/README.md:
//   - per range band (4-20, 20-70, 70-150, 150-300 m): mean, median and standard deviation of the
//     intensities, and the fall-off of the mean and median relative to the nearest band;
//   - the fraction of 4-70 m pixels above the row mean + 2 row std (mean and std over the row's
//     4-70 m pixels: the DRO preprocessing rule of ALGORITHMS.md section 2 on the DRO band);
//   - runs of consecutive above-threshold bins: count per row, median and 90th-percentile width;
//   - radial streaks: the coefficient of variation (std / mean over azimuths) of the per-azimuth
//     mean intensity, over the whole usable row (4 m to the last bin) and over the far band
//     (70 m on), where whole bright azimuths dominate.
// Intensities are in the scan's own units (0-255 for 8-bit scans).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "drtr/core/scan_image.hpp"

namespace drtr::sim {

struct RadiometryBand {
  double min_range = 0;                     ///< [m]
  double max_range = 0;                     ///< [m]
  double mean = 0, median = 0, stddev = 0;  ///< [intensity units]
  std::int64_t pixels = 0;
};

struct RadiometryStatistics {
  std::array<RadiometryBand, 4> bands;  ///< 4-20, 20-70, 70-150, 150-300 m
  /// mean of band k / mean of band 0 (k = 1..3; entry 0 is 1).
  std::array<double, 4> mean_falloff{};
  /// median of band k / median of band 0.
  std::array<double, 4> median_falloff{};
  double fraction_above = 0;    ///< of 4-70 m pixels above row mean + 2 row std
  double runs_per_row = 0;      ///< runs of consecutive above-threshold bins in 4-70 m per row
  double run_width_median = 0;  ///< [bins]
  double run_width_p90 = 0;     ///< [bins]
  double streak_cv = 0;         ///< CV of per-azimuth means over 4 m .. last bin
  double streak_cv_far = 0;     ///< CV of per-azimuth means over 70 m .. last bin
};

namespace detail {
inline double median_of(std::vector<float>* v) {
  if (v->empty()) return 0;
  auto mid = v->begin() + static_cast<std::ptrdiff_t>(v->size() / 2);
  std::nth_element(v->begin(), mid, v->end());
  return *mid;
}
inline double cv_of(const std::vector<double>& v) {
  if (v.empty()) return 0;
  double mean = 0;
  for (double x : v) mean += x;
  mean /= static_cast<double>(v.size());
  double var = 0;
  for (double x : v) var += (x - mean) * (x - mean);
  var /= static_cast<double>(v.size());
  return mean > 0 ? std::sqrt(var) / mean : 0;
}
}  // namespace detail

/// The statistics above for one scan (bin m at range sensor.range_of_bin(m)).
template <typename Scalar>
RadiometryStatistics radiometry_statistics(const ScanImage<Scalar>& scan) {
  RadiometryStatistics st;
  const int n_az = scan.azimuths(), n_bins = scan.bins();
  const double edges[5] = {4, 20, 70, 150, 300};
  std::vector<double> range(n_bins);
  for (int m = 0; m < n_bins; ++m) range[m] = scan.sensor.range_of_bin(m);

  for (int b = 0; b < 4; ++b) {
    RadiometryBand& band = st.bands[b];
    band.min_range = edges[b];
    band.max_range = edges[b + 1];
    std::vector<float> values;
    double sum = 0, sum2 = 0;
    for (int n = 0; n < n_az; ++n)
      for (int m = 0; m < n_bins; ++m) {
        if (range[m] < edges[b] || range[m] >= edges[b + 1]) continue;
        const double v = static_cast<double>(scan.intensity(n, m));
        values.push_back(static_cast<float>(v));
        sum += v;
        sum2 += v * v;
      }
    band.pixels = static_cast<std::int64_t>(values.size());
    if (values.empty()) continue;
    band.mean = sum / values.size();
    band.stddev = std::sqrt(std::max(0.0, sum2 / values.size() - band.mean * band.mean));
    band.median = detail::median_of(&values);
  }
  for (int b = 0; b < 4; ++b) {
    st.mean_falloff[b] = st.bands[0].mean > 0 ? st.bands[b].mean / st.bands[0].mean : 0;
    st.median_falloff[b] = st.bands[0].median > 0 ? st.bands[b].median / st.bands[0].median : 0;
  }

  // Threshold rule on the 4-70 m band, per row.
  std::int64_t above = 0, total = 0, runs = 0;
  std::vector<float> widths;
  for (int n = 0; n < n_az; ++n) {
    double sum = 0, sum2 = 0;
    int count = 0;
    for (int m = 0; m < n_bins; ++m) {
      if (range[m] < 4 || range[m] >= 70) continue;
      const double v = static_cast<double>(scan.intensity(n, m));
      sum += v;
      sum2 += v * v;
      ++count;
    }
    if (count == 0) continue;
    const double mean = sum / count;
    const double threshold = mean + 2 * std::sqrt(std::max(0.0, sum2 / count - mean * mean));
    int run = 0;
    for (int m = 0; m <= n_bins; ++m) {
      const bool inside = m < n_bins && range[m] >= 4 && range[m] < 70;
      const bool hot = inside && static_cast<double>(scan.intensity(n, m)) > threshold;
      if (inside) ++total;
      if (hot) {
        ++above;
        ++run;
      } else if (run > 0) {
        widths.push_back(static_cast<float>(run));
        ++runs;
        run = 0;
      }
    }
  }
  st.fraction_above = total > 0 ? static_cast<double>(above) / total : 0;
  st.runs_per_row = n_az > 0 ? static_cast<double>(runs) / n_az : 0;
  if (!widths.empty()) {
    std::sort(widths.begin(), widths.end());
    st.run_width_median = widths[widths.size() / 2];
    st.run_width_p90 = widths[widths.size() * 9 / 10];
  }

  // Radial streaks: spread of the per-azimuth mean.
  std::vector<double> row_mean(n_az), row_mean_far(n_az);
  for (int n = 0; n < n_az; ++n) {
    double a = 0, b = 0;
    int ca = 0, cb = 0;
    for (int m = 0; m < n_bins; ++m) {
      if (range[m] < 4) continue;
      const double v = static_cast<double>(scan.intensity(n, m));
      a += v;
      ++ca;
      if (range[m] >= 70) {
        b += v;
        ++cb;
      }
    }
    row_mean[n] = ca > 0 ? a / ca : 0;
    row_mean_far[n] = cb > 0 ? b / cb : 0;
  }
  st.streak_cv = detail::cv_of(row_mean);
  st.streak_cv_far = detail::cv_of(row_mean_far);
  return st;
}

}  // namespace drtr::sim
