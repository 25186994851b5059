// drtr/localization/direct_localizer.hpp: DRL, the Gauss-Newton direct localizer of ALGORITHMS.md
// section 4, in the style of Ceres' tiny_solver: one Options struct, a Summary with a status, no
// allocation inside the iterations.
//
//   (GN1) at T_k: H = sum w J^T J, g = sum w J^T e over the gated voxels (localization_problem.hpp
//         R1-R4); delta = -H^-1 g (LDLT); T_(k+1) = T_k exp(delta).
//   (GN1b) free: once a step points back against the previous one (negative dot product) the
//         steps are halved, and halved again at every further reversal; the plain Gauss-Newton
//         cycles there between two iterates 1-2 cm apart, across a kink of the bilinear
//         interpolant, until the iteration limit.
//   (GN2) stop when the step taken is below step_tolerance (1e-3, the norm of (m, m, rad)):
//         converged; after max_iterations: not converged. 30 by default, the method's 15 plus
//         room for the gating decided again (GN2b) and the damped steps (GN1b): with the 0.5 m
//         voxels (voxel_submap.hpp) a solve from 1 m and 3 deg off takes up to 25 iterations
//         (the teach-repeat test's basin check: up to 20 to approach in 1-2 cm steps while the
//         images barely overlap, 3-4 after the new gating; up to 16 while the smoothed scans
//         were smeared along the beams, smoothed_scan.hpp (S3)), and in the corridor world 3 of 1070
//         repeat frames stopped 1-2 iterations short of 15 with 1 m voxels (none with 20, the
//         same accuracy). Converged solves stop where they did: 2-3 iterations on a tracked
//         repeat (bench_localization).
//   (GN2b) the gating (R3) is decided at the initial guess; when the solution lies more than
//         regate_distance_m from it, the gating is decided once more there and the iterations
//         go on (within the same max_iterations): from 1 m off, voxels near the edge of an
//         occluded region are otherwise judged from the wrong place.
//   (GN3) covariance = H^-1 at the solution (the inverse Gauss-Newton Hessian), in the tangent of
//         T_vertex_live (x, y, theta), right perturbation.
//   (GN4) conditioning: the translation block of H^-1's inverse, i.e. the information about
//         position with the heading marginalised, Lambda = H_tt - H_ttheta H_thetatheta^-1
//         H_thetat; ill-conditioned when its eigenvalue ratio lambda_min / lambda_max falls
//         below min_information_ratio (a corridor: no information along it).
//   (GN5) match: the correlation of submap and live image at the solution (localization_problem.hpp
//         R5) below min_correlation: converged, but to a place that does not look like the submap.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <cmath>
#include <limits>
#include <string>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/localization/live_image.hpp"
#include "drtr/localization/localization_problem.hpp"
#include "drtr/map/voxel_submap.hpp"

namespace drtr {

struct DirectLocalizerOptions {
  LocalizationProblemOptions problem;  ///< sigma_m 0.1, k_r 0.0005, max range 70 m, centre sample
  int max_iterations = 30;             ///< (GN2) the method: 15
  double step_tolerance = 1e-3;        ///< (GN2) |delta| [m, m, rad]
  int min_voxels = 100;                ///< fewer gated-in voxels: kTooFewVoxels
  double min_information_ratio = 1e-3; ///< (GN4)
  double min_correlation = 0.3;        ///< (GN5) a poorer match at the solution: kPoorMatch
  double regate_distance_m = 0.25;     ///< [m] (GN2b)
  void validate() const {
    problem.validate();
    ensure(max_iterations >= 1 && std::isfinite(step_tolerance) && step_tolerance > 0 && min_voxels >= 3 &&
               std::isfinite(min_information_ratio) && min_information_ratio >= 0 &&
               std::isfinite(min_correlation) && min_correlation <= 1 &&
               std::isfinite(regate_distance_m) && regate_distance_m >= 0,
           ErrorCode::kInvalidArgument,
           "localizer options: max_iterations >= 1, step_tolerance > 0, min_voxels >= 3, "
           "min_information_ratio >= 0, min_correlation <= 1, regate_distance_m >= 0");
  }
};

enum class LocalizerStatus {
  kConverged,         ///< (GN2) |delta| < tolerance
  kNoConvergence,     ///< max_iterations without meeting the tolerance
  kTooFewVoxels,      ///< fewer than min_voxels voxels passed the gating
  kIllConditioned,    ///< (GN4)
  kPoorMatch,         ///< (GN5) the submap does not match the live image at the solution
  kNumericalFailure,  ///< a non-finite or singular system
};

inline const char* to_string(LocalizerStatus s) {
  switch (s) {
    case LocalizerStatus::kConverged: return "converged";
    case LocalizerStatus::kNoConvergence: return "no convergence";
    case LocalizerStatus::kTooFewVoxels: return "too few voxels";
    case LocalizerStatus::kIllConditioned: return "ill-conditioned";
    case LocalizerStatus::kPoorMatch: return "poor match";
    case LocalizerStatus::kNumericalFailure: return "numerical failure";
  }
  return "unknown";
}

struct LocalizerSummary {
  LocalizerStatus status = LocalizerStatus::kNumericalFailure;
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
  LocalizationEvaluation last;  ///< the evaluation at the returned pose
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  ///< (GN3)
  double information_ratio = 0;                          ///< (GN4)
  bool converged() const { return status == LocalizerStatus::kConverged; }
};

class DirectLocalizer {
 public:
  DirectLocalizer() : DirectLocalizer(DirectLocalizerOptions{}) {}
  explicit DirectLocalizer(const DirectLocalizerOptions& options)
      : options_(options), problem_((options.validate(), options.problem)) {}
  const DirectLocalizerOptions& options() const { return options_; }

  /// The submap to localize against (see LocalizationProblem::set_submap).
  void set_submap(const VoxelSubmap& S) { problem_.set_submap(S); }
  const LocalizationProblem& problem() const { return problem_; }

  /// (GN1)-(GN5) from T_init = T_vertex_live, the gating (R3) decided at T_init; returns the pose
  /// (T_init when the solve fails numerically) and fills the summary.
  template <typename Scalar>
  SE2<double> localize(const LiveImage<Scalar>& M, const SE2<double>& T_init, LocalizerSummary& summary) {
    summary = LocalizerSummary{};
    ensure(problem_.voxels() > 0, ErrorCode::kInvalidArgument, "localizer: no submap set");
    problem_.set_gating(M, T_init);
    SE2<double> T = T_init, T_gated = T_init;
    LocalizationEvaluation ev = problem_.evaluate(M, T);
    summary.initial_cost = ev.cost;
    summary.status = LocalizerStatus::kNoConvergence;
    double damping = 1.0;
    Eigen::Vector3d previous_step = Eigen::Vector3d::Zero();
    bool regated = false;
    for (int it = 0; it < options_.max_iterations; ++it) {
      if (ev.used < options_.min_voxels) {
        summary.status = LocalizerStatus::kTooFewVoxels;
        break;
      }
      const Eigen::LDLT<Eigen::Matrix3d> ldlt(ev.H);
      const Eigen::Vector3d delta = ldlt.solve(-ev.g);  // (GN1)
      if (ldlt.info() != Eigen::Success || !delta.allFinite() || !(ldlt.vectorD().minCoeff() > 0)) {
        summary.status = LocalizerStatus::kNumericalFailure;
        break;
      }
      // (GN1b) a step that reverses the previous one is a cycle across a kink of the bilinear
      // interpolant: from then on steps are damped, by another half at every reversal
      if (it > 0 && delta.dot(previous_step) < 0) damping *= 0.5;
      const Eigen::Vector3d step = damping * delta;
      T = T * SE2<double>::exp(step);
      summary.iterations = it + 1;
      ev = problem_.evaluate(M, T);
      previous_step = step;
      if (step.norm() < options_.step_tolerance) {  // (GN2)
        // (GN2b) converged far from where the gating was decided: decide it again here, once,
        // and go on iterating
        if (!regated && (T_gated.inverse() * T).translation().norm() > options_.regate_distance_m) {
          regated = true;
          T_gated = T;
          problem_.set_gating(M, T);
          ev = problem_.evaluate(M, T);
          damping = 1.0;
          previous_step.setZero();
          continue;
        }
        summary.status = LocalizerStatus::kConverged;
        break;
      }
    }
    summary.last = ev;
    summary.final_cost = ev.cost;
    if (summary.status == LocalizerStatus::kConverged || summary.status == LocalizerStatus::kNoConvergence) {
      if (ev.used < options_.min_voxels) {
        summary.status = LocalizerStatus::kTooFewVoxels;
      } else {
        const Eigen::LDLT<Eigen::Matrix3d> ldlt(ev.H);
        if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0)) {
          summary.status = LocalizerStatus::kNumericalFailure;
        } else {
          summary.covariance = ldlt.solve(Eigen::Matrix3d::Identity());  // (GN3)
          summary.covariance = 0.5 * (summary.covariance + summary.covariance.transpose());
          const Eigen::Matrix2d info = summary.covariance.topLeftCorner<2, 2>().inverse();  // (GN4)
          const Eigen::Vector2d eig = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(info).eigenvalues();
          summary.information_ratio = eig(1) > 0 ? eig(0) / eig(1) : 0.0;
          if (summary.status == LocalizerStatus::kConverged &&
              !(summary.information_ratio >= options_.min_information_ratio))
            summary.status = LocalizerStatus::kIllConditioned;
          else if (summary.status == LocalizerStatus::kConverged && !(ev.correlation >= options_.min_correlation))
            summary.status = LocalizerStatus::kPoorMatch;  // (GN5)
        }
      }
    }
    return summary.status == LocalizerStatus::kNumericalFailure ? T_init : T;
  }

 private:
  DirectLocalizerOptions options_;
  LocalizationProblem problem_;
};

}  // namespace drtr
