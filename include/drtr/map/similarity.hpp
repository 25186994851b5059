// drtr/map/similarity.hpp: the similarity score between two smoothed scans (ALGORITHMS.md
// section 3), which decides where teach creates a submap.
//
// Images M_i and M_j are square Cartesian grids centred on their radar frames i and j (pixel (r, c)
// at x = -(r - h) res, y = (c - h) res, core/cartesian_grid.hpp), related by the odometry T_i_j:
//   (SIM1) s = sum_x M_i(T_i_j x) M_j(x) / sum_x M_i(x)^2,
// the sums over the grid of j (numerator, M_i sampled bilinearly, 0 outside its grid) and of i
// (denominator). The paper prints the denominator as sum M_j; the squared image is used instead,
// so that s = 1 exactly for an identical image and s falls towards 0 as the images differ.
// Properties (tested): s(M, M, I) = 1; s falls monotonically as M_j is shifted or rotated
// against M_i; s is unchanged when both images are scaled by one factor; and the numerator is
// symmetric, so s_ij sum M_i^2 = s_ji sum M_j^2 with T_j_i = T_i_j^-1 (up to the bilinear
// resampling): s itself is symmetric exactly when the two images carry the same energy.
//   (SIM2) as the specification allows, both images are first reduced to half resolution (2 x 2
//        means) and blurred with the 3 x 3 binomial kernel [1 2 1]^T [1 2 1] / 16: a quarter of
//        the pixels, and a score that degrades smoothly with sub-pixel misalignment.
// Cost: O(pixels of M_j / 4) bilinear samples; only non-zero pixels of the reduced M_j are visited.
// A pure translation (rotation exactly the identity, as in teach) shares the bilinear weights over
// all pixels: the numerator is then at most 4 shifted whole-image dot products (vectorised).
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <string>

#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"

namespace drtr {

struct SimilarityOptions {
  /// (SIM2): reduce to half resolution and blur before scoring. false: score the images as given.
  bool half_resolution = true;
};

namespace detail {

// (SIM2), first half: 2 x 2 means (an odd last row/column is averaged with zeros).
template <typename Scalar>
ImageX<Scalar> half_resolution(const ImageX<Scalar>& m) {
  const Eigen::Index rows = (m.rows() + 1) / 2, cols = (m.cols() + 1) / 2;
  ImageX<Scalar> half = ImageX<Scalar>::Zero(rows, cols);
  for (Eigen::Index r = 0; r < m.rows(); ++r)  // ImageX is row-major
    for (Eigen::Index c = 0; c < m.cols(); ++c) half(r / 2, c / 2) += Scalar(0.25) * m(r, c);
  return half;
}

// (SIM2), second half: the 3 x 3 binomial blur [1 2 1]^T [1 2 1] / 16 with zero padding, in one
// pass: the row pass v = (2 m + left + right) / 4 of rows r - 1, r, r + 1 kept in a ring of 3,
// then out row r = (2 v_r + v_{r-1} + v_{r+1}) / 4 (shifted vector block sums, vectorised).
template <typename Scalar>
ImageX<Scalar> binomial_blur3(const ImageX<Scalar>& m) {
  const Eigen::Index rows = m.rows(), cols = m.cols();
  const Scalar q = Scalar(0.25);
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> across(3, cols);
  auto row_pass = [&](Eigen::Index r) {
    auto v = across.row(r % 3);
    v = Scalar(0.5) * m.row(r);
    if (cols > 1) {
      v.tail(cols - 1) += q * m.row(r).head(cols - 1);
      v.head(cols - 1) += q * m.row(r).tail(cols - 1);
    }
  };
  ImageX<Scalar> out(rows, cols);
  if (rows > 0) row_pass(0);
  for (Eigen::Index r = 0; r < rows; ++r) {
    if (r + 1 < rows) row_pass(r + 1);  // overwrites row r - 2, no longer needed
    auto o = out.row(r);
    o = Scalar(0.5) * across.row(r % 3);
    if (r > 0) o += q * across.row((r - 1) % 3);
    if (r + 1 < rows) o += q * across.row((r + 1) % 3);
  }
  return out;
}

// True when every element of m is finite: x * 0 is 0 for finite x and NaN for Inf or NaN, and a
// (vectorised) sum of those is NaN exactly when one is.
template <typename Derived>
bool all_finite(const Eigen::MatrixBase<Derived>& m) {
  using Scalar = typename Derived::Scalar;
  return !std::isnan(static_cast<double>((m.array() * Scalar(0)).sum()));
}

// sum of a .* b (blocks of equal size, row-major as ImageX) in double: per row in Scalar, the
// rows in double.
template <typename A, typename B>
double block_dot(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  double sum = 0;
  for (Eigen::Index r = 0; r < a.rows(); ++r) sum += static_cast<double>(a.row(r).dot(b.row(r)));
  return sum;
}

}  // namespace detail

/// An image prepared for (SIM1): square, odd side, `resolution_m` [m/px]; the radar of its frame
/// at fractional pixel (centre, centre) (pixel (r, c) at x = -(r - centre) res,
/// y = (c - centre) res). Prepare an image once and score it against many (teach keeps the active
/// submap's).
template <typename Scalar>
struct SimilarityImage {
  ImageX<Scalar> pixels;
  double resolution_m = 0;
  double centre = 0;
  double energy = 0;  ///< sum of squared pixels, the denominator of (SIM1) when this is M_i

  /// From an image centred on its radar as in the header comment; (SIM2) when
  /// options.half_resolution. Throws Error(kInvalidArgument) for an empty, non-square or
  /// even-sized image or a bad resolution, Error(kNumerical) for non-finite pixels.
  static SimilarityImage from_image(const ImageX<Scalar>& M, double resolution_m,
                                    const SimilarityOptions& options = {}) {
    validate(M, resolution_m);
    SimilarityImage s;
    const double h = 0.5 * static_cast<double>(M.rows() - 1);
    if (options.half_resolution) {
      // Pixel k of the reduced image covers pixels 2k, 2k+1, so its centre is at original index
      // 2k + 1/2; the original centre h sits at reduced index (h - 1/2) / 2.
      s.pixels = detail::binomial_blur3(detail::half_resolution(M));
      s.resolution_m = 2 * resolution_m;
      s.centre = (h - 0.5) / 2.0;
    } else {
      s.pixels = M;
      s.resolution_m = resolution_m;
      s.centre = h;
    }
    s.energy = detail::block_dot(s.pixels, s.pixels);
    return s;
  }

  /// From an image already reduced by means over blocks of pixels (SmoothedScan::map_patch with
  /// factor 2: the half resolution of (SIM2)) whose radar is at its centre pixel: applies the
  /// blur of (SIM2) only. Throws as from_image.
  static SimilarityImage from_reduced(const ImageX<Scalar>& M_half, double resolution_m) {
    validate(M_half, resolution_m);
    SimilarityImage s;
    s.pixels = detail::binomial_blur3(M_half);
    s.resolution_m = resolution_m;
    s.centre = 0.5 * static_cast<double>(M_half.rows() - 1);
    s.energy = detail::block_dot(s.pixels, s.pixels);
    return s;
  }

 private:
  static void validate(const ImageX<Scalar>& M, double resolution_m) {
    ensure(M.rows() > 0 && M.rows() == M.cols() && M.rows() % 2 == 1, ErrorCode::kInvalidArgument,
           "similarity: images must be square with an odd side (got " + std::to_string(M.rows()) +
               " x " + std::to_string(M.cols()) + ")");
    ensure(std::isfinite(resolution_m) && resolution_m > 0, ErrorCode::kInvalidArgument,
           "similarity: the resolution must be positive");
    ensure(detail::all_finite(M), ErrorCode::kNumerical, "similarity: an image holds NaN or Inf");
  }
};

namespace detail {

// The numerator of (SIM1), any T_i_j: M_i bilinear at T_i_j x for every non-zero pixel x of M_j.
template <typename Scalar>
double similarity_numerator_general(const SimilarityImage<Scalar>& M_i,
                                    const SimilarityImage<Scalar>& M_j, const SE2<Scalar>& T_i_j) {
  const ImageX<Scalar>& a = M_i.pixels;
  const ImageX<Scalar>& b = M_j.pixels;
  const double res = M_i.resolution_m, ci = M_i.centre, cj = M_j.centre;
  const Eigen::Matrix2d R = T_i_j.rotation_matrix().template cast<double>();
  const Eigen::Vector2d t = T_i_j.translation().template cast<double>();
  // M_i is 0 outside its grid.
  auto at = [&a](Eigen::Index i, Eigen::Index j) {
    return i < 0 || j < 0 || i >= a.rows() || j >= a.cols() ? 0.0 : static_cast<double>(a(i, j));
  };
  double numerator = 0;
  for (Eigen::Index r = 0; r < b.rows(); ++r)  // ImageX is row-major
    for (Eigen::Index c = 0; c < b.cols(); ++c) {
      const double mj = static_cast<double>(b(r, c));
      if (mj == 0) continue;
      const Eigen::Vector2d x(-(static_cast<double>(r) - cj) * res, (static_cast<double>(c) - cj) * res);
      const Eigen::Vector2d y = R * x + t;  // T_i_j x
      const double fr = ci - y.x() / res, fc = ci + y.y() / res;
      const double r0 = std::floor(fr), c0 = std::floor(fc);
      if (r0 < -1 || c0 < -1 || r0 >= static_cast<double>(a.rows()) ||
          c0 >= static_cast<double>(a.cols()))
        continue;
      const Eigen::Index i0 = static_cast<Eigen::Index>(r0), j0 = static_cast<Eigen::Index>(c0);
      const double u = fr - r0, v = fc - c0;
      const double mi = (1 - u) * ((1 - v) * at(i0, j0) + v * at(i0, j0 + 1)) +
                        u * ((1 - v) * at(i0 + 1, j0) + v * at(i0 + 1, j0 + 1));
      numerator += mi * mj;  // (SIM1) numerator
    }
  return numerator;
}

// The numerator of (SIM1) for a pure translation T_i_j = (I, t): pixel (r, c) of M_j lands at
// pixel (r + dr, c + dc) of M_i with one offset for all pixels, so the bilinear weights are
// shared and the sum is the weighted sum of (at most 4) whole-image dot products of M_j with M_i
// shifted by (floor dr + 0/1, floor dc + 0/1), over the overlap (M_i is 0 outside its grid).
// Equal to similarity_numerator_general() at that pose up to rounding.
template <typename Scalar>
double similarity_numerator_translation(const SimilarityImage<Scalar>& M_i,
                                        const SimilarityImage<Scalar>& M_j,
                                        const Eigen::Vector2d& t) {
  const ImageX<Scalar>& a = M_i.pixels;
  const ImageX<Scalar>& b = M_j.pixels;
  const double res = M_i.resolution_m;
  // fr = ci - y_x / res with y_x = -(r - cj) res + t_x, fc = ci + y_y / res: r + dr, c + dc.
  const double dr = M_i.centre - M_j.centre - t.x() / res, dc = M_i.centre - M_j.centre + t.y() / res;
  const double limit = static_cast<double>(a.rows() + b.rows() + a.cols() + b.cols());
  if (!(std::abs(dr) < limit && std::abs(dc) < limit)) return 0.0;  // no overlap
  const double r0 = std::floor(dr), c0 = std::floor(dc);
  const double u = dr - r0, v = dc - c0;
  // sum_{r, c} M_j(r, c) M_i(r + p, c + q) over the pixels where both are inside their grids.
  auto shifted_dot = [&a, &b](Eigen::Index p, Eigen::Index q) {
    const Eigen::Index rb = std::max<Eigen::Index>(0, -p), re = std::min(b.rows(), a.rows() - p);
    const Eigen::Index cb = std::max<Eigen::Index>(0, -q), ce = std::min(b.cols(), a.cols() - q);
    if (rb >= re || cb >= ce) return 0.0;
    return block_dot(b.block(rb, cb, re - rb, ce - cb), a.block(rb + p, cb + q, re - rb, ce - cb));
  };
  const Eigen::Index p = static_cast<Eigen::Index>(r0), q = static_cast<Eigen::Index>(c0);
  // (SIM1) numerator with M_i(r + dr, c + dc) = (1-u)(1-v) a(p, q) + (1-u) v a(p, q+1)
  //   + u (1-v) a(p+1, q) + u v a(p+1, q+1) (shifts relative to (r, c)); zero weights skipped.
  const double w[4] = {(1 - u) * (1 - v), (1 - u) * v, u * (1 - v), u * v};
  double numerator = 0;
  for (int k = 0; k < 4; ++k)
    if (w[k] != 0) numerator += w[k] * shifted_dot(p + k / 2, q + k % 2);
  return numerator;
}

}  // namespace detail

/// (SIM1) between prepared images of one resolution; T_i_j the pose of frame j in frame i.
/// A rotation of exactly the identity (teach's grid-aligned patches) takes the shifted
/// dot-product path (detail::similarity_numerator_translation), any other the per-pixel one.
/// Throws Error(kInvalidArgument) for different resolutions or a non-finite pose and
/// Error(kNumerical) when M_i is all zero (no score is defined against an empty image).
template <typename Scalar>
double similarity_score(const SimilarityImage<Scalar>& M_i, const SimilarityImage<Scalar>& M_j,
                        const SE2<Scalar>& T_i_j) {
  ensure(M_i.resolution_m > 0 && std::abs(M_i.resolution_m - M_j.resolution_m) <= 1e-9 * M_i.resolution_m,
         ErrorCode::kInvalidArgument, "similarity: the two images have different resolutions");
  ensure(T_i_j.translation().allFinite() && T_i_j.unit_complex().allFinite(),
         ErrorCode::kInvalidArgument, "similarity: the pose T_i_j is not finite");
  ensure(M_i.energy > 0, ErrorCode::kNumerical, "similarity: the reference image M_i is all zero");
  const bool translation = T_i_j.unit_complex()[0] == Scalar(1) && T_i_j.unit_complex()[1] == Scalar(0);
  const double numerator =
      translation ? detail::similarity_numerator_translation(M_i, M_j, T_i_j.translation().template cast<double>())
                  : detail::similarity_numerator_general(M_i, M_j, T_i_j);
  return numerator / M_i.energy;  // (SIM1)
}

/// (SIM1) between M_i and M_j: square images of odd side 2 h + 1 centred on their radars,
/// `resolution_m` [m/px] (> 0), the same for both; T_i_j the pose of frame j in frame i.
/// Throws as SimilarityImage::from_image and the prepared similarity_score.
template <typename Scalar>
double similarity_score(const ImageX<Scalar>& M_i, const ImageX<Scalar>& M_j,
                        const SE2<Scalar>& T_i_j, double resolution_m,
                        const SimilarityOptions& options = {}) {
  return similarity_score(SimilarityImage<Scalar>::from_image(M_i, resolution_m, options),
                          SimilarityImage<Scalar>::from_image(M_j, resolution_m, options), T_i_j);
}

}  // namespace drtr
