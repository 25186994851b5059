// drtr/control/unicycle_model.hpp: the vehicle model of the path tracker (ALGORITHMS.md section 5),
// a unicycle with a first-order lag on the executed yaw rate, integrated by RK4 over one step.
//
// State (x, y, theta) [m, m, rad] in any plane frame, in the SE(2) convention of core/se2.hpp:
//   x_dot = v cos(theta),  y_dot = v sin(theta),  theta_dot = w_exec.
// Input (v, w): the commanded forward speed [m/s] and yaw rate [rad/s].
//
//   (MPC1) executed yaw rate over a step, constant within it:
//            w_exec = b w_prev + (1 - b) w,   b = blend_previous = 0.4 (the specification's
//          0.4 w_prev + 0.6 w), w_prev the yaw rate commanded for the step before.
//   (MPC2) RK4 over dt with v and w_exec constant. theta is then linear in time within the step,
//          theta(t) = theta0 + w_exec t, and the four RK4 stages collapse to
//            dx = dt v / 6 (cos a1 + 4 cos a2 + cos a3),
//            dy = dt v / 6 (sin a1 + 4 sin a2 + sin a3),   a1 = theta0, a2 = theta0 + w_exec dt / 2,
//            dtheta = w_exec dt,                            a3 = theta0 + w_exec dt
//          (Simpson's rule on the exact heading; error O((w_exec dt)^4) relative per step).
//   (MPC3) Jacobians of (MPC2), all exact derivatives of the discrete step:
//            d next / d state = I + [0 0 -dy; 0 0 dx; 0 0 0],
//            d next / d v = k (C, S, 0),    k = dt / 6, C = cos a1 + 4 cos a2 + cos a3, S likewise,
//            d next / d w_exec = (k v dt (-2 sin a2 - sin a3), k v dt (2 cos a2 + cos a3), dt),
//            d / d w = (1 - b) d / d w_exec,   d / d w_prev = b d / d w_exec.
//
// double only: the controller runs once per control period on a few hundred numbers, and float
// would buy nothing there (unlike the odometry's image kernels).
// Preconditions: finite inputs, dt >= 0. Nothing here throws; NaN in gives NaN out.
#pragma once

#include <Eigen/Core>

#include <cmath>

namespace drtr {

/// A command to the vehicle (or the one being executed).
struct UnicycleInput {
  double v = 0;  ///< [m/s] forward speed
  double w = 0;  ///< [rad/s] yaw rate
};

/// One step (MPC1)-(MPC2) from `state` (x [m], y [m], theta [rad]) under input u for dt [s], the
/// yaw rate commanded for the step before being w_prev [rad/s]; blend_previous is b of (MPC1).
/// Optional Jacobians (MPC3): J_state = d next / d state (3x3), J_input = d next / d (v, w) (3x2),
/// J_w_prev = d next / d w_prev (3x1).
inline Eigen::Vector3d unicycle_step(const Eigen::Vector3d& state, const UnicycleInput& u, double w_prev, double dt,
                                     double blend_previous = 0.4, Eigen::Matrix3d* J_state = nullptr,
                                     Eigen::Matrix<double, 3, 2>* J_input = nullptr,
                                     Eigen::Vector3d* J_w_prev = nullptr) {
  const double w_exec = blend_previous * w_prev + (1.0 - blend_previous) * u.w;  // (MPC1)
  const double a1 = state[2];
  const double a2 = a1 + 0.5 * w_exec * dt;
  const double a3 = a1 + w_exec * dt;
  const double c1 = std::cos(a1), c2 = std::cos(a2), c3 = std::cos(a3);
  const double s1 = std::sin(a1), s2 = std::sin(a2), s3 = std::sin(a3);
  const double k = dt / 6.0;
  const double C = c1 + 4.0 * c2 + c3, S = s1 + 4.0 * s2 + s3;
  const double dx = k * u.v * C, dy = k * u.v * S;  // (MPC2)
  if (J_state) {
    J_state->setIdentity();
    (*J_state)(0, 2) = -dy;
    (*J_state)(1, 2) = dx;
  }
  if (J_input || J_w_prev) {
    // (MPC3) d(dx)/d(w_exec) = k v (-4 sin a2 dt/2 - sin a3 dt), likewise for dy
    const Eigen::Vector3d d_w_exec(k * u.v * dt * (-2.0 * s2 - s3), k * u.v * dt * (2.0 * c2 + c3), dt);
    if (J_input) {
      J_input->col(0) = Eigen::Vector3d(k * C, k * S, 0.0);
      J_input->col(1) = (1.0 - blend_previous) * d_w_exec;
    }
    if (J_w_prev) *J_w_prev = blend_previous * d_w_exec;
  }
  return Eigen::Vector3d(state[0] + dx, state[1] + dy, state[2] + w_exec * dt);
}

}  // namespace drtr
