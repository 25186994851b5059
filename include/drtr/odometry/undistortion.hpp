// drtr/odometry/undistortion.hpp: DRO's undistortion operator h (ALGORITHMS.md section 2), which
// maps pixel (n, m) of a live scan into the scan-start frame for a motion state, with its analytic
// Jacobians.
//
//   (U1) h(v, theta_n, alpha_n, r_m) = R(theta_n) ((r_m - s_n beta d_n^T v_n) d_n) + p_n,
//        d_n = (cos alpha_n, sin alpha_n)
// A return at true range r is measured at r + s_n beta d_n^T v_n (the range-Doppler coupling of a
// chirp with sign s_n = +1 up, -1 down; beta [s] of sensor_traits.hpp's DopplerConstants, v_n the
// radar velocity [m/s] in the azimuth's own frame), so (U1) first removes that shift and then moves
// the point by the azimuth's pose (R(theta_n), p_n) relative to the scan start (time t_1).
// With e_n = R(theta_n) d_n (the beam direction in the scan-start frame), e_n^perp =
// (-e_n,y, e_n,x) = d e_n / d theta_n and c_n = s_n beta, (U1) is affine in r_m:
//   (U2) h = r_m e_n + o_n.
// With gyro (theta_n, A_n from gyro_preintegration.hpp; p_n = A_n v, v_n = v, v a body velocity
// constant in the rotating radar frame):
//   (U3) o_n = A_n v - c_n (d_n^T v) e_n,             dh/dv = A_n - c_n e_n d_n^T.
// Without gyro, the reference chord (theta_n = w tau_n, p_n = tau_n v, v_n = R(theta_n)^T v, v
// constant in the scan-start frame; then d_n^T v_n = e_n^T v):
//   (U4) o_n = tau_n v - c_n (e_n^T v) e_n,           dh/dv = tau_n I - c_n e_n e_n^T,
//   (U5) dh/dw = tau_n (r_m e_n^perp - c_n ((e_n^perp)^T v e_n + (e_n^T v) e_n^perp))
//              = r_m g_n + f_n,   g_n = tau_n e_n^perp,   f_n = -c_n tau_n (...).
// Without gyro, the constant twist (free; theta_n = w tau_n, v a body velocity constant in the
// rotating radar frame as with gyro, so the radar moves on the arc of se2.hpp's exp):
//   (U6) p_n = A_n v,  A_n = tau_n V(w tau_n),  V(theta) = [a -b; b a],  a = sin(theta) / theta,
//        b = (1 - cos(theta)) / theta;  v_n = v;  o_n and dh/dv as (U3);
//   (U7) dh/dw = r_m g_n + f_n,  g_n = tau_n e_n^perp,
//        f_n = tau_n^2 V'(w tau_n) v - c_n tau_n (d_n^T v) e_n^perp,  V' = [a' -b'; b' a'].
// The chord is the reference's: over a scan turning by w T it leaves the arc by the sagitta
// v w T^2 / 8, 7 cm at 22 m/s, 0.4 rad/s and T = 0.25 s, which the solve cannot fit.
// dh/dv is the same for every bin of a row, and dh/dw is affine in r_m: an objective's gradient
// can sum its per-pixel image gradients per row and multiply by the row's Jacobian once.
//
// Cost. Undistortion::set_state evaluates e_n, o_n and the Jacobian coefficients once per azimuth
// (one sine and cosine per azimuth without gyro, none with it) into preallocated rows; then one
// pixel is h = r e_n + o_n (two multiply-adds), dh/dw two more. Nothing allocates after
// construction. The literal (U1) functions undistort_point_* are the slow reference the tests
// hold the fast path to.
//
// Frames (section 0): radar x forward, y right, z down; azimuth clockwise from +x toward +y;
// R(theta) is the SE2 rotation of angle theta about z down (positive turning right); the
// scan-start frame is the radar frame at t_1.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "drtr/core/error.hpp"
#include "drtr/core/scan_image.hpp"
#include "drtr/core/se2.hpp"
#include "drtr/core/sensor_traits.hpp"
#include "drtr/odometry/gyro_preintegration.hpp"

namespace drtr {

/// The intra-scan motion models: section 2's two and the constant twist.
enum class MotionModel {
  kWithGyro,        ///< theta_n from the gyro, v constant in the rotating radar frame, (U3)
  kWithoutGyro,     ///< theta_n = w tau_n, v constant in the scan-start frame, (U4), (U5)
  kConstantTwist,   ///< theta_n = w tau_n, v constant in the rotating radar frame, (U6), (U7)
};

/// true for the models whose state holds the yaw rate w.
inline bool has_yaw_rate_state(MotionModel model) { return model != MotionModel::kWithGyro; }

/// How a scan's chirp flags become the signs s_n of (U1), and the Doppler constant beta.
struct DopplerOptions {
  /// [s] beta of (U1); unset: DopplerConstants::beta(scan.sensor.doppler_kappa) (about 0.0505 s
  /// for the Boreas-RT RAS6). 0 switches the Doppler correction off.
  std::optional<double> beta;
  /// s_n on up-chirp azimuths (up_chirp == 1) of alternating-chirp sensors; down-chirp ones get
  /// the opposite sign. +1 (default) is the Boreas devkit's mapping (255 = up, s = +1); -1 is the
  /// mapping of the public DRO code (+ on rows flagged 0). Must be +1 or -1.
  double up_chirp_sign = 1.0;
  /// s_n of every azimuth of a sensor without alternating chirps. +1 or -1; default +1 (validate
  /// on data).
  double constant_chirp_sign = 1.0;
};

/// s_n of an azimuth with chirp flag up_chirp on `sensor`.
inline double chirp_sign(const SensorParameters& sensor, bool up_chirp,
                         const DopplerOptions& options = {}) {
  if (!sensor.alternating_chirp) return options.constant_chirp_sign;
  return up_chirp ? options.up_chirp_sign : -options.up_chirp_sign;
}

/// What (U1) needs of azimuth n that does not depend on the state.
template <typename Scalar>
struct AzimuthConstants {
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  Vector2 direction = Vector2(Scalar(1), Scalar(0));  ///< d_n = (cos alpha_n, sin alpha_n)
  Scalar doppler = 0;  ///< [s] c_n = s_n beta
  Scalar tau = 0;      ///< [s] tau_n = t_n - t_1

  /// From the azimuth alpha [rad], tau [s] and c_n = s_n beta [s].
  static AzimuthConstants make(double alpha, double tau_s, double doppler_s) {
    AzimuthConstants a;
    a.direction =
        Vector2(static_cast<Scalar>(std::cos(alpha)), static_cast<Scalar>(std::sin(alpha)));
    a.doppler = static_cast<Scalar>(doppler_s);
    a.tau = static_cast<Scalar>(tau_s);
    return a;
  }
};

/// AzimuthConstants of every azimuth of `scan`: d_n from scan.angle, tau_n from scan.time_us,
/// c_n = s_n beta from scan.up_chirp and `options`. Throws Error(kInconsistent) when the
/// per-azimuth arrays disagree in size or the times do not strictly increase, and
/// Error(kInvalidArgument) for a sign other than +-1 or a negative or non-finite beta.
template <typename Scalar, typename ImageScalar>
std::vector<AzimuthConstants<Scalar>> azimuth_constants(const ScanImage<ImageScalar>& scan,
                                                        const DopplerOptions& options = {}) {
  const double beta =
      options.beta ? *options.beta : DopplerConstants::beta(scan.sensor.doppler_kappa);
  ensure(std::isfinite(beta) && beta >= 0, ErrorCode::kInvalidArgument,
         "undistortion: beta must be finite and >= 0 [s]");
  ensure(std::abs(options.up_chirp_sign) == 1.0 && std::abs(options.constant_chirp_sign) == 1.0,
         ErrorCode::kInvalidArgument, "undistortion: chirp signs must be +1 or -1");
  const std::size_t n_az = scan.time_us.size();
  ensure(n_az > 0 && scan.angle.size() == n_az && scan.up_chirp.size() == n_az,
         ErrorCode::kInconsistent,
         "undistortion: the scan's times, angles and chirp flags must have one entry per azimuth");
  std::vector<AzimuthConstants<Scalar>> out(n_az);
  for (std::size_t n = 0; n < n_az; ++n) {
    if (n > 0 && scan.time_us[n] <= scan.time_us[n - 1])
      throw Error(ErrorCode::kInconsistent,
                  "undistortion: azimuth times do not increase at azimuth " + std::to_string(n));
    const double s = chirp_sign(scan.sensor, scan.up_chirp[n] != 0, options);
    out[n] = AzimuthConstants<Scalar>::make(
        static_cast<double>(scan.angle[n]),
        static_cast<double>(scan.time_us[n] - scan.time_us[0]) * 1e-6, s * beta);
  }
  return out;
}

/// Everything of (U2)-(U5) for one azimuth at one state; see the header comment.
template <typename Scalar>
struct UndistortionRow {
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;
  Vector2 direction = Vector2::Zero();     ///< e_n = R(theta_n) d_n [-]
  Vector2 offset = Vector2::Zero();        ///< [m] o_n, (U3) or (U4)
  Matrix2 dh_dv = Matrix2::Zero();         ///< [s] dh/dv, (U3) or (U4), for every bin
  Vector2 dh_dw_slope = Vector2::Zero();   ///< [s] g_n of (U5); zero with gyro
  Vector2 dh_dw_offset = Vector2::Zero();  ///< [m s] f_n of (U5); zero with gyro
  Vector2 rotation = Vector2(Scalar(1), Scalar(0));  ///< (cos theta_n, sin theta_n)
  Vector2 position = Vector2::Zero();      ///< [m] p_n
  Vector2 velocity = Vector2::Zero();      ///< [m/s] v_n, the velocity the Doppler term uses

  /// [m] (U2): h of the bin at range r [m].
  Vector2 apply(Scalar r) const { return r * direction + offset; }
  /// [m s] (U5): dh/dw of the bin at range r [m] (zero with gyro).
  Vector2 dh_dw(Scalar r) const { return r * dh_dw_slope + dh_dw_offset; }
  /// T_start_n: the azimuth's pose in the scan-start frame.
  SE2<Scalar> pose() const { return SE2<Scalar>::from_unit_complex(rotation, position); }
};

/// The operator h of one scan: the state-independent per-azimuth constants, and rows evaluated
/// for the state last given to set_state().
template <typename Scalar>
class Undistortion {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;
  using Row = UndistortionRow<Scalar>;

  /// Without gyro: the state is (v, w); `model` kWithoutGyro (the reference chord) or
  /// kConstantTwist. Rows start at the state (0, 0).
  explicit Undistortion(std::vector<AzimuthConstants<Scalar>> azimuths,
                        MotionModel model = MotionModel::kWithoutGyro)
      : model_(model), azimuths_(std::move(azimuths)) {
    ensure(!azimuths_.empty(), ErrorCode::kInvalidArgument, "undistortion: a scan needs azimuths");
    ensure(has_yaw_rate_state(model), ErrorCode::kInvalidArgument,
           "undistortion: the gyro model needs the gyro preintegration");
    rows_.resize(azimuths_.size());
    set_state(Vector2::Zero(), Scalar(0));
  }

  /// With gyro: theta_n and A_n from `gyro`, one entry per azimuth (Error(kInconsistent)
  /// otherwise); the state is v. Rows start at v = 0.
  Undistortion(std::vector<AzimuthConstants<Scalar>> azimuths,
               const GyroPreintegration<Scalar>& gyro)
      : model_(MotionModel::kWithGyro), azimuths_(std::move(azimuths)) {
    ensure(!azimuths_.empty(), ErrorCode::kInvalidArgument, "undistortion: a scan needs azimuths");
    ensure(gyro.theta.size() == azimuths_.size() && gyro.A.size() == azimuths_.size(),
           ErrorCode::kInconsistent,
           "undistortion: the gyro preintegration has " + std::to_string(gyro.theta.size()) +
               " azimuths, the scan " + std::to_string(azimuths_.size()));
    gyro_.resize(azimuths_.size());
    for (std::size_t n = 0; n < azimuths_.size(); ++n) {
      using std::cos;
      using std::sin;
      GyroRow& g = gyro_[n];
      g.rotation = Vector2(cos(gyro.theta[n]), sin(gyro.theta[n]));
      g.direction = rotate(g.rotation, azimuths_[n].direction);
      g.A = gyro.A[n];
    }
    rows_.resize(azimuths_.size());
    set_state(Vector2::Zero(), Scalar(0));
  }

  MotionModel model() const { return model_; }
  int azimuths() const { return static_cast<int>(azimuths_.size()); }
  const std::vector<AzimuthConstants<Scalar>>& azimuth_constants() const { return azimuths_; }

  /// Evaluates every row for velocity v [m/s] and, without gyro, yaw rate w [rad/s] (w is not
  /// part of the state with gyro and is ignored there). O(N), no allocation.
  void set_state(const Vector2& v, Scalar w = Scalar(0)) {
    v_ = v;
    w_ = model_ == MotionModel::kWithGyro ? Scalar(0) : w;
    if (model_ == MotionModel::kWithGyro) {
      for (std::size_t n = 0; n < rows_.size(); ++n) {
        const AzimuthConstants<Scalar>& a = azimuths_[n];
        const GyroRow& g = gyro_[n];
        Row& row = rows_[n];
        row.direction = g.direction;
        row.rotation = g.rotation;
        row.position = g.A * v;
        row.velocity = v;
        // (U3)
        row.offset = row.position - (a.doppler * a.direction.dot(v)) * g.direction;
        row.dh_dv = g.A - (a.doppler * g.direction) * a.direction.transpose();
        row.dh_dw_slope.setZero();
        row.dh_dw_offset.setZero();
      }
      return;
    }
    if (model_ == MotionModel::kConstantTwist) {
      for (std::size_t n = 0; n < rows_.size(); ++n) {
        const AzimuthConstants<Scalar>& a = azimuths_[n];
        Row& row = rows_[n];
        // (U6) p_n = tau V v and A_n, dA_n/dw v from se2.hpp's exp of the twist tau (v, w) and
        // its right Jacobian Jr: d p / d(v, w) = R(theta) Jr.topRows<2>() tau
        typename SE2<Scalar>::Jacobian Jr;
        const SE2<Scalar> T = SE2<Scalar>::exp(
            typename SE2<Scalar>::Tangent(v[0] * a.tau, v[1] * a.tau, w * a.tau), &Jr);
        const Matrix2 A = T.rotation_matrix() * Jr.template topRows<2>().template leftCols<2>() * a.tau;
        const Vector2 dp_dw = T.rotation_matrix() * Jr.template topRows<2>().col(2) * a.tau;
        row.rotation = T.unit_complex();
        const Vector2 e = rotate(row.rotation, a.direction);
        const Vector2 e_perp(-e[1], e[0]);
        const Scalar d_v = a.direction.dot(v);  // = d_n^T v_n
        row.direction = e;
        row.position = T.translation();
        row.velocity = v;
        row.offset = row.position - (a.doppler * d_v) * e;  // (U3) with (U6)
        row.dh_dv = A - (a.doppler * e) * a.direction.transpose();
        row.dh_dw_slope = a.tau * e_perp;  // (U7)
        row.dh_dw_offset = dp_dw - (a.doppler * a.tau * d_v) * e_perp;
      }
      return;
    }
    for (std::size_t n = 0; n < rows_.size(); ++n) {
      using std::cos;
      using std::sin;
      const AzimuthConstants<Scalar>& a = azimuths_[n];
      Row& row = rows_[n];
      const Scalar theta = w * a.tau;
      row.rotation = Vector2(cos(theta), sin(theta));
      const Vector2 e = rotate(row.rotation, a.direction);
      const Vector2 e_perp(-e[1], e[0]);
      const Scalar e_v = e.dot(v);  // = d_n^T v_n
      row.direction = e;
      row.position = a.tau * v;
      row.velocity = rotate_inverse(row.rotation, v);
      // (U4)
      row.offset = row.position - (a.doppler * e_v) * e;
      row.dh_dv = a.tau * Matrix2::Identity() - (a.doppler * e) * e.transpose();
      // (U5)
      row.dh_dw_slope = a.tau * e_perp;
      row.dh_dw_offset = (-a.doppler * a.tau) * (e_perp.dot(v) * e + e_v * e_perp);
    }
  }

  /// [m/s] the velocity of the last set_state.
  const Vector2& velocity() const { return v_; }
  /// [rad/s] the yaw rate of the last set_state (0 with gyro).
  Scalar yaw_rate() const { return w_; }

  const Row& row(int n) const { return rows_[static_cast<std::size_t>(n)]; }
  const std::vector<Row>& rows() const { return rows_; }

  /// [m] h of pixel (n, r) (U2) at the current state, r [m] the bin's range. dh_dv [s] (U3)/(U4),
  /// dh_dw [m s] (U5; zero with gyro). Precondition: 0 <= n < azimuths().
  Vector2 operator()(int n, Scalar r, Matrix2* dh_dv = nullptr, Vector2* dh_dw = nullptr) const {
    const Row& row = rows_[static_cast<std::size_t>(n)];
    if (dh_dv) *dh_dv = row.dh_dv;
    if (dh_dw) *dh_dw = row.dh_dw(r);
    return row.apply(r);
  }

 private:
  struct GyroRow {
    Vector2 rotation;   // (cos theta_n, sin theta_n)
    Vector2 direction;  // e_n
    Matrix2 A;          // [s]
  };

  // R(theta) x and R(theta)^T x with z = (cos theta, sin theta).
  static Vector2 rotate(const Vector2& z, const Vector2& x) {
    return Vector2(z[0] * x[0] - z[1] * x[1], z[1] * x[0] + z[0] * x[1]);
  }
  static Vector2 rotate_inverse(const Vector2& z, const Vector2& x) {
    return Vector2(z[0] * x[0] + z[1] * x[1], -z[1] * x[0] + z[0] * x[1]);
  }

  MotionModel model_;
  std::vector<AzimuthConstants<Scalar>> azimuths_;
  std::vector<GyroRow> gyro_;  // with gyro only
  std::vector<Row> rows_;
  Vector2 v_ = Vector2::Zero();
  Scalar w_ = Scalar(0);
};

/// [m] (U1) literally, for one pixel: v_n [m/s] the azimuth-frame velocity of the Doppler term,
/// theta_n [rad], p_n [m], alpha_n [rad], r_m [m], doppler = s_n beta [s]. The slow reference.
template <typename Scalar>
Eigen::Matrix<Scalar, 2, 1> undistort_point(const Eigen::Matrix<Scalar, 2, 1>& v_n, Scalar theta_n,
                                            const Eigen::Matrix<Scalar, 2, 1>& p_n, Scalar alpha_n,
                                            Scalar r_m, Scalar doppler) {
  using std::cos;
  using std::sin;
  const Eigen::Matrix<Scalar, 2, 1> d(cos(alpha_n), sin(alpha_n));
  Eigen::Matrix<Scalar, 2, 2> R;
  R << cos(theta_n), -sin(theta_n), sin(theta_n), cos(theta_n);
  return R * ((r_m - doppler * d.dot(v_n)) * d) + p_n;
}

/// [m] (U1) with the gyro model: p_n = A_n v, v_n = v; v [m/s], theta_n [rad], A_n [s].
template <typename Scalar>
Eigen::Matrix<Scalar, 2, 1> undistort_point_with_gyro(const Eigen::Matrix<Scalar, 2, 1>& v,
                                                      Scalar theta_n,
                                                      const Eigen::Matrix<Scalar, 2, 2>& A_n,
                                                      Scalar alpha_n, Scalar r_m, Scalar doppler) {
  const Eigen::Matrix<Scalar, 2, 1> p_n = A_n * v;
  return undistort_point<Scalar>(v, theta_n, p_n, alpha_n, r_m, doppler);
}

/// [m] (U1) without gyro: theta_n = w tau_n, p_n = tau_n v, v_n = R(theta_n)^T v; v [m/s],
/// w [rad/s], tau_n [s].
template <typename Scalar>
Eigen::Matrix<Scalar, 2, 1> undistort_point_without_gyro(const Eigen::Matrix<Scalar, 2, 1>& v,
                                                         Scalar w, Scalar tau_n, Scalar alpha_n,
                                                         Scalar r_m, Scalar doppler) {
  using std::cos;
  using std::sin;
  const Scalar theta = w * tau_n;
  Eigen::Matrix<Scalar, 2, 2> R;
  R << cos(theta), -sin(theta), sin(theta), cos(theta);
  const Eigen::Matrix<Scalar, 2, 1> v_n = R.transpose() * v;
  const Eigen::Matrix<Scalar, 2, 1> p_n = tau_n * v;
  return undistort_point<Scalar>(v_n, theta, p_n, alpha_n, r_m, doppler);
}

/// [m] (U1) with the constant twist (U6): theta_n = w tau_n, p_n = tau_n V(w tau_n) v, v_n = v;
/// v [m/s], w [rad/s], tau_n [s]. In double: the slow reference.
inline Eigen::Vector2d undistort_point_constant_twist(const Eigen::Vector2d& v, double w,
                                                      double tau_n, double alpha_n, double r_m,
                                                      double doppler) {
  const SE2<double> T = SE2<double>::exp(Eigen::Vector3d(v.x() * tau_n, v.y() * tau_n, w * tau_n));
  return undistort_point<double>(v, T.angle(), T.translation(), alpha_n, r_m, doppler);
}

}  // namespace drtr
