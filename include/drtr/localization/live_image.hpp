// drtr/localization/live_image.hpp: the live image Mhat that DRL localizes against (ALGORITHMS.md
// section 4): the live smoothed scan around the live radar, blurred and min-max normalised,
// sampled bilinearly with its gradient, plus the occlusion profile that gates voxels.
//
//   (L1) patch: SmoothedScan::map_patch around the live radar, means over factor x factor map
//        pixels, factor = max(1, round(pixel_m / map resolution)) (0.2 m: 2 x 2 on RAS6, 4 x 4 on
//        RAS3); the patch frame P has the map's axes and its origin at the patch centre, so the
//        live radar sits at T_P_live = (R_map_live, t_map_live - centre).
//   (L2) blur: separable Gaussian of blur_sigma_m (0.3 m = the specified 3 px of the RAS6 map),
//        truncated at 3 sigma, zero padding.
//   (L3) normalise: Mhat = (B - min B) / (max B - min B).
//   (L4) sample: Mhat at p (patch frame, metres) bilinear, pixel (r, c) at x = -(r - h) px,
//        y = (c - h) px; returns the bilinear weights' sum of squares sum_i b_i^2 (for the weight
//        of DRL) and d Mhat / d p. Outside the patch: not sampled.
//   (L5) occlusion: per azimuth sector of the live radar (sectors of 360 / occlusion_sectors deg),
//        the range of the first pixel, marching out from min_range_m in steps of one pixel, with
//        Mhat >= occlusion_threshold, linear in azimuth between the sectors' centre rays; a point
//        is occluded when it lies farther than that range + occlusion_margin_m and the live image
//        is dark there (Mhat < occlusion_dark): the live radar cannot see it behind the first
//        strong return. (Without the second condition, the faint far side of a wall seen at
//        grazing incidence, which runs along the ray for metres, is gated from the side of the
//        corridor the live radar is nearer and the lateral estimate is pulled by ~3 cm per metre
//        of lateral offset; with it the gating removes only what the live radar cannot see.)
// build() reuses its buffers: after the first frame it allocates nothing.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/odometry/smoothed_scan.hpp"

namespace drtr {

struct LiveImageOptions {
  double pixel_m = 0.2;            ///< [m] (L1) pixel of Mhat; > 0
  double radius_m = 75.0;          ///< [m] (L1) half-side of the patch; > pixel_m
  double blur_sigma_m = 0.3;       ///< [m] (L2) >= 0 (0: no blur)
  bool occlusion_gating = true;    ///< (L5)
  int occlusion_sectors = 720;     ///< (L5) >= 8
  double occlusion_threshold = 0.3;  ///< (L5) normalised Mhat of a return that hides what is behind
  double occlusion_margin_m = 3.0;   ///< [m] (L5) depth of an object behind its first return
  double occlusion_dark = 0.05;      ///< (L5) normalised Mhat below which a point is unseen
  double min_range_m = 3.0;          ///< [m] (L5) nearer returns (the vehicle itself) never occlude

  void validate() const {
    ensure(std::isfinite(pixel_m) && pixel_m > 0 && std::isfinite(radius_m) && radius_m > pixel_m &&
               radius_m / pixel_m <= 20000 && std::isfinite(blur_sigma_m) && blur_sigma_m >= 0 &&
               occlusion_sectors >= 8 && std::isfinite(occlusion_threshold) &&
               std::isfinite(occlusion_margin_m) && occlusion_margin_m >= 0 &&
               std::isfinite(occlusion_dark) && std::isfinite(min_range_m) && min_range_m >= 0,
           ErrorCode::kInvalidArgument,
           "live image options: pixel > 0, radius > pixel, blur >= 0, >= 8 sectors, margin and "
           "minimum range >= 0");
  }
};

template <typename Scalar = float>
class LiveImage {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;

  /// (L1)-(L3), and (L5) when enabled, for the live radar at T_map_live in M's frame. Throws
  /// Error(kInvalidArgument) for bad options or a non-finite pose, Error(kNumerical) when the
  /// patch is constant (nothing to localize against: an empty map).
  void build(const SmoothedScan<Scalar>& M, const SE2<double>& T_map_live, const LiveImageOptions& options = {}) {
    options.validate();
    ensure(T_map_live.translation().allFinite() && T_map_live.unit_complex().allFinite(),
           ErrorCode::kInvalidArgument, "live image: the live pose is not finite");
    options_ = options;
    const double res = M.options().resolution_m;
    const int factor = std::max(1, static_cast<int>(std::lround(options.pixel_m / res)));
    pixel_m_ = factor * res;
    half_ = static_cast<int>(std::ceil(options.radius_m / pixel_m_));
    Vector2 centre;
    raw_ = M.map_patch(T_map_live.translation().cast<Scalar>(), half_, factor, &centre);  // (L1)
    T_patch_live_ = SE2<double>::from_unit_complex(T_map_live.unit_complex(),
                                                   T_map_live.translation() - centre.template cast<double>());
    blur(raw_, options.blur_sigma_m / pixel_m_);  // (L2): raw_ -> image_
    const Scalar lo = image_.minCoeff(), hi = image_.maxCoeff();  // (L3)
    ensure(std::isfinite(static_cast<double>(lo)) && std::isfinite(static_cast<double>(hi)),
           ErrorCode::kNumerical, "live image: the smoothed scan holds NaN or Inf");
    ensure(hi > lo, ErrorCode::kNumerical, "live image: the live smoothed scan is empty");
    image_ = (image_.array() - lo) * (Scalar(1) / (hi - lo));
    if (options.occlusion_gating) build_occlusion();
  }

  /// The live radar in the patch frame P.
  const SE2<double>& T_patch_live() const { return T_patch_live_; }
  double pixel_m() const { return pixel_m_; }
  const ImageX<Scalar>& image() const { return image_; }
  const LiveImageOptions& options() const { return options_; }

  /// (L4) at p [m] in the patch frame: false outside the patch (value, gradient untouched).
  bool sample(double px, double py, double& value, double& sum_b2, double& d_dx, double& d_dy) const {
    const double inv = 1.0 / pixel_m_;
    const double fr = half_ - px * inv, fc = half_ + py * inv;
    const double last = static_cast<double>(image_.rows() - 1);
    if (!(fr >= 0 && fr < last && fc >= 0 && fc < last)) return false;
    const int r0 = static_cast<int>(fr), c0 = static_cast<int>(fc);
    const double u = fr - r0, v = fc - c0;
    const Scalar* a = image_.data() + static_cast<Eigen::Index>(r0) * image_.cols() + c0;
    const Scalar* b = a + image_.cols();
    const double m00 = a[0], m01 = a[1], m10 = b[0], m11 = b[1];
    const double top = m00 + v * (m01 - m00), bottom = m10 + v * (m11 - m10);
    value = top + u * (bottom - top);
    const double d_du = bottom - top;                                    // d value / d fr
    const double d_dv = (1 - u) * (m01 - m00) + u * (m11 - m10);        // d value / d fc
    d_dx = -d_du * inv;
    d_dy = d_dv * inv;
    const double w00 = (1 - u) * (1 - v), w01 = (1 - u) * v, w10 = u * (1 - v), w11 = u * v;
    sum_b2 = w00 * w00 + w01 * w01 + w10 * w10 + w11 * w11;
    return true;
  }

  /// (L5) for a point y [m] in the live radar's frame (x forward, y right). Always false when
  /// gating is off.
  bool occluded(const Eigen::Vector2d& y) const {
    if (!options_.occlusion_gating || first_hit_.empty()) return false;
    if (!(y.norm() > first_hit(std::atan2(y.y(), y.x())) + options_.occlusion_margin_m)) return false;
    const Eigen::Vector2d p = T_patch_live_ * y;
    double value, b2, dx, dy;
    return !sample(p.x(), p.y(), value, b2, dx, dy) || value < options_.occlusion_dark;
  }
  /// (L5) [m] the first strong return's range at azimuth a [rad], linear between the sectors'
  /// centre rays (next to a sector without one, the nearer sector's: finite or infinite).
  double first_hit(double azimuth) const {
    const int n = options_.occlusion_sectors;
    double t = azimuth / (2 * M_PI);
    t -= std::floor(t);
    const double u = t * n - 0.5, below = std::floor(u), f = u - below;
    const int k0 = (static_cast<int>(below) + n) % n, k1 = (k0 + 1) % n;
    const double r0 = first_hit_[static_cast<std::size_t>(k0)], r1 = first_hit_[static_cast<std::size_t>(k1)];
    if (std::isinf(r0) || std::isinf(r1)) return f < 0.5 ? r0 : r1;  // the nearer sector's
    return (1 - f) * r0 + f * r1;
  }
  /// (L5) [m] the first strong return's range per sector (infinity where there is none).
  const std::vector<double>& occlusion_profile() const { return first_hit_; }

 private:
  // (L2): separable Gaussian, zero padding, raw_ -> image_ (through tmp_).
  void blur(const ImageX<Scalar>& in, double sigma_px) {
    const Eigen::Index n = in.rows(), m = in.cols();
    if (sigma_px <= 0) {
      image_ = in;
      return;
    }
    const int radius = std::max(1, static_cast<int>(std::ceil(3 * sigma_px)));
    kernel_.resize(static_cast<std::size_t>(2 * radius + 1));
    double sum = 0;
    for (int t = -radius; t <= radius; ++t) sum += kernel_[static_cast<std::size_t>(t + radius)] = std::exp(-0.5 * t * t / (sigma_px * sigma_px));
    for (double& k : kernel_) k /= sum;
    tmp_.setZero(n, m);
    for (int t = -radius; t <= radius; ++t) {  // along columns (memory order)
      const Scalar k = static_cast<Scalar>(kernel_[static_cast<std::size_t>(t + radius)]);
      const Eigen::Index lo = std::max<Eigen::Index>(0, -t), len = m - std::abs(t);
      if (len <= 0) continue;
      tmp_.middleCols(lo, len) += k * in.middleCols(lo + t, len);
    }
    image_.setZero(n, m);
    for (int t = -radius; t <= radius; ++t) {  // along rows
      const Scalar k = static_cast<Scalar>(kernel_[static_cast<std::size_t>(t + radius)]);
      const Eigen::Index lo = std::max<Eigen::Index>(0, -t), len = n - std::abs(t);
      if (len <= 0) continue;
      image_.middleRows(lo, len) += k * tmp_.middleRows(lo + t, len);
    }
  }

  // (L5): march each sector's centre ray out from min_range in steps of one pixel.
  void build_occlusion() {
    const int n = options_.occlusion_sectors;
    first_hit_.assign(static_cast<std::size_t>(n), std::numeric_limits<double>::infinity());
    const double max_range = half_ * pixel_m_;
    const Eigen::Matrix2d R = T_patch_live_.rotation_matrix();
    const Eigen::Vector2d t = T_patch_live_.translation();
    for (int k = 0; k < n; ++k) {
      const double a = 2 * M_PI * (k + 0.5) / n;
      const Eigen::Vector2d dir = R * Eigen::Vector2d(std::cos(a), std::sin(a));
      for (double r = options_.min_range_m; r < max_range; r += pixel_m_) {
        const Eigen::Vector2d p = t + r * dir;
        double value, b2, dx, dy;
        if (!sample(p.x(), p.y(), value, b2, dx, dy)) break;
        if (value >= options_.occlusion_threshold) {
          first_hit_[static_cast<std::size_t>(k)] = r;
          break;
        }
      }
    }
  }

  LiveImageOptions options_;
  double pixel_m_ = 0.2;
  int half_ = 0;
  SE2<double> T_patch_live_;
  ImageX<Scalar> raw_, tmp_, image_;
  std::vector<double> kernel_;
  std::vector<double> first_hit_;
};

}  // namespace drtr
