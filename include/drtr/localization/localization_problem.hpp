// drtr/localization/localization_problem.hpp: the least-squares problem of DRL (ALGORITHMS.md
// section 4) for one submap S and one live image Mhat (live_image.hpp), over T = T_vertex_live:
//
//   (R1) T* = argmin_T sum_v w_v e_v^2,   e_v = S_v - Mhat_v,   p = T_P_live T^-1 x,
//        x_v the centre of voxel v in the vertex's radar frame, S_v its intensity min-max
//        normalised over the submap, T_P_live the live radar in the patch frame of Mhat.
//   (R1b) Mhat_v, the live image over the voxel's footprint: the mean of Mhat(p) over the q x q
//        points x_v + o_ab, o_ab = ((a + 1/2) nu / q - nu / 2, (b + 1/2) nu / q - nu / 2), as the
//        voxel (voxel_submap.hpp V1) is the mean of the teach's smoothed scan over its square;
//        q = footprint_samples, 1 by default: Mhat(p_v) at the centre, the specification's
//        formula. With 1 m voxels the centre sample loses a wall's position inside its voxel (the
//        corridor world's lateral estimate followed the offset by 23 mm per metre; q = 2: 3.8 mm,
//        at a loss of precision elsewhere); the default 0.5 m voxels (voxel_submap.hpp) remove
//        that with the centre sample (2.5 mm per metre), and q = 2 adds nothing there (corridor,
//        1 m off: mean lateral error -1.6 mm against -1.2 mm).
//   (R2) w_v = 1 / (sigma_m^2 sum_i b_i^2 + (k_r r_v)^2), b_i the bilinear weights of the sample
//        (for the mean of q^2 samples: their weights / q^2), r_v = |T^-1 x_v| the voxel's range
//        from the live radar; sigma_m = 0.1, k_r = 0.0005.
//   (R3) gating: a voxel is skipped when r_v > max_range_m, when a footprint point falls outside
//        Mhat, or when it is occluded from the live radar (live_image.hpp L5). Range and
//        occlusion are decided by set_gating, at the initial guess (and once more at a distant
//        solution, GN2b of direct_localizer.hpp): decided at every iterate, voxels on the border
//        of an occluded region switch in and out and the iterations cycle.
//   (R5) match quality: the correlation of S_v and Mhat_v over the used voxels.
//   (R4) Jacobian, right perturbation T exp(xi) (core/se2.hpp): with y = T^-1 x,
//        d y / d xi = [-I_2, -J y],  J y = (-y_y, y_x),   d e / d xi = -grad Mhat(p)^T R_P_live dy/dxi
//        (averaged over the footprint's points).
// The weights and the gating are evaluated at the current T and held constant in the derivative
// (iteratively reweighted, as the specification's weights depend on where the voxel samples).
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/localization/live_image.hpp"
#include "drtr/map/voxel_submap.hpp"

namespace drtr {

struct LocalizationProblemOptions {
  double sigma_m = 0.1;       ///< (R2) sigma_m
  double k_r = 0.0005;        ///< (R2) k_r [1]
  double max_range_m = 70.0;  ///< [m] (R3) the voxels "within range"
  int footprint_samples = 1;  ///< (R1b) q: Mhat averaged over q x q points of each voxel, 1..4
  void validate() const {
    ensure(std::isfinite(sigma_m) && sigma_m > 0 && std::isfinite(k_r) && k_r >= 0 &&
               std::isfinite(max_range_m) && max_range_m > 0 && footprint_samples >= 1 &&
               footprint_samples <= 4,
           ErrorCode::kInvalidArgument,
           "localization problem: sigma_m > 0, k_r >= 0, max range > 0, 1 to 4 footprint samples");
  }
};

/// What one evaluation over all voxels found.
struct LocalizationEvaluation {
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();  ///< sum w J^T J
  Eigen::Vector3d g = Eigen::Vector3d::Zero();  ///< sum w J^T e
  double cost = 0;                              ///< sum w e^2
  int used = 0;                                 ///< voxels in the sums
  int out_of_range = 0, outside = 0, occluded = 0;  ///< (R3) skipped
  /// (R5) Pearson correlation of S_v and Mhat(p_v) over the used voxels, unweighted: how well the
  /// submap matches the live image at T (about 0 for a wrong place, NaN for < 2 voxels).
  double correlation = std::numeric_limits<double>::quiet_NaN();
};

class LocalizationProblem {
 public:
  LocalizationProblem() = default;
  explicit LocalizationProblem(const LocalizationProblemOptions& options) : options_(options) {
    options.validate();
  }
  const LocalizationProblemOptions& options() const { return options_; }

  /// Takes the voxels of S (positions and normalised intensities; allocates when S grows).
  /// Throws Error(kInvalidArgument) for a submap without voxels or with constant intensity.
  void set_submap(const VoxelSubmap& S) {
    ensure(!S.voxels().empty(), ErrorCode::kInvalidArgument, "localization: the submap has no voxels");
    float lo = S.voxels().front().intensity, hi = lo;
    for (const Voxel& v : S.voxels()) {
      lo = std::min(lo, v.intensity);
      hi = std::max(hi, v.intensity);
    }
    ensure(hi > lo, ErrorCode::kInvalidArgument, "localization: the submap's intensities are constant");
    points_.clear();
    values_.clear();
    for (const Voxel& v : S.voxels()) {
      points_.push_back(S.centre(v));
      values_.push_back((v.intensity - lo) / static_cast<double>(hi - lo));
    }
    gate_.assign(points_.size(), kIn);
    const int q = options_.footprint_samples;  // (R1b)
    const double nu = S.voxel_size();
    offsets_.clear();
    for (int a = 0; a < q; ++a)
      for (int b = 0; b < q; ++b) offsets_.emplace_back((a + 0.5) * nu / q - nu / 2, (b + 0.5) * nu / q - nu / 2);
  }
  int voxels() const { return static_cast<int>(points_.size()); }

  /// (R3) range and occlusion of every voxel seen from the live radar at T (kept until the next
  /// call). No allocation.
  template <typename Scalar>
  void set_gating(const LiveImage<Scalar>& M, const SE2<double>& T) {
    const SE2<double> T_inv = T.inverse();
    for (std::size_t k = 0; k < points_.size(); ++k) {
      const Eigen::Vector2d y = T_inv * points_[k];
      const double r = y.norm();
      gate_[k] = r > options_.max_range_m ? kOutOfRange : M.occluded(y) ? kOccluded : kIn;
    }
  }

  /// (R1)-(R3) for voxel k at T (range and occlusion as of set_gating): false when gated; else
  /// e, w and, when J is given, (R4).
  template <typename Scalar>
  bool residual(const LiveImage<Scalar>& M, const SE2<double>& T, int k, double& e, double& w,
                Eigen::RowVector3d* J = nullptr, int* gate = nullptr) const {
    const SE2<double> T_inv = T.inverse();
    return residual_at(M, T_inv.rotation_matrix(), T_inv.translation(), M.T_patch_live().rotation_matrix(),
                       M.T_patch_live().translation(), k, e, w, J, gate);
  }

  /// Sums over all voxels at T. No allocation.
  template <typename Scalar>
  LocalizationEvaluation evaluate(const LiveImage<Scalar>& M, const SE2<double>& T) const {
    LocalizationEvaluation out;
    const SE2<double> T_inv = T.inverse();
    const Eigen::Matrix2d R_inv = T_inv.rotation_matrix(), R_pl = M.T_patch_live().rotation_matrix();
    const Eigen::Vector2d t_inv = T_inv.translation(), t_pl = M.T_patch_live().translation();
    Eigen::RowVector3d J;
    double s1 = 0, m1 = 0, ss = 0, mm = 0, sm = 0;  // (R5)
    for (int k = 0; k < voxels(); ++k) {
      double e, w;
      int gate = 0;
      if (!residual_at(M, R_inv, t_inv, R_pl, t_pl, k, e, w, &J, &gate)) {
        (gate == 1 ? out.out_of_range : gate == 2 ? out.outside : out.occluded)++;
        continue;
      }
      out.H.noalias() += w * J.transpose() * J;
      out.g.noalias() += (w * e) * J.transpose();
      out.cost += w * e * e;
      ++out.used;
      const double sv = values_[static_cast<std::size_t>(k)], mv = sv - e;
      s1 += sv;
      m1 += mv;
      ss += sv * sv;
      mm += mv * mv;
      sm += sv * mv;
    }
    if (out.used >= 2) {
      const double n = out.used, cov = sm - s1 * m1 / n;
      const double vs = ss - s1 * s1 / n, vm = mm - m1 * m1 / n;
      out.correlation = vs > 0 && vm > 0 ? cov / std::sqrt(vs * vm) : 0.0;
    }
    return out;
  }

 private:
  // gate: 1 out of range, 2 outside Mhat, 3 occluded.
  template <typename Scalar>
  bool residual_at(const LiveImage<Scalar>& M, const Eigen::Matrix2d& R_inv, const Eigen::Vector2d& t_inv,
                   const Eigen::Matrix2d& R_pl, const Eigen::Vector2d& t_pl, int k, double& e, double& w,
                   Eigen::RowVector3d* J, int* gate) const {
    const std::uint8_t g = gate_[static_cast<std::size_t>(k)];
    if (g != kIn) {
      if (gate) *gate = g == kOutOfRange ? 1 : 3;
      return false;
    }
    const Eigen::Vector2d y_v = R_inv * points_[static_cast<std::size_t>(k)] + t_inv;  // T^-1 x_v
    double mean = 0, sum_b2 = 0;  // (R1b) over the footprint
    Eigen::RowVector3d J_sum = Eigen::RowVector3d::Zero();
    for (const Eigen::Vector2d& o : offsets_) {
      const Eigen::Vector2d y = y_v + R_inv * o;  // T^-1 (x_v + o)
      const Eigen::Vector2d p = R_pl * y + t_pl;
      double value, b2, dx, dy;
      if (!M.sample(p.x(), p.y(), value, b2, dx, dy)) {
        if (gate) *gate = 2;
        return false;
      }
      mean += value;
      sum_b2 += b2;
      const Eigen::RowVector2d grad_y = -Eigen::RowVector2d(dx, dy) * R_pl;  // (R4) d e / d y
      J_sum(0) -= grad_y(0);
      J_sum(1) -= grad_y(1);
      J_sum(2) += grad_y(0) * y.y() - grad_y(1) * y.x();
    }
    const double n = static_cast<double>(offsets_.size());
    e = values_[static_cast<std::size_t>(k)] - mean / n;  // (R1)
    const double kr = options_.k_r * y_v.norm();
    w = 1.0 / (options_.sigma_m * options_.sigma_m * sum_b2 / (n * n) + kr * kr);  // (R2)
    if (J) *J = J_sum / n;
    return true;
  }

  enum : std::uint8_t { kIn, kOutOfRange, kOccluded };

  LocalizationProblemOptions options_;
  std::vector<std::uint8_t> gate_;
  std::vector<Eigen::Vector2d> points_;
  std::vector<double> values_;
  std::vector<Eigen::Vector2d> offsets_;  ///< (R1b) o_ab in the vertex's radar frame
};

}  // namespace drtr
