// drtr/control/mpc_tracker.hpp: closed-loop path tracking by model-predictive control
// (ALGORITHMS.md section 5), solved by a projected Gauss-Newton method with box constraints, in the
// style of Ceres' tiny_solver: one Options struct, a Summary with a status, every buffer sized in
// the constructor and no allocation inside solve().
//
// Problem, single shooting over z = (v_0, w_0, ..., v_(N-1), w_(N-1)), N = horizon, dt = step_s:
//   (MPC1)-(MPC2) x_0 = the pose, x_(j+1) = unicycle_step(x_j, u_j, w_(j-1), dt) (unicycle_model.hpp),
//          w_(-1) = the measured (executing) yaw rate.
//   (MPC4) speed scheduling: v_f = max(min(min_scheduled_speed, v_target),
//          v_target / (1 + curvature_gain kappa^2)), kappa the mean |curvature| of the path over the
//          horizon's reach [s0, s0 + v_target N dt]; v_f = 0 when v_target <= 0 (stop).
//   (MPC5) references: the path poses at s_j = min(s0 + j v_f dt, length), j = 1..N, s0 the
//          projection of the pose; clamped at the end, so that the vehicle stops there.
//   (MPC6) cost C(z) = |r(z)|^2 = sum_(j=1..N) q_p |p_j - p_ref,j|^2 + q_h wrap(theta_j - theta_ref,j)^2
//                        + u_(j-1)^T R u_(j-1) + (u_(j-1) - u_(j-2))^T R_d (u_(j-1) - u_(j-2)),
//          u_(-1) = the measured input: exactly the specification's sum (no factor 1/2), with
//          r the 7N residuals sqrt(weight) (...) in the order position (2), heading (1),
//          input (2), input change (2) per step.
//   (MPC7) bounds |v_j| <= max_speed, |w_j| <= max_yaw_rate.
// Solver:
//   (GN1) Jacobian J = dr/dz by forward sensitivity: S_0 = 0,
//          S_(j+1) = A_j S_j + B_j E_(u_j) + c_j E_(w_(j-1)) (c_0 term absent: w_(-1) is data),
//          A, B, c the Jacobians of unicycle_step (MPC3); then H = J^T J + lambda I, g = J^T r
//          (half the gradient of C), lambda = 1e-9 (1 + max diag J^T J), which only guards
//          against exact singularity (R > 0 already makes J^T J positive definite).
//   (GN2) active set: the variables at a bound whose gradient pushes them outward; the Newton step
//          on the free variables, d_F = -H_FF^-1 g_F (LDLT), d_A = 0. H_FF is solved as H with the
//          active rows and columns replaced by the identity, so that the factorization keeps its
//          size and storage.
//   (GN3) projected backtracking: z(alpha) = P(z + alpha d), alpha = 1, 1/2, ...; accepted when
//          C(z(alpha)) <= C(z) + 2 c1 g^T (z(alpha) - z) (Armijo along the projection arc,
//          c1 = 1e-4) and not above C(z).
//   (GN4) stop when |z(alpha) - z| < step_tolerance (converged; also when no step of that size
//          decreases the cost), or after max_iterations.
//   (GN5) warm start: the previous solution, clamped to the bounds; cold: (v_f, 0) for every step.
// double only, not templated on Scalar: one small dense problem per control period.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "drtr/control/reference_path.hpp"
#include "drtr/control/unicycle_model.hpp"
#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"

namespace drtr {

struct MpcOptions {
  int horizon = 15;                                 ///< N steps [1]
  double step_s = 0.25;                             ///< [s] dt of the horizon
  double position_weight = 10.0;                    ///< [1/m^2] q_p of (MPC6)
  double heading_weight = 1.0;                      ///< [1/rad^2] q_h of (MPC6), on the wrapped difference
  Eigen::Vector2d input_weight{1.0, 1.0};           ///< [s^2/m^2, s^2/rad^2] diag R of (MPC6)
  Eigen::Vector2d input_change_weight{0.1, 0.5};    ///< diag R_d of (MPC6), against the measured input first
  double max_speed = 1.5;                           ///< [m/s] (MPC7) |v| bound
  double max_yaw_rate = 0.5;                        ///< [rad/s] (MPC7) |w| bound
  double target_speed = 1.0;                        ///< [m/s] v_target of (MPC4) when solve() gets NaN
  double min_scheduled_speed = 0.5;                 ///< [m/s] (MPC4)
  double curvature_gain = 2.5;                      ///< [m^2] (MPC4)
  double blend_previous = 0.4;                      ///< [1] b of (MPC1)
  int max_iterations = 20;                          ///< (GN4)
  double step_tolerance = 1e-6;                     ///< (GN4) |step of z| [m/s, rad/s]

  /// Throws Error(kInvalidArgument) naming the first field out of its domain.
  void validate() const {
    const auto check = [](bool ok, const char* what) {
      ensure(ok, ErrorCode::kInvalidArgument, std::string("MPC options: ") + what);
    };
    check(horizon >= 1 && horizon <= 1000, "horizon must be in [1, 1000]");
    check(std::isfinite(step_s) && step_s > 0, "step_s must be finite and > 0");
    check(std::isfinite(position_weight) && position_weight >= 0, "position_weight must be finite and >= 0");
    check(std::isfinite(heading_weight) && heading_weight >= 0, "heading_weight must be finite and >= 0");
    check(input_weight.allFinite() && (input_weight.array() >= 0).all(),
          "input_weight must be finite and >= 0");
    check(input_change_weight.allFinite() && (input_change_weight.array() >= 0).all(),
          "input_change_weight must be finite and >= 0");
    check(std::isfinite(max_speed) && max_speed > 0, "max_speed must be finite and > 0");
    check(std::isfinite(max_yaw_rate) && max_yaw_rate > 0, "max_yaw_rate must be finite and > 0");
    check(std::isfinite(target_speed), "target_speed must be finite");
    check(std::isfinite(min_scheduled_speed) && min_scheduled_speed >= 0,
          "min_scheduled_speed must be finite and >= 0");
    check(std::isfinite(curvature_gain) && curvature_gain >= 0, "curvature_gain must be finite and >= 0");
    check(std::isfinite(blend_previous) && blend_previous >= 0 && blend_previous < 1,
          "blend_previous must be in [0, 1)");
    check(max_iterations >= 1, "max_iterations must be >= 1");
    check(std::isfinite(step_tolerance) && step_tolerance > 0, "step_tolerance must be finite and > 0");
  }
};

enum class MpcStatus {
  kConverged,        ///< (GN4) the step fell below step_tolerance
  kMaxIterations,    ///< max_iterations without meeting the tolerance (the iterate is still usable)
  kNumericalFailure, ///< a non-finite cost or a failed factorization: the input is the stop {0, 0}
};

inline const char* to_string(MpcStatus s) {
  switch (s) {
    case MpcStatus::kConverged: return "converged";
    case MpcStatus::kMaxIterations: return "max iterations";
    case MpcStatus::kNumericalFailure: return "numerical failure";
  }
  return "unknown";
}

struct MpcSummary {
  MpcStatus status = MpcStatus::kNumericalFailure;
  int iterations = 0;                      ///< linearizations (GN1) performed
  double initial_cost = 0, final_cost = 0; ///< (MPC6) at the start point (GN5) and the solution
  double s0 = 0;                           ///< [m] arclength of the projection of the pose
  double scheduled_speed = 0;              ///< [m/s] v_f of (MPC4)
  bool converged() const { return status == MpcStatus::kConverged; }
};

class MpcTracker {
 public:
  MpcTracker() : MpcTracker(MpcOptions{}) {}
  /// Validates the options and allocates every buffer of solve().
  explicit MpcTracker(const MpcOptions& options)
      : options_((options.validate(), options)), ldlt_(2 * static_cast<Eigen::Index>(options_.horizon)) {
    const int N = options_.horizon, n = 2 * N, m = kResidualsPerStep * N;
    z_.setZero(n);
    z_trial_.setZero(n);
    d_.setZero(n);
    g_.setZero(n);
    rhs_.setZero(n);
    lower_.resize(n);
    upper_.resize(n);
    for (int j = 0; j < N; ++j) {
      lower_[2 * j] = -options_.max_speed;
      upper_[2 * j] = options_.max_speed;
      lower_[2 * j + 1] = -options_.max_yaw_rate;
      upper_[2 * j + 1] = options_.max_yaw_rate;
    }
    active_.assign(static_cast<std::size_t>(n), 0);
    r_.setZero(m);
    r_trial_.setZero(m);
    Jt_.setZero(n, m);
    H_.setZero(n, n);
    H_reduced_.setIdentity(n, n);
    ldlt_.compute(H_reduced_);  // a defined state for copies made before the first solve
    S_.setZero(3, n);
    references_.assign(static_cast<std::size_t>(N), Eigen::Vector3d::Zero());
    states_.assign(static_cast<std::size_t>(N + 1), Eigen::Vector3d::Zero());
    plan_.assign(static_cast<std::size_t>(N), UnicycleInput{});
    predicted_.assign(static_cast<std::size_t>(N + 1), Eigen::Vector3d::Zero());
    sqrt_position_ = std::sqrt(options_.position_weight);
    sqrt_heading_ = std::sqrt(options_.heading_weight);
    sqrt_input_ = options_.input_weight.cwiseSqrt();
    sqrt_change_ = options_.input_change_weight.cwiseSqrt();
  }

  const MpcOptions& options() const { return options_; }

  /// One solve, every control period: pose = the estimated vehicle pose in the path's frame;
  /// measured = the input being executed now (the previous command); s_hint [m] and window_m [m]
  /// bound the projection (P4) (window_m <= 0: the whole path); target_speed [m/s] = v_target of
  /// (MPC4), options().target_speed when NaN, <= 0 to stop. Returns the first input of the
  /// solution, always within the bounds (MPC7): the stop {0, 0} on a numerical failure. Warm-starts
  /// from the previous solution (GN5). Throws Error(kInvalidArgument) on an empty path or
  /// non-finite pose, measured input, s_hint, window_m or an infinite target_speed.
  /// No allocation: every buffer is sized in the constructor, the path queries do not allocate,
  /// Eigen works in place on them and the LDLT reuses its storage (the size never changes); the
  /// argument checks throw without building a message string first. (Checked: no operator new
  /// and no Eigen allocation, EIGEN_RUNTIME_NO_MALLOC, over 300 closed-loop solves, cold and warm.)
  UnicycleInput solve(const ReferencePath& path, const SE2d& pose, const UnicycleInput& measured, double s_hint,
                      double window_m, double target_speed, MpcSummary& summary) {
    summary = MpcSummary{};
    // if-throw, not ensure(): ensure's message string would allocate on every solve
    const auto fail = [](const char* message) { throw Error(ErrorCode::kInvalidArgument, message); };
    if (path.empty()) fail("MPC: the reference path is empty");
    if (!pose.translation().allFinite() || !pose.unit_complex().allFinite()) fail("MPC: the pose is not finite");
    if (!std::isfinite(measured.v) || !std::isfinite(measured.w)) fail("MPC: the measured input is not finite");
    if (!std::isfinite(s_hint) || !std::isfinite(window_m)) fail("MPC: s_hint and window_m must be finite");
    if (std::isinf(target_speed)) fail("MPC: target_speed must be finite or NaN");
    const int N = options_.horizon, n = 2 * N;
    const double dt = options_.step_s;

    summary.s0 = path.project(pose.translation(), s_hint, window_m);
    const double v_target = std::isnan(target_speed) ? options_.target_speed : target_speed;
    double v_f = 0;  // (MPC4)
    if (v_target > 0) {
      const double kappa = path.mean_abs_curvature(summary.s0, summary.s0 + v_target * N * dt);
      v_f = std::max(std::min(options_.min_scheduled_speed, v_target),
                     v_target / (1.0 + options_.curvature_gain * kappa * kappa));
    }
    summary.scheduled_speed = v_f;
    for (int j = 0; j < N; ++j) {  // (MPC5)
      const SE2d T = path.pose_at(std::min(summary.s0 + (j + 1) * v_f * dt, path.length()));
      references_[static_cast<std::size_t>(j)] = Eigen::Vector3d(T.x(), T.y(), T.angle());
    }
    x0_ = Eigen::Vector3d(pose.x(), pose.y(), pose.angle());
    measured_ = measured;

    if (!warm_) {  // (GN5)
      for (int j = 0; j < N; ++j) {
        z_[2 * j] = v_f;
        z_[2 * j + 1] = 0;
      }
    }
    project_to_bounds(z_);

    double cost = linearize();
    summary.initial_cost = cost;
    summary.status = MpcStatus::kMaxIterations;
    for (int it = 0; it < options_.max_iterations && summary.status == MpcStatus::kMaxIterations; ++it) {
      if (!std::isfinite(cost) || !g_.allFinite()) {
        summary.status = MpcStatus::kNumericalFailure;
        break;
      }
      summary.iterations = it + 1;
      // (GN2) active set and the reduced system, at the full size
      H_reduced_ = H_;
      for (int i = 0; i < n; ++i) {
        active_[static_cast<std::size_t>(i)] =
            (z_[i] <= lower_[i] + kBoundTolerance && g_[i] > 0) || (z_[i] >= upper_[i] - kBoundTolerance && g_[i] < 0);
      }
      for (int i = 0; i < n; ++i) {
        rhs_[i] = -g_[i];
        if (!active_[static_cast<std::size_t>(i)]) continue;
        H_reduced_.row(i).setZero();
        H_reduced_.col(i).setZero();
        H_reduced_(i, i) = 1.0;
        rhs_[i] = 0.0;
      }
      ldlt_.compute(H_reduced_);
      if (ldlt_.info() != Eigen::Success || !(ldlt_.vectorD().minCoeff() > 0)) {
        summary.status = MpcStatus::kNumericalFailure;
        break;
      }
      d_ = ldlt_.solve(rhs_);
      if (!d_.allFinite()) {
        summary.status = MpcStatus::kNumericalFailure;
        break;
      }
      // (GN3) projected backtracking
      double alpha = 1.0;
      bool stop = false;
      for (int k = 0; k < kMaxBacktracks; ++k, alpha *= 0.5) {
        z_trial_ = z_ + alpha * d_;
        project_to_bounds(z_trial_);
        double step2 = 0, slope = 0;
        for (int i = 0; i < n; ++i) {
          const double dz = z_trial_[i] - z_[i];
          step2 += dz * dz;
          slope += g_[i] * dz;
        }
        const double step = std::sqrt(step2);
        const double trial_cost = rollout(z_trial_, r_trial_);
        if (std::isfinite(trial_cost) && trial_cost <= cost && trial_cost <= cost + 2.0 * kArmijo * slope) {
          z_.swap(z_trial_);
          if (step < options_.step_tolerance) {  // (GN4)
            stop = true;
            cost = trial_cost;
          } else {
            cost = linearize();
          }
          break;
        }
        if (step < options_.step_tolerance) {  // (GN4) no decrease left at this resolution
          stop = true;
          break;
        }
      }
      if (stop) summary.status = MpcStatus::kConverged;
    }

    if (summary.status == MpcStatus::kNumericalFailure) {
      reset();
      for (auto& u : plan_) u = UnicycleInput{};
      for (auto& x : predicted_) x = x0_;
      summary.final_cost = std::numeric_limits<double>::quiet_NaN();
      return UnicycleInput{};
    }
    warm_ = true;
    summary.final_cost = rollout(z_, r_);  // also leaves the predicted states in states_
    for (int j = 0; j < N; ++j) plan_[static_cast<std::size_t>(j)] = UnicycleInput{z_[2 * j], z_[2 * j + 1]};
    for (int j = 0; j <= N; ++j) predicted_[static_cast<std::size_t>(j)] = states_[static_cast<std::size_t>(j)];
    return plan_.front();
  }

  /// The last solution, N inputs.
  const std::vector<UnicycleInput>& plan() const { return plan_; }
  /// The predicted states (x, y, theta) of the last solution, N + 1, the first the pose.
  const std::vector<Eigen::Vector3d>& predicted() const { return predicted_; }
  /// Forgets the warm start: the next solve starts cold (GN5).
  void reset() { warm_ = false; }

 private:
  static constexpr int kResidualsPerStep = 7;
  static constexpr int kMaxBacktracks = 40;
  static constexpr double kArmijo = 1e-4;          ///< c1 of (GN3)
  static constexpr double kBoundTolerance = 1e-12; ///< [m/s, rad/s] "at a bound" in (GN2)
  static constexpr double kDamping = 1e-9;         ///< lambda of (GN1), relative

  void project_to_bounds(Eigen::VectorXd& z) const {
    for (Eigen::Index i = 0; i < z.size(); ++i) z[i] = std::clamp(z[i], lower_[i], upper_[i]);
  }

  double w_prev_of_step(const Eigen::VectorXd& z, int j) const { return j == 0 ? measured_.w : z[2 * j - 1]; }

  /// The input residuals of step j + 1 (rows 3..6 of its block) into r; returns their squared sum.
  double input_residuals(const Eigen::VectorXd& z, int j, Eigen::VectorXd& r) const {
    const int row = kResidualsPerStep * j;
    const double v = z[2 * j], w = z[2 * j + 1];
    const double v_prev = j == 0 ? measured_.v : z[2 * j - 2], w_prev = w_prev_of_step(z, j);
    r[row + 3] = sqrt_input_[0] * v;
    r[row + 4] = sqrt_input_[1] * w;
    r[row + 5] = sqrt_change_[0] * (v - v_prev);
    r[row + 6] = sqrt_change_[1] * (w - w_prev);
    return r.segment<4>(row + 3).squaredNorm();
  }

  /// The state residuals (rows 0..2 of step j + 1's block) of state x = x_(j+1) into r.
  double state_residuals(const Eigen::Vector3d& x, int j, Eigen::VectorXd& r) const {
    const int row = kResidualsPerStep * j;
    const Eigen::Vector3d& ref = references_[static_cast<std::size_t>(j)];
    r[row] = sqrt_position_ * (x[0] - ref[0]);
    r[row + 1] = sqrt_position_ * (x[1] - ref[1]);
    r[row + 2] = sqrt_heading_ * control_detail::wrap_angle(x[2] - ref[2]);
    return r.segment<3>(row).squaredNorm();
  }

  /// (MPC6) C(z), the residuals into r and the states into states_.
  double rollout(const Eigen::VectorXd& z, Eigen::VectorXd& r) {
    const int N = options_.horizon;
    states_[0] = x0_;
    double cost = 0;
    for (int j = 0; j < N; ++j) {
      const std::size_t k = static_cast<std::size_t>(j);
      states_[k + 1] = unicycle_step(states_[k], UnicycleInput{z[2 * j], z[2 * j + 1]}, w_prev_of_step(z, j),
                                     options_.step_s, options_.blend_previous);
      cost += state_residuals(states_[k + 1], j, r) + input_residuals(z, j, r);
    }
    return cost;
  }

  /// (GN1) at z_: r_, J^T (in Jt_, one column per residual), H_ and g_; returns C(z_).
  double linearize() {
    const int N = options_.horizon, n = 2 * N;
    const double b = options_.blend_previous;
    Jt_.setZero();
    S_.setZero();
    states_[0] = x0_;
    double cost = 0;
    Eigen::Matrix3d A;
    Eigen::Matrix<double, 3, 2> B;
    Eigen::Vector3d c;
    for (int j = 0; j < N; ++j) {
      const std::size_t k = static_cast<std::size_t>(j);
      states_[k + 1] = unicycle_step(states_[k], UnicycleInput{z_[2 * j], z_[2 * j + 1]}, w_prev_of_step(z_, j),
                                     options_.step_s, b, &A, &B, &c);
      // S_(j+1) = A S_j + B E(u_j) + c E(w_(j-1)); S_j is zero right of column 2j
      for (int col = 0; col < 2 * j; ++col) {
        const Eigen::Vector3d s = A * S_.col(col);
        S_.col(col) = s;
      }
      S_.col(2 * j) = B.col(0);
      S_.col(2 * j + 1) = B.col(1);
      if (j > 0) S_.col(2 * j - 1) += c;
      cost += state_residuals(states_[k + 1], j, r_) + input_residuals(z_, j, r_);
      const int row = kResidualsPerStep * j;
      for (int col = 0; col < 2 * j + 2; ++col) {
        Jt_(col, row) = sqrt_position_ * S_(0, col);
        Jt_(col, row + 1) = sqrt_position_ * S_(1, col);
        Jt_(col, row + 2) = sqrt_heading_ * S_(2, col);
      }
      Jt_(2 * j, row + 3) = sqrt_input_[0];
      Jt_(2 * j + 1, row + 4) = sqrt_input_[1];
      Jt_(2 * j, row + 5) = sqrt_change_[0];
      Jt_(2 * j + 1, row + 6) = sqrt_change_[1];
      if (j > 0) {
        Jt_(2 * j - 2, row + 5) = -sqrt_change_[0];
        Jt_(2 * j - 1, row + 6) = -sqrt_change_[1];
      }
    }
    // H = J^T J, g = J^T r over the nonzero columns of each residual (step j: inputs < 2j + 2)
    H_.setZero();
    g_.setZero();
    for (int j = 0; j < N; ++j) {
      const int first = std::max(0, 2 * j - 2), end = 2 * j + 2;
      for (int row = kResidualsPerStep * j; row < kResidualsPerStep * (j + 1); ++row) {
        const int begin = row - kResidualsPerStep * j < 3 ? 0 : first;
        const double ri = r_[row];
        for (int a = begin; a < end; ++a) {
          const double ja = Jt_(a, row);
          if (ja == 0.0) continue;
          g_[a] += ja * ri;
          for (int e = begin; e <= a; ++e) H_(a, e) += ja * Jt_(e, row);
        }
      }
    }
    double max_diagonal = 0;
    for (int a = 0; a < n; ++a) max_diagonal = std::max(max_diagonal, H_(a, a));
    const double lambda = kDamping * (1.0 + max_diagonal);
    for (int a = 0; a < n; ++a) {
      H_(a, a) += lambda;
      for (int e = 0; e < a; ++e) H_(e, a) = H_(a, e);
    }
    return cost;
  }

  MpcOptions options_;
  double sqrt_position_ = 0, sqrt_heading_ = 0;
  Eigen::Vector2d sqrt_input_, sqrt_change_;
  bool warm_ = false;
  Eigen::Vector3d x0_ = Eigen::Vector3d::Zero();
  UnicycleInput measured_;
  Eigen::VectorXd z_, z_trial_, d_, g_, rhs_, lower_, upper_, r_, r_trial_;
  std::vector<char> active_;
  Eigen::MatrixXd Jt_, H_, H_reduced_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> S_;
  Eigen::LDLT<Eigen::MatrixXd> ldlt_;
  std::vector<Eigen::Vector3d> references_, states_, predicted_;
  std::vector<UnicycleInput> plan_;
};

}  // namespace drtr
