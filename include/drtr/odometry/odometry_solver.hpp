// drtr/odometry/odometry_solver.hpp: the maximisers of DRO's objective (ALGORITHMS.md section 2,
// "Solver"): the reference normalised gradient ascent and a faster damped Newton method.
//
// Both maximise J(x) over a state of dimension 2 (v with a gyro) or 3 (v, w without) through a
// Problem with
//   int dimension() const;                               // 2 or 3
//   double value(const Eigen::Vector3d& x);              // J(x)
//   ObjectiveDerivatives gradient(const Eigen::Vector3d& x);      // J and dJ/dx (exact)
//   ObjectiveDerivatives smooth_model(const Eigen::Vector3d& x);  // J, gradient, Hessian model
// (entries beyond dimension() are ignored and kept 0).
//
// Reference solver (reference behaviour of section 2):
//   (R1) x <- x + q grad / |grad|, q = initial_step at the start;
//   (R2) whenever J drops, revert to the last improving x and halve q;
//   (R3) stop when q < min_step, the accepted step < step_tolerance, the relative increase of J
//        < relative_tolerance, or after max_iterations evaluations.
// Newton solver (free choice; test_dro.cpp shows it reaches the reference's optimum): with the
// smooth model's gradient g and Hessian H at x (H negative definite near a maximum),
//   (N1) (-H + mu D) delta = g,  D = diag(|H_ii|) (Levenberg-Marquardt damping, mu = 0 first),
//   (N2) accept x + delta when J increases, else mu <- max(4 mu, 1e-3), the next trial at most
//        half as long as the rejected one (in units of max_step), and retry (at most
//        max_backtracks rejections; then stop: no ascent left at this scale), except that once
//        a step was accepted, a rejected one whose predicted gain is below noise_tolerance |J|
//        is J's float noise and ends the solve at once; a (-H + mu D) that is not positive
//        definite raises mu the same way without counting,
//   (N3) stop when |delta| < step_tolerance or the relative increase of J, achieved or predicted
//        by the model (g^T delta - delta^T A delta / 2), < relative_tolerance, or after
//        max_iterations accepted steps.
// A -H that is not positive definite (a saddle, or the edge of the map's support) is damped
// until it is, so every accepted step increases J: the solvers can only stall, never diverge.
// Non-finite values end the solve with Status::kNumericalFailure and the last finite state.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <cmath>
#include <limits>

#include "drtr/core/error.hpp"
#include "drtr/odometry/correlation_objective.hpp"

namespace drtr {

/// How a solve ended.
enum class SolverStatus {
  kConverged,          ///< a stopping tolerance was met
  kMaxIterations,      ///< the iteration budget ran out first
  kNoProgress,         ///< no step increased J (a flat or empty objective)
  kNumericalFailure,   ///< J or its derivatives became non-finite
};

inline const char* to_string(SolverStatus status) {
  switch (status) {
    case SolverStatus::kConverged: return "converged";
    case SolverStatus::kMaxIterations: return "max iterations";
    case SolverStatus::kNoProgress: return "no progress";
    case SolverStatus::kNumericalFailure: return "numerical failure";
  }
  return "unknown";
}

struct SolverSummary {
  SolverStatus status = SolverStatus::kNoProgress;
  Eigen::Vector3d x = Eigen::Vector3d::Zero();  ///< the best state found
  double initial_value = 0;                     ///< J(x0)
  double value = 0;                             ///< J(x)
  int iterations = 0;                           ///< objective evaluations (reference) / steps (Newton)
  int evaluations = 0;                          ///< objective evaluations of any kind
  int pixels_inside = 0;                        ///< ObjectiveDerivatives::pixels_inside at x
};

/// Reference normalised gradient ascent, (R1)-(R3). Defaults are the published values.
struct GradientAscentOptions {
  double initial_step = 0.1;          ///< q at the start [state units]
  double min_step = 1e-5;             ///< stop when q falls below [state units]
  double step_tolerance = 1e-5;       ///< stop when an accepted step is shorter [state units]
  double relative_tolerance = 1e-6;   ///< stop when J grows by less than this fraction
  int max_iterations = 250;           ///< evaluations at most

  void validate() const {
    ensure(initial_step > 0 && min_step > 0 && step_tolerance >= 0 && relative_tolerance >= 0 &&
               max_iterations > 0 && std::isfinite(initial_step),
           ErrorCode::kInvalidArgument,
           "gradient ascent options: steps must be positive, tolerances >= 0, iterations > 0");
  }
};

/// Damped Newton, (N1)-(N3).
struct NewtonOptions {
  double step_tolerance = 1e-5;       ///< stop when |delta| is shorter [state units]
  double relative_tolerance = 1e-9;   ///< stop when J grows (or would grow) by less than this fraction
  int max_iterations = 30;            ///< accepted steps at most
  /// Rejected trials (J decreased) per step before stopping (N2).
  int max_backtracks = 3;
  /// Once a step was accepted, a rejected trial whose predicted gain is below this fraction of J
  /// ends the solve: the float sums of J (about 1e5 pixels) are noisy at the 1e-7 to 1e-6 level,
  /// and the damped retries would spend max_backtracks evaluations on that noise (measured: on
  /// half the frames of a drive).
  double noise_tolerance = 1e-6;
  /// Largest change of each state component in one step ([m/s, m/s, rad/s]); a longer step is
  /// shortened (direction kept) so that a direction the objective hardly constrains (the yaw
  /// rate of a radar standing still) cannot jump far on a flat objective. A rejected trial
  /// halves the limit for the next one (N2): damping alone leaves a clipped component at its
  /// limit, and the retries would repeat the same overshoot (measured: a yaw rate changing by
  /// 0.2 rad/s between scans kept the previous scan's state on 5 of 59 frames of a slalom).
  Eigen::Vector3d max_step = Eigen::Vector3d(1.0, 1.0, 0.2);

  void validate() const {
    ensure(step_tolerance >= 0 && relative_tolerance >= 0 && max_iterations > 0 &&
               max_backtracks >= 0 && noise_tolerance >= 0 && (max_step.array() > 0).all(),
           ErrorCode::kInvalidArgument,
           "Newton options: tolerances >= 0, iterations > 0, backtracks >= 0, max_step > 0");
  }
};

namespace detail {
// v with the entries beyond dim zeroed (fixed-size: no dynamic blocks, no allocation).
inline Eigen::Vector3d masked(const Eigen::Vector3d& v, int dim) {
  return dim == 3 ? v : Eigen::Vector3d(v[0], v[1], 0.0);
}
inline Eigen::Matrix3d masked(const Eigen::Matrix3d& m, int dim) {
  if (dim == 3) return m;
  Eigen::Matrix3d out = Eigen::Matrix3d::Zero();
  out.topLeftCorner<2, 2>() = m.topLeftCorner<2, 2>();
  return out;
}
inline bool finite(const ObjectiveDerivatives& d, int dim) {
  return std::isfinite(d.value) && masked(d.gradient, dim).allFinite() &&
         masked(d.hessian, dim).allFinite();
}
inline double relative_increase(double before, double after) {
  return (after - before) / std::max(std::abs(before), std::numeric_limits<double>::min());
}
}  // namespace detail

template <typename Problem>
SolverSummary solve_gradient_ascent(Problem& problem, const Eigen::Vector3d& x0,
                                    const GradientAscentOptions& options = {}) {
  options.validate();
  const int dim = problem.dimension();
  SolverSummary s;
  s.x = detail::masked(x0, dim);
  ObjectiveDerivatives best = problem.gradient(s.x);
  s.evaluations = 1;
  s.initial_value = s.value = best.value;
  if (!detail::finite(best, dim)) {
    s.status = SolverStatus::kNumericalFailure;
    return s;
  }
  double q = options.initial_step;
  bool improved = false;
  s.status = SolverStatus::kMaxIterations;
  for (s.iterations = 1; s.iterations < options.max_iterations; ++s.iterations) {
    const Eigen::Vector3d g = detail::masked(best.gradient, dim);
    const double norm = g.norm();
    if (!(norm > 0)) {
      s.status = improved ? SolverStatus::kConverged : SolverStatus::kNoProgress;
      break;
    }
    const Eigen::Vector3d x = s.x + (q / norm) * g;  // (R1)
    const ObjectiveDerivatives trial = problem.gradient(x);
    ++s.evaluations;
    if (!detail::finite(trial, dim)) {
      s.status = SolverStatus::kNumericalFailure;
      break;
    }
    if (trial.value < best.value) {  // (R2)
      q *= 0.5;
      if (q < options.min_step) {
        s.status = improved ? SolverStatus::kConverged : SolverStatus::kNoProgress;
        break;
      }
      continue;
    }
    const double step = (x - s.x).norm();
    const double gain = detail::relative_increase(best.value, trial.value);
    s.x = x;
    best = trial;
    improved = true;
    if (step < options.step_tolerance || gain < options.relative_tolerance) {  // (R3)
      s.status = SolverStatus::kConverged;
      break;
    }
  }
  s.value = best.value;
  s.pixels_inside = best.pixels_inside;
  return s;
}

template <typename Problem>
SolverSummary solve_newton(Problem& problem, const Eigen::Vector3d& x0,
                           const NewtonOptions& options = {}) {
  options.validate();
  const int dim = problem.dimension();
  SolverSummary s;
  s.x = detail::masked(x0, dim);
  ObjectiveDerivatives model = problem.smooth_model(s.x);
  s.evaluations = 1;
  s.initial_value = s.value = model.value;
  if (!detail::finite(model, dim)) {
    s.status = SolverStatus::kNumericalFailure;
    return s;
  }
  s.status = SolverStatus::kMaxIterations;
  bool improved = false, numerical_failure = false;
  while (s.iterations < options.max_iterations && !numerical_failure) {
    // Fixed 3x3 algebra (no allocation); with dim = 2 the unused row and column are identity.
    const Eigen::Vector3d g = detail::masked(model.gradient, dim);
    if (!(g.norm() > 0)) {
      s.status = improved ? SolverStatus::kConverged : SolverStatus::kNoProgress;
      break;
    }
    Eigen::Matrix3d negH = -detail::masked(model.hessian, dim);
    if (dim == 2) negH(2, 2) = 1.0;
    Eigen::Vector3d D = negH.diagonal().cwiseAbs();
    D = D.cwiseMax(1e-9 * std::max(D.maxCoeff(), 1e-12));
    double mu = 0;
    double limit = 1.0;  // the next trial's largest |delta_i| / max_step_i (N2)
    bool accepted = false;
    // Damping that only makes A positive definite is free; rejected trials count.
    for (int rejected = 0, indefinite = 0; rejected <= options.max_backtracks && indefinite < 40;) {
      Eigen::Matrix3d A = negH;
      A.diagonal() += mu * D;  // (N1)
      const Eigen::LLT<Eigen::Matrix3d> llt(A);
      if (llt.info() != Eigen::Success) {
        mu = std::max(4 * mu, 1e-3);
        ++indefinite;
        continue;
      }
      Eigen::Vector3d delta = llt.solve(g);
      delta[2] = dim == 3 ? delta[2] : 0.0;
      if (!delta.allFinite()) {
        numerical_failure = true;
        break;
      }
      const double excess = delta.cwiseAbs().cwiseQuotient(options.max_step).maxCoeff();
      if (excess > limit) delta *= limit / excess;
      // (N3) before spending an evaluation: the model's predicted gain g^T delta - delta^T A
      // delta / 2 (at most g^T delta / 2 undamped) is below the tolerance, or the step is.
      const double predicted = g.dot(delta) - 0.5 * delta.dot(A * delta);
      if (predicted <= options.relative_tolerance * std::abs(model.value) ||
          delta.norm() < options.step_tolerance) {
        s.status = SolverStatus::kConverged;
        accepted = true;
        break;
      }
      const Eigen::Vector3d x = s.x + delta;
      // One pass gives the trial's value and its model for the next step.
      const ObjectiveDerivatives next = problem.smooth_model(x);
      ++s.evaluations;
      if (!detail::finite(next, dim)) {
        numerical_failure = true;
        break;
      }
      if (next.value < model.value) {  // (N2)
        // After an accepted step, a rejected one that promised less than the float noise of J
        // is that noise (more damping would only shorten the same step): converged.
        if (improved && predicted <= options.noise_tolerance * std::abs(model.value)) break;
        mu = std::max(4 * mu, 1e-3);
        limit = 0.5 * std::min(limit, excess);
        ++rejected;
        continue;
      }
      const double gain = detail::relative_increase(model.value, next.value);
      s.x = x;
      model = next;
      accepted = improved = true;
      ++s.iterations;
      if (delta.norm() < options.step_tolerance || gain < options.relative_tolerance)  // (N3)
        s.status = SolverStatus::kConverged;
      break;
    }
    if (numerical_failure) {
      s.status = SolverStatus::kNumericalFailure;
      break;
    }
    if (!accepted) {
      s.status = improved ? SolverStatus::kConverged : SolverStatus::kNoProgress;
      break;
    }
    if (s.status == SolverStatus::kConverged) break;
  }
  s.value = model.value;
  s.pixels_inside = model.pixels_inside;
  if (!std::isfinite(s.value)) s.status = SolverStatus::kNumericalFailure;
  return s;
}

}  // namespace drtr
