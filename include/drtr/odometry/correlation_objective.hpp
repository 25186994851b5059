// drtr/odometry/correlation_objective.hpp: DRO's direct correlation objective between a live
// preprocessed scan and the smoothed scan (ALGORITHMS.md section 2, "Objective"), with its exact
// gradient and a smooth second-order model for Newton-type solvers.
//
// The state x is the scan's motion: x = (v_x, v_y) [m/s] with a gyro, x = (v_x, v_y, w)
// [m/s, m/s, rad/s] without (undistortion.hpp). Pixel p = (n, m) of the live scan, with
// preprocessed intensity I_p and measured range r_p, lies at h_p(x) = r_p e_n + o_n (U2) in the
// scan-start frame S, and at q_p = T_map_S h_p in the map frame. With per-pixel weights w_p
// (1 except in the degraded mode, (C4)) and Mbar the blurred smoothed scan sampled bilinearly:
//   (C1) J(x) = sum_p w_p (Mbar(q_p) I_p)^3
//   (C2) dJ/dx = sum_p a_p (R_map_S^T grad Mbar(q_p))^T dh_p/dx,   a_p = 3 w_p (Mbar I_p)^2 I_p,
// the exact derivative of (C1) with Mbar's bilinear gradient (smoothed_scan.hpp, sample()).
// Because dh/dv is one matrix per row and dh/dw = r g_n + f_n is affine in r (U5), (C2) sums the
// per-pixel image gradients g_p = R^T grad Mbar per row as S0 = sum a_p g_p and
// S1 = sum a_p r_p g_p and applies the row's Jacobian once:
//   dJ/dv += (dh/dv)^T S0,     dJ/dw += g_n^T S1 + f_n^T S0.
// The smooth model (C3) replaces the bilinear gradient by the interpolated gradient image of
// Mbar (sample_smooth(): continuous, with a Hessian H_p = R^T hess Mbar R) and gives the Newton
// Hessian, the second derivative of (C1) up to the curvature of h in w (h is affine in v):
//   (C3) d2J/dx2 ~ sum_p J_p^T (b_p g_p g_p^T + a_p H_p) J_p,  b_p = 6 w_p Mbar I_p^3,
//        J_p = dh_p/dx = [dh/dv | r_p g_n + f_n],
// accumulated per row as Q_k = sum_p r_p^k (b_p g_p g_p^T + a_p H_p), k = 0, 1, 2:
//   vv = A^T Q0 A,  vw = A^T (Q1 g_n + Q0 f_n),  ww = g_n^T Q2 g_n + 2 g_n^T Q1 f_n + f_n^T Q0 f_n,
// A = dh/dv. The degraded mode of section 2 re-solves with robust weights computed once, at the
// state the solve starts from (the prediction), where the map and the scan are compared:
//   (C4) w_p = (1 - min(|Mbar(q_p) - I_p|, 1))^power,   power = 6 (reference).
//
// `Map` is any type with SmoothedScan's samplers (sample, sample_smooth): the objective does not
// care how the map is stored. Per-pixel work is a few multiply-adds; per-row sums are in Scalar,
// totals in double. Nothing allocates after construction.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/undistortion.hpp"

namespace drtr {

/// The value of an objective and its derivatives in the state x (2 with gyro, 3 without). Only the
/// first dimension() entries of gradient and hessian are meaningful; the rest are 0.
struct ObjectiveDerivatives {
  double value = 0;
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
  Eigen::Matrix3d hessian = Eigen::Matrix3d::Zero();
  int pixels_inside = 0;  ///< pixels whose q_p fell inside the map window
};

template <typename Scalar>
class CorrelationObjective {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;

  /// The pixels of `scan` (its non-zero pixels), their ranges r_p [m] = (m + 0.5) resolution +
  /// offset and values. range_resolution_m > 0 [m], range_offset_m [m].
  CorrelationObjective(const PreprocessedScan<Scalar>& scan, double range_resolution_m,
                       double range_offset_m) {
    reset(scan, range_resolution_m, range_offset_m);
  }
  CorrelationObjective() = default;

  /// Re-targets the objective at another scan, reusing the buffers.
  void reset(const PreprocessedScan<Scalar>& scan, double range_resolution_m,
             double range_offset_m) {
    ensure(std::isfinite(range_resolution_m) && range_resolution_m > 0 &&
               std::isfinite(range_offset_m),
           ErrorCode::kInvalidArgument,
           "correlation objective: the range resolution must be positive and finite");
    const int rows = scan.azimuths();
    ensure(rows > 0, ErrorCode::kInvalidArgument, "correlation objective: the scan has no rows");
    row_begin_.assign(static_cast<std::size_t>(rows) + 1, 0);
    range_.resize(scan.pixels.size());
    value_.resize(scan.pixels.size());
    weight_.clear();
    mask_.clear();
    int previous_row = -1;
    for (std::size_t i = 0; i < scan.pixels.size(); ++i) {
      const auto& p = scan.pixels[i];
      ensure(p.row >= previous_row && p.row < rows, ErrorCode::kInconsistent,
             "correlation objective: the scan's pixel list is not in row order");
      previous_row = p.row;
      ++row_begin_[static_cast<std::size_t>(p.row) + 1];
      range_[i] = static_cast<Scalar>((p.bin + 0.5) * range_resolution_m + range_offset_m);
      value_[i] = p.value;
    }
    for (int n = 0; n < rows; ++n) row_begin_[n + 1] += row_begin_[n];
  }

  int azimuths() const { return static_cast<int>(row_begin_.size()) - 1; }
  std::size_t pixels() const { return range_.size(); }
  bool weighted() const { return !weight_.empty(); }
  /// Back to w_p = 1 for every pixel (the coverage mask stays).
  void clear_weights() { weight_.clear(); }
  /// Forgets the coverage mask.
  void clear_mask() { mask_.clear(); }
  bool masked() const { return !mask_.empty(); }

  /// A fixed mask on top of the weights: pixel p counts only if the map covered its position at
  /// the state `h` was last set to (Map::covered, (S9) of smoothed_scan.hpp). Fixed for a solve,
  /// so that no pixel enters or leaves the sum as the state moves.
  template <typename Map>
  void mask_uncovered(const Undistortion<Scalar>& h, const Map& map, const SE2<Scalar>& T_map_scan) {
    check_rows(h);
    mask_.assign(range_.size(), Scalar(1));
    for (int n = 0; n < azimuths(); ++n) {
      const auto& row = h.row(n);
      const Vector2 e = T_map_scan.rotation_matrix() * row.direction;
      const Vector2 o = T_map_scan * row.offset;
      for (std::size_t i = row_begin_[n]; i < row_begin_[n + 1]; ++i)
        if (!map.covered(Vector2(range_[i] * e + o))) mask_[i] = Scalar(0);
    }
  }

  /// (C4): w_p from the map and the state `h` was last set to, power >= 0.
  template <typename Map>
  void set_degraded_weights(const Undistortion<Scalar>& h, const Map& map,
                            const SE2<Scalar>& T_map_scan, double power) {
    ensure(power >= 0 && std::isfinite(power), ErrorCode::kInvalidArgument,
           "correlation objective: the degraded-mode power must be >= 0");
    check_rows(h);
    weight_.assign(range_.size(), Scalar(1));
    for (int n = 0; n < azimuths(); ++n) {
      const auto& row = h.row(n);
      const Vector2 e = T_map_scan.rotation_matrix() * row.direction;
      const Vector2 o = T_map_scan * row.offset;
      for (std::size_t i = row_begin_[n]; i < row_begin_[n + 1]; ++i) {
        Scalar m = 0;
        map.sample(Vector2(range_[i] * e + o), m);
        const double d = std::min(std::abs(static_cast<double>(m - value_[i])), 1.0);
        weight_[i] = static_cast<Scalar>(std::pow(1.0 - d, power));
      }
    }
  }

  /// (C1) at the state `h` was last set to.
  template <typename Map>
  double value(const Undistortion<Scalar>& h, const Map& map, const SE2<Scalar>& T_map_scan,
               int* inside = nullptr) const {
    check_rows(h);
    double total = 0;
    int count = 0;
    for (int n = 0; n < azimuths(); ++n) {
      const auto& row = h.row(n);
      const Vector2 e = T_map_scan.rotation_matrix() * row.direction;
      const Vector2 o = T_map_scan * row.offset;
      Scalar row_sum = 0;
      for (std::size_t i = row_begin_[n]; i < row_begin_[n + 1]; ++i) {
        Scalar m = 0;
        if (!map.sample(Vector2(range_[i] * e + o), m)) continue;
        ++count;
        const Scalar c = m * value_[i];
        row_sum += weight(i) * c * c * c;
      }
      total += static_cast<double>(row_sum);
    }
    if (inside) *inside = count;
    return total;
  }

  /// (C1) and its exact gradient (C2) at the state `h` was last set to (hessian left 0).
  template <typename Map>
  ObjectiveDerivatives gradient(const Undistortion<Scalar>& h, const Map& map,
                                const SE2<Scalar>& T_map_scan) const {
    return evaluate<false>(h, map, T_map_scan);
  }

  /// The smooth model (C3): value, gradient and Hessian at the state `h` was last set to.
  template <typename Map>
  ObjectiveDerivatives smooth_model(const Undistortion<Scalar>& h, const Map& map,
                                    const SE2<Scalar>& T_map_scan) const {
    return evaluate<true>(h, map, T_map_scan);
  }

 private:
  Scalar weight(std::size_t i) const {
    return (weight_.empty() ? Scalar(1) : weight_[i]) * (mask_.empty() ? Scalar(1) : mask_[i]);
  }

  void check_rows(const Undistortion<Scalar>& h) const {
    ensure(h.azimuths() == azimuths(), ErrorCode::kInconsistent,
           "correlation objective: the undistortion has " + std::to_string(h.azimuths()) +
               " rows, the scan " + std::to_string(azimuths()));
  }

  template <bool kSmooth, typename Map>
  ObjectiveDerivatives evaluate(const Undistortion<Scalar>& h, const Map& map,
                                const SE2<Scalar>& T_map_scan) const {
    check_rows(h);
    const bool with_w = has_yaw_rate_state(h.model());
    const Matrix2 R = T_map_scan.rotation_matrix();
    const Matrix2 Rt = R.transpose();
    ObjectiveDerivatives out;
    Eigen::Matrix2d vv = Eigen::Matrix2d::Zero();
    Eigen::Vector2d vw = Eigen::Vector2d::Zero();
    double ww = 0;
    for (int n = 0; n < azimuths(); ++n) {
      const std::size_t begin = row_begin_[n], end = row_begin_[n + 1];
      if (begin == end) continue;
      const auto& row = h.row(n);
      const Vector2 e = R * row.direction;
      const Vector2 o = T_map_scan * row.offset;
      // Per-pixel sums stay in the map frame (g = grad Mbar, H = hess Mbar); the rotation
      // R^T (.) R into the scan-start frame is applied once per row.
      Scalar row_value = 0;
      Vector2 s0 = Vector2::Zero(), s1 = Vector2::Zero();
      Matrix2 q0 = Matrix2::Zero(), q1 = Matrix2::Zero(), q2 = Matrix2::Zero();
      for (std::size_t i = begin; i < end; ++i) {
        const Scalar r = range_[i];
        const Vector2 q = r * e + o;
        Scalar m = 0;
        Vector2 g;
        Matrix2 hess_map;
        if constexpr (kSmooth) {
          if (!map.sample_smooth(q, m, g, hess_map)) continue;
        } else {
          if (!map.sample(q, m, &g)) continue;
        }
        ++out.pixels_inside;
        const Scalar I = value_[i];
        const Scalar w = weight(i);
        const Scalar c = m * I;
        row_value += w * c * c * c;
        const Scalar a = Scalar(3) * w * c * c * I;  // (C2)
        s0 += a * g;
        if (with_w) s1 += (a * r) * g;
        if constexpr (kSmooth) {
          const Scalar b = Scalar(6) * w * c * I * I;  // (C3)
          const Matrix2 qk = b * (g * g.transpose()) + a * hess_map;
          q0 += qk;
          if (with_w) {
            q1 += r * qk;
            q2 += (r * r) * qk;
          }
        }
      }
      s0 = Rt * s0;
      s1 = Rt * s1;
      if constexpr (kSmooth) {
        q0 = Rt * q0 * R;
        q1 = Rt * q1 * R;
        q2 = Rt * q2 * R;
      }
      out.value += static_cast<double>(row_value);
      const Eigen::Matrix2d A = row.dh_dv.template cast<double>();
      const Eigen::Vector2d S0 = s0.template cast<double>();
      out.gradient.head<2>() += A.transpose() * S0;
      Eigen::Vector2d gn = Eigen::Vector2d::Zero(), fn = Eigen::Vector2d::Zero();
      if (with_w) {
        gn = row.dh_dw_slope.template cast<double>();
        fn = row.dh_dw_offset.template cast<double>();
        out.gradient[2] += gn.dot(s1.template cast<double>()) + fn.dot(S0);
      }
      if constexpr (kSmooth) {
        const Eigen::Matrix2d Q0 = q0.template cast<double>();
        vv += A.transpose() * Q0 * A;
        if (with_w) {
          const Eigen::Matrix2d Q1 = q1.template cast<double>();
          const Eigen::Matrix2d Q2 = q2.template cast<double>();
          vw += A.transpose() * (Q1 * gn + Q0 * fn);
          ww += gn.dot(Q2 * gn) + 2.0 * gn.dot(Q1 * fn) + fn.dot(Q0 * fn);
        }
      }
    }
    if constexpr (kSmooth) {
      out.hessian.topLeftCorner<2, 2>() = 0.5 * (vv + vv.transpose());
      if (with_w) {
        out.hessian.block<2, 1>(0, 2) = vw;
        out.hessian.block<1, 2>(2, 0) = vw.transpose();
        out.hessian(2, 2) = ww;
      }
    }
    return out;
  }

  std::vector<std::size_t> row_begin_;  // pixels of row n: [row_begin_[n], row_begin_[n + 1])
  std::vector<Scalar> range_;           // [m] r_p
  std::vector<Scalar> value_;           // I_p
  std::vector<Scalar> weight_;          // w_p of (C4); empty: all 1
  std::vector<Scalar> mask_;            // coverage mask (0 or 1); empty: all 1
};

}  // namespace drtr
