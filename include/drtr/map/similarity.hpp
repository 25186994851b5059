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

// (SIM2): 2 x 2 means (an odd last row/column is averaged with zeros), then the 3 x 3 binomial
// blur with zero padding.
template <typename Scalar>
ImageX<Scalar> reduce_for_similarity(const ImageX<Scalar>& m) {
  const Eigen::Index rows = (m.rows() + 1) / 2, cols = (m.cols() + 1) / 2;
  ImageX<Scalar> half = ImageX<Scalar>::Zero(rows, cols);
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) half(r / 2, c / 2) += Scalar(0.25) * m(r, c);
  ImageX<Scalar> rows_blurred = ImageX<Scalar>::Zero(rows, cols);
  for (Eigen::Index r = 0; r < rows; ++r)
    for (Eigen::Index c = 0; c < cols; ++c) {
      Scalar v = Scalar(2) * half(r, c);
      if (c > 0) v += half(r, c - 1);
      if (c + 1 < cols) v += half(r, c + 1);
      rows_blurred(r, c) = Scalar(0.25) * v;
    }
  ImageX<Scalar> out = ImageX<Scalar>::Zero(rows, cols);
  for (Eigen::Index r = 0; r < rows; ++r)
    for (Eigen::Index c = 0; c < cols; ++c) {
      Scalar v = Scalar(2) * rows_blurred(r, c);
      if (r > 0) v += rows_blurred(r - 1, c);
      if (r + 1 < rows) v += rows_blurred(r + 1, c);
      out(r, c) = Scalar(0.25) * v;
    }
  return out;
}

}  // namespace detail

/// (SIM1) between M_i and M_j: square images of odd side 2 h + 1 centred on their radars,
/// `resolution_m` [m/px] (> 0), the same for both; T_i_j the pose of frame j in frame i.
/// Throws Error(kInvalidArgument) for images that are empty, not square or not odd-sized, a bad
/// resolution or a non-finite pose, and Error(kNumerical) for non-finite pixels or an M_i that is
/// all zero (no score is defined against an empty image).
template <typename Scalar>
double similarity_score(const ImageX<Scalar>& M_i, const ImageX<Scalar>& M_j,
                        const SE2<Scalar>& T_i_j, double resolution_m,
                        const SimilarityOptions& options = {}) {
  for (const ImageX<Scalar>* m : {&M_i, &M_j})
    ensure(m->rows() > 0 && m->rows() == m->cols() && m->rows() % 2 == 1,
           ErrorCode::kInvalidArgument,
           "similarity: images must be square with an odd side (got " + std::to_string(m->rows()) +
               " x " + std::to_string(m->cols()) + ")");
  ensure(std::isfinite(resolution_m) && resolution_m > 0, ErrorCode::kInvalidArgument,
         "similarity: the resolution must be positive");
  ensure(T_i_j.translation().allFinite() && T_i_j.unit_complex().allFinite(),
         ErrorCode::kInvalidArgument, "similarity: the pose T_i_j is not finite");
  ensure(M_i.allFinite() && M_j.allFinite(), ErrorCode::kNumerical,
         "similarity: an image holds NaN or Inf");

  const ImageX<Scalar> a = options.half_resolution ? detail::reduce_for_similarity(M_i) : M_i;
  const ImageX<Scalar> b = options.half_resolution ? detail::reduce_for_similarity(M_j) : M_j;
  // Half resolution: pixel k of the reduced image covers pixels 2k, 2k+1, so its centre is at
  // original index 2k + 1/2; the original centre h sits at reduced index (h - 1/2) / 2.
  const double scale = options.half_resolution ? 2.0 : 1.0;
  const double res = resolution_m * scale;
  const double ci = options.half_resolution ? (0.5 * static_cast<double>(M_i.rows() - 1) - 0.5) / 2.0
                                            : 0.5 * static_cast<double>(M_i.rows() - 1);
  const double cj = options.half_resolution ? (0.5 * static_cast<double>(M_j.rows() - 1) - 0.5) / 2.0
                                            : 0.5 * static_cast<double>(M_j.rows() - 1);

  const double energy = a.template cast<double>().squaredNorm();
  ensure(energy > 0, ErrorCode::kNumerical, "similarity: the reference image M_i is all zero");
  const Eigen::Matrix2d R = T_i_j.rotation_matrix().template cast<double>();
  const Eigen::Vector2d t = T_i_j.translation().template cast<double>();
  double numerator = 0;
  for (Eigen::Index r = 0; r < b.rows(); ++r)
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
      // M_i is 0 outside its grid.
      auto at = [&a](Eigen::Index i, Eigen::Index j) {
        return i < 0 || j < 0 || i >= a.rows() || j >= a.cols() ? 0.0 : static_cast<double>(a(i, j));
      };
      const double u = fr - r0, v = fc - c0;
      const double mi = (1 - u) * ((1 - v) * at(i0, j0) + v * at(i0, j0 + 1)) +
                        u * ((1 - v) * at(i0 + 1, j0) + v * at(i0 + 1, j0 + 1));
      numerator += mi * mj;
    }
  return numerator / energy;
}

}  // namespace drtr
