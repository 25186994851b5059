// drtr/odometry/odometry_problem.hpp: DRO's full objective for one scan, the Problem the solvers
// of odometry_solver.hpp maximise (ALGORITHMS.md section 2, "Objective").
//
//   (O1) J(x) = J_C(x) + lambda J_D(x)
// J_C the direct correlation with the smoothed scan (correlation_objective.hpp, (C1)), absent on
// the first scan (no map yet), and J_D the Doppler term of alternating chirps (doppler_term.hpp),
// absent for sensors without them, lambda = doppler_weight. J_D depends on x only through the
// radial velocity u_n of each azimuth:
//   (O2) u_n = d_n^T v                 with a gyro or the constant twist (v_n = v),
//        u_n = e_n^T v, e_n = R(w tau_n) d_n   with the chord (v_n = R(w tau_n)^T v),
//   (O3) du_n/dv = d_n or e_n;  du_n/dw = tau_n (e_n^perp)^T v  (chord; 0 otherwise).
// The Newton model of J_D uses the per-row second derivative d2J_D/du_n^2 by a forward difference
// of the exact per-row derivative (step doppler_hessian_step [m/s]; one extra evaluation):
//   (O4) H_D = sum_n (d2J_D/du_n^2) (du_n/dx)(du_n/dx)^T.
// The state x = (v_x, v_y[, w]); set_state() of the Undistortion is called for every evaluation.
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <vector>

#include "drtr/core/se2.hpp"
#include "drtr/odometry/correlation_objective.hpp"
#include "drtr/odometry/doppler_term.hpp"
#include "drtr/odometry/undistortion.hpp"

namespace drtr {

template <typename Scalar, typename Map>
class OdometryProblem {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;

  /// `h` is re-evaluated at each state; `direct` with `map` at `T_map_scan` is J_C (pass
  /// map = nullptr for none); `doppler` is J_D (nullptr or !available(): none). The referenced
  /// objects must outlive the problem.
  OdometryProblem(Undistortion<Scalar>& h, const CorrelationObjective<Scalar>& direct,
                  const Map* map, const SE2<Scalar>& T_map_scan,
                  const DopplerTerm<Scalar>* doppler, double doppler_weight,
                  double doppler_hessian_step = 0.05, bool fix_yaw_rate = false)
      : h_(h),
        direct_(direct),
        map_(map),
        T_map_scan_(T_map_scan),
        doppler_(doppler && doppler->available() && doppler_weight > 0 ? doppler : nullptr),
        lambda_(doppler_weight),
        du_step_(doppler_hessian_step),
        fix_yaw_rate_(fix_yaw_rate) {
    const std::size_t n = static_cast<std::size_t>(h_.azimuths());
    u_.resize(n);
    du_.resize(n);
    u_plus_.resize(n);
    du_plus_.resize(n);
  }

  /// 2 with a gyro or a fixed yaw rate (the first scan: J_D alone does not constrain it), else 3.
  int dimension() const {
    return !has_yaw_rate_state(h_.model()) || fix_yaw_rate_ ? 2 : 3;
  }
  bool has_direct_term() const { return map_ != nullptr; }
  bool has_doppler_term() const { return doppler_ != nullptr; }

  double value(const Eigen::Vector3d& x) {
    set_state(x);
    double j = map_ ? direct_.value(h_, *map_, T_map_scan_) : 0.0;
    if (doppler_) j += lambda_ * static_cast<double>(doppler_->evaluate(u_.data(), nullptr));
    return j;
  }

  ObjectiveDerivatives gradient(const Eigen::Vector3d& x) { return evaluate(x, false); }
  ObjectiveDerivatives smooth_model(const Eigen::Vector3d& x) { return evaluate(x, true); }

 private:
  void set_state(const Eigen::Vector3d& x) {
    h_.set_state(Vector2(static_cast<Scalar>(x[0]), static_cast<Scalar>(x[1])),
                 static_cast<Scalar>(x[2]));
    if (!doppler_) return;
    for (std::size_t n = 0; n < u_.size(); ++n) u_[n] = radial_direction(n).dot(h_.velocity());
  }

  // e_n with the chord, d_n otherwise: (O2).
  Vector2 radial_direction(std::size_t n) const {
    return chord() ? h_.row(static_cast<int>(n)).direction : h_.azimuth_constants()[n].direction;
  }
  bool chord() const { return h_.model() == MotionModel::kWithoutGyro; }

  ObjectiveDerivatives evaluate(const Eigen::Vector3d& x, bool smooth) {
    set_state(x);
    ObjectiveDerivatives out;
    if (map_)
      out = smooth ? direct_.smooth_model(h_, *map_, T_map_scan_)
                   : direct_.gradient(h_, *map_, T_map_scan_);
    if (!doppler_) return out;
    out.value += lambda_ * static_cast<double>(doppler_->evaluate(u_.data(), du_.data()));
    if (smooth) {
      for (std::size_t n = 0; n < u_.size(); ++n) u_plus_[n] = u_[n] + static_cast<Scalar>(du_step_);
      doppler_->evaluate(u_plus_.data(), du_plus_.data());
    }
    const Eigen::Vector2d v = h_.velocity().template cast<double>();
    for (std::size_t n = 0; n < u_.size(); ++n) {
      Eigen::Vector3d du_dx = Eigen::Vector3d::Zero();  // (O3)
      const Eigen::Vector2d e = radial_direction(n).template cast<double>();
      du_dx.head<2>() = e;
      if (dimension() == 3 && chord())
        du_dx[2] = static_cast<double>(h_.azimuth_constants()[n].tau) * Eigen::Vector2d(-e[1], e[0]).dot(v);
      out.gradient += (lambda_ * static_cast<double>(du_[n])) * du_dx;
      if (smooth) {
        const double second = static_cast<double>(du_plus_[n] - du_[n]) / du_step_;  // (O4)
        out.hessian += (lambda_ * second) * (du_dx * du_dx.transpose());
      }
    }
    return out;
  }

  Undistortion<Scalar>& h_;
  const CorrelationObjective<Scalar>& direct_;
  const Map* map_;
  SE2<Scalar> T_map_scan_;
  const DopplerTerm<Scalar>* doppler_;
  double lambda_;
  double du_step_;
  bool fix_yaw_rate_;
  std::vector<Scalar> u_, du_, u_plus_, du_plus_;
};

}  // namespace drtr
