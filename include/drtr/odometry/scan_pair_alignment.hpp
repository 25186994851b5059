// drtr/odometry/scan_pair_alignment.hpp: the fine alignment of two preprocessed scans with the
// motion inside both modelled exactly: what DRO needs when it has no trustworthy previous motion
// to predict from (the first pair of a drive already moving, a restart, a time gap, a failed
// frame), and what checks its heading against an older scan (the gyro bias while moving).
// motion_search.hpp gives the starting point; this refines it to the precision of the direct solve.
//
// Time t runs from the first azimuth of scan a; scan b starts at dt. The radar's pose at t in
// a's start frame is Pi(t) = (theta(t), p(t)), its body velocity u(t). Pixel (n, m) of b, at time
// tau_n into b, measured range r_m and beam direction d_n, lies at
//   (PA1) x_b = (r_m - c_n d_n^T u(dt + tau_n)) d_n   in the radar frame at dt + tau_n
// (c_n = s_n beta: the range-Doppler shift of its chirp; 0 without), and at q = Pi(dt + tau_n) x_b
// in a's start frame. Scan a saw that point at the azimuth whose time tau' satisfies
//   (PA2) bearing(Pi(tau')^-1 q) = alpha_a(tau')
// (fixed-point iteration from tau' = tau_n: the radar moves little while its beam sweeps over a
// point), at
//   (PA3) q' = Pi(tau')^-1 q = R(theta(tau'))^T (R(theta(dt + tau_n)) x_b + p(dt + tau_n) - p(tau'))
// in the radar frame of that azimuth, where a's preprocessed image is sampled bilinearly in
// (azimuth row, range bin), each row with its own Doppler shift (measured range |q'| +
// c_k d_k^T u(tau')): I_a(q'). The state z minimises, by Gauss-Newton with Levenberg-Marquardt
// damping,
//   (PA4) E(z) = sum_p (I_a(q'_p(z)) - I_b,p)^2
// over b's non-zero pixels (thinned to max_pixels), first against a copy of a pooled by pool_bins
// along range and blurred (a wider basin), then against a itself. tau' is found at the start of
// each stage and held within it (it moves a point by v dtau': millimetres); the sharp stage is
// repeated while it moves the state.
//
// Why an acceleration: the points seen at rotation phase tau in both scans measure the motion
// over [tau, tau + dt], so a constant velocity fits the mean velocity over [T/2, T/2 + dt] while
// the pose between the scan starts is the mean over [0, dt]: braking at 1.4 m/s^2 (the real
// Oxford pair) moves that by a T dt / 2 = 4.4 cm. How the motion varies with the phase gives the
// acceleration.
// The models (no side slip is assumed nowhere: v_y is free):
//   kRadarOnly     z = (v_x, v_y, w, a): body velocity (v_x + a t, v_y), yaw rate w, theta = w t;
//   kWithGyro      z = (v_x, v_y, a): the same with theta(t) from the gyro (bias removed);
//   kRelativePose  z = P = (x, y, theta), b's start pose in a's start frame, the motion inside each
//                  scan given (ScanMotion: a DRO state): q = P Pi_b(tau_n) x_b, q' = Pi_a(tau')^-1 q,
//                  P perturbed on the right, P exp(delta).
// p(t) is integrated on a grid of kStep (trapezoid in velocity, midpoint heading); Jacobians of
// the velocity models are forward differences of whole trajectories (cheap: one table per state
// entry), those of kRelativePose analytic. `information` is J^T J of (PA4) at the end (unscaled:
// how well the state is constrained, not a covariance).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/odometry/gyro_preintegration.hpp"
#include "drtr/odometry/preprocessing.hpp"
#include "drtr/odometry/undistortion.hpp"

namespace drtr {

enum class PairMotionModel { kRadarOnly, kWithGyro, kRelativePose };

/// Number of state entries of a model.
inline int pair_state_size(PairMotionModel model) {
  return model == PairMotionModel::kRadarOnly ? 4 : 3;
}

/// A known motion inside one scan, as DRO solved it: without gyro theta = w tau and p = v tau with
/// v in the scan-start frame (G5), or the arc exp((v, w) tau) with v the body velocity (G6,
/// constant_twist); with gyro theta from the signal (bias removed) and p = A(tau) v, v the body
/// velocity (G4). Times tau [s] from the scan's first azimuth.
struct ScanMotion {
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  ///< [m/s]
  double yaw_rate = 0;                                 ///< [rad/s], without gyro
  const GyroSignal* gyro = nullptr;                    ///< set: the gyro model
  std::int64_t start_us = 0;                           ///< [us] the scan's first azimuth
  bool constant_twist = false;                         ///< without gyro: (G6), not (G5)
};

/// The radar's motion from t = 0 (scan a's first azimuth) on a grid: pose and body velocity.
class PairTrajectory {
 public:
  static constexpr double kStep = 5e-4;  ///< [s] grid spacing

  /// Pose Pi(t) in the frame at t = 0 (t clamped to the grid).
  SE2d pose(double t) const {
    double c, s;
    Eigen::Vector2d p;
    at(t, &c, &s, &p, nullptr);
    return SE2d(std::atan2(s, c), p);
  }
  /// [m/s] body velocity u(t).
  Eigen::Vector2d velocity(double t) const {
    double c, s;
    Eigen::Vector2d p, u;
    at(t, &c, &s, &p, &u);
    return u;
  }
  /// [rad] heading theta(t) (unwrapped).
  double heading(double t) const {
    const double x = clamp_index(t);
    const int k = static_cast<int>(x);
    return theta_[k] + (x - k) * (theta_[k + 1] - theta_[k]);
  }
  double horizon() const { return kStep * static_cast<double>(theta_.size() - 1); }

  // Filled by the aligner.
  void resize(int nodes) {
    theta_.resize(nodes);
    cos_.resize(nodes);
    sin_.resize(nodes);
    p_.resize(nodes);
    u_.resize(nodes);
  }
  int nodes() const { return static_cast<int>(theta_.size()); }
  void set(int k, double theta, const Eigen::Vector2d& p, const Eigen::Vector2d& u) {
    theta_[k] = theta;
    cos_[k] = std::cos(theta);
    sin_[k] = std::sin(theta);
    p_[k] = p;
    u_[k] = u;
  }
  /// cos, sin of theta(t), p(t) and (optionally) u(t), interpolated linearly.
  void at(double t, double* c, double* s, Eigen::Vector2d* p, Eigen::Vector2d* u) const {
    const double x = clamp_index(t);
    const int k = static_cast<int>(x);
    const double f = x - k;
    *c = cos_[k] + f * (cos_[k + 1] - cos_[k]);
    *s = sin_[k] + f * (sin_[k + 1] - sin_[k]);
    *p = p_[k] + f * (p_[k + 1] - p_[k]);
    if (u) *u = u_[k] + f * (u_[k + 1] - u_[k]);
  }

 private:
  double clamp_index(double t) const {
    return std::clamp(t / kStep, 0.0, static_cast<double>(theta_.size()) - 1.000001);
  }
  std::vector<double> theta_, cos_, sin_;
  std::vector<Eigen::Vector2d> p_, u_;
};

struct ScanPairAlignmentOptions {
  int max_pixels = 6000;           ///< b's pixels used, thinned evenly (every k-th)
  int pool_bins = 4;               ///< range pooling of the first stage (1: no first stage)
  int max_iterations = 8;          ///< Gauss-Newton steps per stage
  double step_tolerance = 2e-3;    ///< stop when |delta| (state units) is shorter
  int fixed_point_iterations = 3;  ///< of (PA2)
  double min_value = 0.0;          ///< b's pixels weaker than this (of 1) are not used

  void validate() const {
    ensure(max_pixels >= 50 && pool_bins >= 1 && max_iterations >= 1 && step_tolerance > 0 &&
               fixed_point_iterations >= 1,
           ErrorCode::kInvalidArgument,
           "scan pair alignment options: max_pixels >= 50, pool_bins >= 1, max_iterations >= 1, "
           "step_tolerance > 0, fixed_point_iterations >= 1");
  }
};

struct ScanPairAlignmentResult {
  bool ok = false;               ///< enough pixels matched and the solve stayed finite
  Eigen::Vector4d z = Eigen::Vector4d::Zero();  ///< the state (unused entries 0)
  double initial_cost = 0;       ///< E at the start, per matched pixel
  double cost = 0;               ///< E at the end, per matched pixel
  int pixels = 0;                ///< b's pixels used
  int matched = 0;               ///< of them, with a sample of a at the end
  int iterations = 0;            ///< evaluations of (PA4)
  Eigen::Matrix4d information = Eigen::Matrix4d::Zero();  ///< J^T J at the end
  PairTrajectory trajectory;     ///< the velocity models: Pi(t) and u(t) at z
};

template <typename Scalar>
class ScanPairAligner {
 public:
  using State = Eigen::Vector4d;

  explicit ScanPairAligner(const ScanPairAlignmentOptions& options = {}) : options_(options) {
    options_.validate();
  }

  /// Scan a: its preprocessed image, azimuth constants (directions, tau, Doppler c_n) and range
  /// law [m]. The objects must outlive the alignments.
  void set_reference(const PreprocessedScan<Scalar>& a,
                     const std::vector<AzimuthConstants<Scalar>>& azimuths_a,
                     double range_resolution, double range_offset) {
    ensure(static_cast<int>(azimuths_a.size()) == a.azimuths() && a.azimuths() >= 2,
           ErrorCode::kInconsistent, "scan pair alignment: scan a's azimuths do not match its image");
    a_ = &a;
    az_a_ = &azimuths_a;
    res_ = range_resolution;
    offset_ = range_offset;
    build_phase_table();
    build_pooled();
  }

  /// Aligns scan b, starting dt [s] after a, from z0 under `model`. kWithGyro: `gyro` (bias
  /// removed) covering [a_start_us, b's last azimuth]. kRelativePose: both scans' motions.
  ScanPairAlignmentResult align(const PreprocessedScan<Scalar>& b,
                                const std::vector<AzimuthConstants<Scalar>>& azimuths_b, double dt,
                                PairMotionModel model, const State& z0,
                                const GyroSignal* gyro = nullptr, std::int64_t a_start_us = 0,
                                const ScanMotion* motion_a = nullptr,
                                const ScanMotion* motion_b = nullptr) {
    ensure(a_ != nullptr, ErrorCode::kInvalidArgument, "scan pair alignment: no reference scan");
    ensure(static_cast<int>(azimuths_b.size()) == b.azimuths() && b.azimuths() >= 1,
           ErrorCode::kInconsistent, "scan pair alignment: scan b's azimuths do not match its image");
    ensure(std::isfinite(dt) && dt > 0 && z0.allFinite(), ErrorCode::kInvalidArgument,
           "scan pair alignment: dt must be positive and the start state finite");
    ensure(model != PairMotionModel::kWithGyro || gyro != nullptr, ErrorCode::kInvalidArgument,
           "scan pair alignment: the gyro model needs the gyro signal");
    ensure(model != PairMotionModel::kRelativePose || (motion_a && motion_b),
           ErrorCode::kInvalidArgument,
           "scan pair alignment: the relative-pose model needs both scans' motions");
    model_ = model;
    dt_ = dt;
    dim_ = pair_state_size(model);
    select_pixels(b, azimuths_b);
    const double horizon = dt + static_cast<double>(azimuths_b.back().tau) + 0.01;
    nodes_ = static_cast<int>(std::ceil(horizon / PairTrajectory::kStep)) + 2;
    if (model == PairMotionModel::kWithGyro) tabulate_gyro(*gyro, a_start_us);
    if (model == PairMotionModel::kRelativePose) {
      tabulate(*motion_a, motion_a_);
      tabulate(*motion_b, motion_b_);
    }
    ScanPairAlignmentResult result;
    result.pixels = static_cast<int>(selected_.size());
    State z = z0;
    z.tail(4 - dim_).setZero();
    // Stages: pooled (when pool_bins > 1), then sharp, the sharp one again while it moves z.
    bool pooled = options_.pool_bins > 1;
    for (int sharp_passes = 0; sharp_passes < 3;) {
      match_times(z);
      Evaluation e = evaluate(z, pooled);
      if (result.iterations == 0) result.initial_cost = e.per_pixel();
      ++result.iterations;
      const State z_stage = z;
      double lambda = 1e-4;
      for (int it = 0; it < options_.max_iterations && e.usable(); ++it) {
        Eigen::Matrix4d A = e.H;
        Eigen::Vector4d g = e.g;
        for (int i = dim_; i < 4; ++i) {
          A.row(i).setZero();
          A.col(i).setZero();
          A(i, i) = 1;
          g[i] = 0;
        }
        bool accepted = false;
        State delta = State::Zero();
        for (int attempt = 0; attempt < 6 && !accepted; ++attempt) {
          Eigen::Matrix4d D = A;
          D.diagonal() += lambda * A.diagonal().cwiseMax(1e-9);
          delta = -D.ldlt().solve(g);
          delta.tail(4 - dim_).setZero();
          if (!delta.allFinite()) break;
          const State z_try = step(z, delta);
          const Evaluation t = evaluate(z_try, pooled);
          ++result.iterations;
          // Per matched pixel: the set of pixels that see a may change with the state.
          if (t.usable() && t.per_pixel() <= e.per_pixel()) {
            z = z_try;
            e = t;
            lambda = std::max(1e-6, lambda * 0.3);
            accepted = true;
          } else {
            lambda *= 10;
          }
        }
        if (!accepted || delta.norm() < options_.step_tolerance) break;
      }
      result.cost = e.per_pixel();
      result.matched = e.matched;
      result.information = e.H;
      result.ok = e.usable() && z.allFinite();
      if (!result.ok) break;
      if (pooled) {
        pooled = false;
        continue;
      }
      ++sharp_passes;
      if ((z - z_stage).norm() < 10 * options_.step_tolerance) break;
    }
    result.z = z;
    if (model != PairMotionModel::kRelativePose) build_trajectory(z, result.trajectory);
    return result;
  }

 private:
  struct Selected {
    Eigen::Vector2d direction;  // d_n
    double doppler;             // [s] c_n
    double tau;                 // [s] tau_n into scan b
    double range;               // [m] measured r_m
    double value;               // I_b
  };
  struct Evaluation {
    double cost = 0;
    int matched = 0;
    Eigen::Matrix4d H = Eigen::Matrix4d::Zero();
    Eigen::Vector4d g = Eigen::Vector4d::Zero();
    bool usable() const { return matched >= 30 && std::isfinite(cost); }
    double per_pixel() const { return matched ? cost / matched : 0.0; }
  };

  // --- scan a: the azimuth of a bearing, and the pooled copy -----------------------------------

  // Fractional row of scan a at a bearing: rows in rotation order from row 0's angle, one table
  // entry per 2 pi / kPhaseBins of phase, linear in between.
  void build_phase_table() {
    const auto& az = *az_a_;
    const int n = static_cast<int>(az.size());
    const auto angle = [&](int k) {
      return std::atan2(static_cast<double>(az[k].direction.y()), static_cast<double>(az[k].direction.x()));
    };
    alpha0_ = angle(0);
    std::vector<double> phase(n, 0.0);
    for (int k = 1; k < n; ++k) {
      double ph = angle(k) - alpha0_;
      while (ph < phase[k - 1] - 1e-9) ph += 2 * M_PI;  // one revolution, increasing
      phase[k] = ph;
    }
    row_period_ = (static_cast<double>(az[n - 1].tau) - static_cast<double>(az[0].tau)) / (n - 1);
    rows_per_rad_ = (n - 1) / std::max(1e-9, phase[n - 1]);
    phase_table_.resize(kPhaseBins + 1);
    int k = 0;
    for (int i = 0; i <= kPhaseBins; ++i) {
      const double ph = 2 * M_PI * i / kPhaseBins;
      while (k + 1 < n && phase[k + 1] <= ph) ++k;
      if (k + 1 < n) {
        phase_table_[i] = k + (ph - phase[k]) / std::max(1e-12, phase[k + 1] - phase[k]);
      } else {
        // Past the last row: towards row n (the next revolution's row 0) at 2 pi.
        const double span = 2 * M_PI - phase[n - 1];
        phase_table_[i] = (n - 1) + (span > 1e-12 ? (ph - phase[n - 1]) / span : 0.0);
      }
    }
  }

  // Fractional row u of bearing alpha [rad].
  double row_of(double alpha) const {
    double ph = alpha - alpha0_;
    ph -= 2 * M_PI * std::floor(ph / (2 * M_PI));
    const double x = ph / (2 * M_PI) * kPhaseBins;
    const int i = std::min(kPhaseBins - 1, static_cast<int>(x));
    return phase_table_[i] + (x - i) * (phase_table_[i + 1] - phase_table_[i]);
  }
  // [s] time into scan a of fractional row u.
  double time_of_row(double u) const {
    const auto& az = *az_a_;
    const int n = static_cast<int>(az.size());
    const int k = std::clamp(static_cast<int>(u), 0, n - 2);
    return static_cast<double>(az[k].tau) +
           (u - k) * (static_cast<double>(az[k + 1].tau) - static_cast<double>(az[k].tau));
  }

  // The first stage's image: bins pooled by pool_bins (maximum), then blurred by [1 2 1] / 4.
  void build_pooled() {
    const int f = options_.pool_bins;
    if (f <= 1) return;
    const int rows = a_->azimuths();
    const int cols = (a_->bins() + f - 1) / f;
    ImageX<Scalar> max_pooled = ImageX<Scalar>::Zero(rows, cols);
    for (const auto& p : a_->pixels) {
      Scalar& c = max_pooled(p.row, p.bin / f);
      c = std::max(c, p.value);
    }
    pooled_.setZero(rows, cols);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c)
        pooled_(r, c) = Scalar(0.5) * max_pooled(r, c) +
                        Scalar(0.25) * ((c > 0 ? max_pooled(r, c - 1) : Scalar(0)) +
                                        (c + 1 < cols ? max_pooled(r, c + 1) : Scalar(0)));
  }

  // --- scan b --------------------------------------------------------------------------------

  void select_pixels(const PreprocessedScan<Scalar>& b, const std::vector<AzimuthConstants<Scalar>>& az) {
    selected_.clear();
    std::size_t total = 0;
    for (const auto& p : b.pixels) total += static_cast<double>(p.value) >= options_.min_value;
    const std::size_t stride =
        std::max<std::size_t>(1, (total + options_.max_pixels - 1) / static_cast<std::size_t>(options_.max_pixels));
    std::size_t count = 0;
    for (const auto& p : b.pixels) {
      if (static_cast<double>(p.value) < options_.min_value || count++ % stride != 0) continue;
      const auto& a = az[static_cast<std::size_t>(p.row)];
      selected_.push_back(Selected{a.direction.template cast<double>(), static_cast<double>(a.doppler),
                                   static_cast<double>(a.tau), (p.bin + 0.5) * res_ + offset_,
                                   static_cast<double>(p.value)});
    }
  }

  // --- trajectories --------------------------------------------------------------------------

  void tabulate_gyro(const GyroSignal& gyro, std::int64_t a_start_us) {
    ensure(gyro.begin_us() <= a_start_us, ErrorCode::kInvalidArgument,
           "scan pair alignment: the gyro signal starts after scan a");
    gyro_theta_.resize(nodes_);
    const double theta0 = gyro.angle(a_start_us);
    for (int k = 0; k < nodes_; ++k)
      gyro_theta_[k] = gyro.angle(a_start_us + static_cast<std::int64_t>(
                                                   std::llround(k * PairTrajectory::kStep * 1e6))) - theta0;
  }

  // Pi(t) and u(t) of a velocity-model state: u = (v_x + a t, v_y), theta = w t or the gyro's,
  // p by the trapezoid rule on the velocity rotated by the mid-interval heading.
  void build_trajectory(const State& z, PairTrajectory& out) const {
    out.resize(nodes_);
    const bool gyro = model_ == PairMotionModel::kWithGyro;
    const double a = gyro ? z[2] : z[3];
    const double h = PairTrajectory::kStep;
    Eigen::Vector2d p = Eigen::Vector2d::Zero();
    double theta_prev = 0;
    Eigen::Vector2d u_prev(z[0], z[1]);
    out.set(0, 0.0, p, u_prev);
    for (int k = 1; k < nodes_; ++k) {
      const double t = k * h;
      const double theta = gyro ? gyro_theta_[k] : z[2] * t;
      const Eigen::Vector2d u(z[0] + a * t, z[1]);
      const double mid = 0.5 * (theta + theta_prev);
      const Eigen::Vector2d um = 0.5 * (u + u_prev);
      p += h * Eigen::Vector2d(std::cos(mid) * um.x() - std::sin(mid) * um.y(),
                               std::sin(mid) * um.x() + std::cos(mid) * um.y());
      out.set(k, theta, p, u);
      theta_prev = theta;
      u_prev = u;
    }
  }

  // A known scan motion on the grid: without gyro in closed form; with gyro the rotation integral
  // accumulated step by step (each step's integral rotated into the scan-start frame), so the
  // table costs one short integral per node.
  static void tabulate(const ScanMotion& m, PairTrajectory& table) {
    const int n = static_cast<int>(std::ceil(0.5 / PairTrajectory::kStep)) + 2;  // a scan and a margin
    table.resize(n);
    if (!m.gyro) {
      for (int k = 0; k < n; ++k) {
        const double tau = k * PairTrajectory::kStep;
        const double theta = m.yaw_rate * tau, c = std::cos(theta), s = std::sin(theta);
        const Eigen::Vector2d& v = m.velocity;
        if (m.constant_twist)
          table.set(k, theta, SE2d::exp(Eigen::Vector3d(v.x(), v.y(), m.yaw_rate) * tau).translation(), v);
        else
          table.set(k, theta, v * tau, Eigen::Vector2d(c * v.x() + s * v.y(), -s * v.x() + c * v.y()));
      }
      return;
    }
    const GyroSignal& g = *m.gyro;
    const std::int64_t s0 = std::clamp(m.start_us, g.begin_us(), g.end_us());
    const double theta0 = g.angle(s0);
    Eigen::Matrix2d A = Eigen::Matrix2d::Zero();  // int_0^tau R(theta(s) - theta0) ds
    std::int64_t previous = s0;
    for (int k = 0; k < n; ++k) {
      const std::int64_t t = std::clamp(
          m.start_us + static_cast<std::int64_t>(std::llround(k * PairTrajectory::kStep * 1e6)), s0, g.end_us());
      if (t > previous) {
        const double a = g.angle(previous) - theta0, c = std::cos(a), sn = std::sin(a);
        Eigen::Matrix2d R;
        R << c, -sn, sn, c;
        A += R * g.rotation_integral(previous, t);
        previous = t;
      }
      table.set(k, g.angle(t) - theta0, A * m.velocity, m.velocity);
    }
  }

  // The state after a step: additive, except the relative pose (P exp(delta)).
  State step(const State& z, const State& delta) const {
    if (model_ != PairMotionModel::kRelativePose) return z + delta;
    const SE2d P = SE2d::from_xytheta(z[0], z[1], z[2]) * SE2d::exp(delta.head<3>());
    return State(P.x(), P.y(), P.angle(), 0.0);
  }

  // --- (PA1)-(PA4) -----------------------------------------------------------------------------

  // q' of (PA3) for pixel s and matched time tau_a on trajectory `tr`; u_a = u(tau_a).
  void project(const PairTrajectory& tr, const Selected& s, double tau_a, Eigen::Vector2d* q,
               Eigen::Vector2d* ua) const {
    double cb, sb, ca, sa;
    Eigen::Vector2d pb, ub, pa;
    tr.at(dt_ + s.tau, &cb, &sb, &pb, &ub);
    tr.at(tau_a, &ca, &sa, &pa, ua);
    const Eigen::Vector2d x = (s.range - s.doppler * s.direction.dot(ub)) * s.direction;  // (PA1)
    const Eigen::Vector2d w(cb * x.x() - sb * x.y() + pb.x() - pa.x(),
                            sb * x.x() + cb * x.y() + pb.y() - pa.y());
    *q = Eigen::Vector2d(ca * w.x() + sa * w.y(), -sa * w.x() + ca * w.y());
  }

  // kRelativePose: q' and dq'/dP (right perturbation); u_a = a's body velocity at tau_a.
  void project_relative(const Selected& s, double tau_a, const State& z, Eigen::Vector2d* q,
                        Eigen::Matrix<double, 2, 3>* J, Eigen::Vector2d* ua) const {
    double cb, sb, ca, sa;
    Eigen::Vector2d pb, ub, pa;
    motion_b_.at(s.tau, &cb, &sb, &pb, &ub);
    motion_a_.at(tau_a, &ca, &sa, &pa, ua);
    const Eigen::Vector2d x = (s.range - s.doppler * s.direction.dot(ub)) * s.direction;
    const Eigen::Vector2d y(cb * x.x() - sb * x.y() + pb.x(), sb * x.x() + cb * x.y() + pb.y());
    const double cz = std::cos(z[2]), sz = std::sin(z[2]);
    const Eigen::Vector2d qa(cz * y.x() - sz * y.y() + z[0], sz * y.x() + cz * y.y() + z[1]);
    Eigen::Matrix2d Rat_Rp;  // R(theta_a)^T R(P)
    const double c = ca * cz + sa * sz, sn = ca * sz - sa * cz;
    Rat_Rp << c, -sn, sn, c;
    const Eigen::Vector2d w = qa - pa;
    *q = Eigen::Vector2d(ca * w.x() + sa * w.y(), -sa * w.x() + ca * w.y());
    if (J) {
      J->leftCols<2>() = Rat_Rp;
      J->col(2) = Rat_Rp * Eigen::Vector2d(-y.y(), y.x());
    }
  }

  // (PA2): tau' of pixel s, by fixed-point iteration; false when it does not settle (the seam).
  bool matched_time(const Selected& s, const State& z, double* tau_a) const {
    double tau = s.tau;
    Eigen::Vector2d q, ua;
    double previous = tau;
    for (int i = 0; i < options_.fixed_point_iterations; ++i) {
      if (model_ == PairMotionModel::kRelativePose)
        project_relative(s, tau, z, &q, nullptr, &ua);
      else
        project(trajectory_, s, tau, &q, &ua);
      const double u = row_of(std::atan2(q.y(), q.x()));
      if (u > static_cast<double>(az_a_->size() - 1)) return false;  // past the last row
      previous = tau;
      tau = time_of_row(u);
    }
    *tau_a = tau;
    return std::abs(tau - previous) < 4 * row_period_;  // settled within four azimuths
  }

  void match_times(const State& z) {
    if (model_ != PairMotionModel::kRelativePose) build_trajectory(z, trajectory_);
    tau_a_.resize(selected_.size());
    for (std::size_t i = 0; i < selected_.size(); ++i)
      if (!matched_time(selected_[i], z, &tau_a_[i])) tau_a_[i] = std::numeric_limits<double>::quiet_NaN();
  }

  // I_a at q' (radar frame of the matched azimuth) with each row's Doppler shift (measured range
  // r + c_k d_k^T u_a), with its derivatives in q' and in u_a.
  bool sample_a(const Eigen::Vector2d& q, const Eigen::Vector2d& ua, bool pooled, double* value,
                Eigen::Vector2d* dq, Eigen::Vector2d* du) const {
    const double r = q.norm();
    if (r < 1e-6) return false;
    const double u = row_of(std::atan2(q.y(), q.x()));
    const int n = static_cast<int>(az_a_->size());
    const int k0 = static_cast<int>(std::floor(u));
    if (k0 < 0 || k0 + 1 > n - 1) return false;
    const double f = u - k0;
    const double bin_size = pooled ? res_ * options_.pool_bins : res_;
    const auto& img = pooled ? pooled_ : a_->image;
    double val[2], slope[2];
    Eigen::Vector2d d[2];
    for (int j = 0; j < 2; ++j) {
      const auto& az = (*az_a_)[static_cast<std::size_t>(k0 + j)];
      d[j] = az.direction.template cast<double>();
      const double measured = r + static_cast<double>(az.doppler) * d[j].dot(ua);
      // Fractional bin: centres at (m + 0.5) bin_size + offset.
      const double m = (measured - offset_) / bin_size - 0.5;
      const int m0 = static_cast<int>(std::floor(m));
      if (m0 < 0 || m0 + 1 >= img.cols()) return false;
      const double g = m - m0;
      const double a0 = static_cast<double>(img(k0 + j, m0)), a1 = static_cast<double>(img(k0 + j, m0 + 1));
      val[j] = a0 + g * (a1 - a0);
      slope[j] = (a1 - a0) / bin_size;  // per metre of measured range
    }
    *value = (1 - f) * val[0] + f * val[1];
    const double dv_dr = (1 - f) * slope[0] + f * slope[1];
    const Eigen::Vector2d dalpha(-q.y() / (r * r), q.x() / (r * r));
    *dq = (val[1] - val[0]) * rows_per_rad_ * dalpha + dv_dr / r * q;
    *du = (1 - f) * slope[0] * static_cast<double>((*az_a_)[k0].doppler) * d[0] +
          f * slope[1] * static_cast<double>((*az_a_)[k0 + 1].doppler) * d[1];
    return true;
  }

  Evaluation evaluate(const State& z, bool pooled) {
    Evaluation e;
    const bool relative = model_ == PairMotionModel::kRelativePose;
    // The velocity models' Jacobian: forward differences of whole trajectories.
    static constexpr double kH[4] = {1e-3, 1e-3, 1e-4, 1e-3};
    if (!relative) {
      build_trajectory(z, trajectory_);
      for (int i = 0; i < dim_; ++i) {
        State zi = z;
        const double h = model_ == PairMotionModel::kWithGyro && i == 2 ? kH[3] : kH[i];
        zi[i] += h;
        build_trajectory(zi, perturbed_[i]);
      }
    }
    Eigen::Vector2d q, ua, dq, du, qi, uai;
    Eigen::Matrix<double, 2, 3> Jp = Eigen::Matrix<double, 2, 3>::Zero();
    for (std::size_t i = 0; i < selected_.size(); ++i) {
      const Selected& s = selected_[i];
      const double tau_a = tau_a_[i];
      if (std::isnan(tau_a)) continue;
      if (relative)
        project_relative(s, tau_a, z, &q, &Jp, &ua);
      else
        project(trajectory_, s, tau_a, &q, &ua);
      double value;
      if (!sample_a(q, ua, pooled, &value, &dq, &du)) continue;
      const double res = value - s.value;  // (PA4)
      e.cost += res * res;
      ++e.matched;
      Eigen::Vector4d J = Eigen::Vector4d::Zero();
      if (relative) {
        J.head<3>() = Jp.transpose() * dq;
      } else {
        for (int k = 0; k < dim_; ++k) {
          const double h = model_ == PairMotionModel::kWithGyro && k == 2 ? kH[3] : kH[k];
          project(perturbed_[k], s, tau_a, &qi, &uai);
          J[k] = (dq.dot(qi - q) + du.dot(uai - ua)) / h;
        }
      }
      e.H += J * J.transpose();
      e.g += J * res;
    }
    return e;
  }

  static constexpr int kPhaseBins = 4096;
  ScanPairAlignmentOptions options_;
  const PreprocessedScan<Scalar>* a_ = nullptr;
  const std::vector<AzimuthConstants<Scalar>>* az_a_ = nullptr;
  double res_ = 0, offset_ = 0;
  double alpha0_ = 0, row_period_ = 0, rows_per_rad_ = 0;
  std::vector<double> phase_table_;
  ImageX<Scalar> pooled_;
  std::vector<Selected> selected_;
  std::vector<double> tau_a_;  // (PA2) of each selected pixel; NaN: no match
  PairMotionModel model_ = PairMotionModel::kRadarOnly;
  double dt_ = 0;
  int dim_ = 4;
  int nodes_ = 0;
  std::vector<double> gyro_theta_;
  PairTrajectory trajectory_, perturbed_[4], motion_a_, motion_b_;
};

}  // namespace drtr
