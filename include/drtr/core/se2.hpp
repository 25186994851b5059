// drtr/core/se2.hpp: SE(2), the group of planar rigid motions, templated on Scalar, with the
// analytic Jacobians that odometry, localization and control linearise with.
//
// A pose T = (R(theta), t) acts on a point as T * p = R p + t. T_a_b maps coordinates in frame b
// to frame a, so T_a_b * T_b_c = T_a_c. The rotation is stored as the unit complex number
// z = cos(theta) + i sin(theta), the translation as a 2-vector.
//
// Tangent vectors are xi = (rho_x, rho_y, theta): translation first, as in Sophus and manif.
//
// PERTURBATION CONVENTION, used by every Jacobian in drtr: right perturbation,
//     T (+) xi = T * exp(xi),            T2 (-) T1 = log(T1^-1 * T2),
// and the Jacobian of a function f at X is
//     J = d[ f(X (+) d) (-) f(X) ] / dd   at d = 0,
// where (+) and (-) are the ordinary + and - wherever the argument or the value is a vector
// (a tangent, a point, a scalar). These are manif's right Jacobians (Sola, Deray, Atchuthan,
// "A micro Lie theory for state estimation in robotics", 2018). Each Jacobian is an optional
// pointer output, nullptr by default, and costs nothing when not asked for.
//
// Closed forms. With A = sin(theta)/theta, B = (1 - cos(theta))/theta,
// C = (theta - sin(theta))/theta^2, D = (1 - cos(theta))/theta^2,
// alpha = (theta/2) cot(theta/2) and E = (alpha - 1)/theta:
//   (E1) exp(xi) = (R(theta), V rho),      V = [A -B; B A]
//   (E2) log(T) = (V^-1 t, theta),         V^-1 = [alpha theta/2; -theta/2 alpha],
//                                          theta = atan2(sin, cos) in (-pi, pi]
//   (E3) Jr(xi) = [ A  B  C rho_x - D rho_y;      (right Jacobian of exp)
//                  -B  A  D rho_x + C rho_y;
//                   0  0  1                ]
//   (E4) Jr(xi)^-1 = [ alpha    -theta/2   rho_y/2 - E rho_x;
//                      theta/2   alpha    -rho_x/2 - E rho_y;
//                      0         0         1                ]
//   (E5) Ad(T) = [R (t_y, -t_x)^T; 0 0 1], so that T * exp(xi) = exp(Ad(T) xi) * T.
// The closed forms cancel near theta = 0 (in float, 1 - cos(1e-4) and 1e-4 - sin(1e-4) are both
// 0), so B and D use 1 - cos(theta) = sin^2(theta) / (1 + cos(theta)) while cos(theta) >= 0, and
// C and E their Taylor series for |theta| < 1. Every coefficient then keeps its relative precision
// at every angle, in float as in double, to within 10 ulps (the worst: E just above |theta| = 1).
//
// Preconditions: inputs are finite. Nothing here throws; NaN in gives NaN out. Jr(xi) is
// singular at theta = 2 pi k, k != 0, so right_jacobian_inverse wants |theta| < 2 pi (log's
// output, |theta| <= pi, always qualifies).
//
// No EIGEN_MAKE_ALIGNED_OPERATOR_NEW: C++17's aligned operator new covers the fixed-size members.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace drtr {

template <typename Scalar_>
class SE2 {
 public:
  using Scalar = Scalar_;
  using Tangent = Eigen::Matrix<Scalar, 3, 1>;   ///< (rho_x, rho_y, theta)
  using Jacobian = Eigen::Matrix<Scalar, 3, 3>;  ///< d(tangent of output)/d(tangent of input)
  using Point = Eigen::Matrix<Scalar, 2, 1>;
  using Rotation = Eigen::Matrix<Scalar, 2, 2>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;   ///< homogeneous matrix or Lie algebra element
  using UnitComplex = Eigen::Matrix<Scalar, 2, 1>;  ///< (cos(theta), sin(theta))
  using PoseJacobian = Eigen::Matrix<Scalar, 2, 3>;  ///< d(point)/d(pose tangent)

  /// The identity.
  SE2() : z_(Scalar(1), Scalar(0)), t_(Point::Zero()) {}

  /// Rotation by theta [rad] (any value), then translation t [m].
  SE2(Scalar theta, const Point& t) : z_(unit_complex_of(theta)), t_(t) {}

  /// The pose at (x, y) [m] with heading theta [rad].
  static SE2 from_xytheta(Scalar x, Scalar y, Scalar theta) { return SE2(theta, Point(x, y)); }

  /// The pose nearest to a homogeneous 3x3 matrix: its translation column, and the rotation that
  /// is nearest in Frobenius norm to the upper-left 2x2 block, of angle
  /// atan2(m10 - m01, m00 + m11). The bottom row is ignored. A block with m00 + m11 = 0 and
  /// m10 - m01 = 0 has no nearest rotation and gives the identity rotation.
  static SE2 from_matrix(const Matrix3& m) {
    using std::atan2;
    return SE2(atan2(m(1, 0) - m(0, 1), m(0, 0) + m(1, 1)), Point(m(0, 2), m(1, 2)));
  }

  /// The pose with rotation z / |z| and translation t [m]. Precondition: z != 0. A z that is
  /// already of unit length to rounding (|z|^2 within 4 epsilon of 1) is kept bit for bit, so
  /// that a stored pose reads back exactly.
  static SE2 from_unit_complex(const UnitComplex& z, const Point& t) {
    using std::abs;
    using std::sqrt;
    const Scalar n2 = z.squaredNorm();
    if (abs(n2 - Scalar(1)) <= Scalar(4) * Eigen::NumTraits<Scalar>::epsilon()) return SE2(z, t, RawTag{});
    return SE2(z / sqrt(n2), t, RawTag{});
  }

  Matrix3 matrix() const {
    Matrix3 m;
    m << z_[0], -z_[1], t_[0],  //
        z_[1], z_[0], t_[1],    //
        Scalar(0), Scalar(0), Scalar(1);
    return m;
  }

  Rotation rotation_matrix() const {
    Rotation r;
    r << z_[0], -z_[1],  //
        z_[1], z_[0];
    return r;
  }

  /// [rad] in (-pi, pi].
  Scalar angle() const {
    using std::atan2;
    const Scalar theta = atan2(z_[1], z_[0]);
    // atan2 returns -pi for a sine of -0; the documented range has +pi instead.
    return theta <= -Scalar(EIGEN_PI) ? Scalar(EIGEN_PI) : theta;
  }

  const UnitComplex& unit_complex() const { return z_; }
  /// [m]
  const Point& translation() const { return t_; }
  /// [m]
  Scalar x() const { return t_[0]; }
  /// [m]
  Scalar y() const { return t_[1]; }

  /// exp(xi), (E1). J_right: Jr(xi), (E3).
  static SE2 exp(const Tangent& xi, Jacobian* J_right = nullptr) {
    const ExpCoefficients k = exp_coefficients(xi[2]);
    if (J_right) *J_right = right_jacobian(xi, k);
    return SE2(UnitComplex(k.cos, k.sin),
               Point(k.a * xi[0] - k.b * xi[1], k.b * xi[0] + k.a * xi[1]), RawTag{});
  }

  /// log(T) with theta in (-pi, pi], (E2). J_right_inverse: Jr(log(T))^-1, (E4).
  Tangent log(Jacobian* J_right_inverse = nullptr) const {
    const Scalar theta = angle();
    const Scalar half_theta = theta / Scalar(2);
    const LogCoefficients k = log_coefficients(theta);
    const Tangent xi(k.alpha * t_[0] + half_theta * t_[1], -half_theta * t_[0] + k.alpha * t_[1],
                     theta);
    if (J_right_inverse) *J_right_inverse = right_jacobian_inverse(xi, k);
    return xi;
  }

  /// this * b. J_a = Ad(b)^-1, J_b = I. The product is renormalised to first order, so that long
  /// chains (odometry in float) keep |z| = 1 to rounding.
  SE2 compose(const SE2& b, Jacobian* J_a = nullptr, Jacobian* J_b = nullptr) const {
    if (J_a) *J_a = b.inverse().adjoint();
    if (J_b) J_b->setIdentity();
    UnitComplex z(z_[0] * b.z_[0] - z_[1] * b.z_[1], z_[0] * b.z_[1] + z_[1] * b.z_[0]);
    // One Newton step for 1/sqrt(|z|^2) from 1: exact to O((|z|^2 - 1)^2), and no sqrt.
    z *= (Scalar(3) - z.squaredNorm()) / Scalar(2);
    return SE2(z, act(b.t_), RawTag{});
  }

  SE2 operator*(const SE2& b) const { return compose(b); }

  /// T^-1 = (R^T, -R^T t). J = -Ad(T).
  SE2 inverse(Jacobian* J = nullptr) const {
    if (J) *J = -adjoint();
    return SE2(UnitComplex(z_[0], -z_[1]),
               Point(-(z_[0] * t_[0] + z_[1] * t_[1]), z_[1] * t_[0] - z_[0] * t_[1]), RawTag{});
  }

  /// T * p = R p + t. J_pose = [R, R (-p_y, p_x)^T] (from exp(d) p = p + d_rho + d_theta
  /// (-p_y, p_x) to first order), J_point = R.
  Point act(const Point& p, PoseJacobian* J_pose = nullptr, Rotation* J_point = nullptr) const {
    const Rotation r = rotation_matrix();
    if (J_pose) {
      J_pose->template leftCols<2>() = r;
      J_pose->col(2) = r * Point(-p[1], p[0]);
    }
    if (J_point) *J_point = r;
    return r * p + t_;
  }

  Point operator*(const Point& p) const { return act(p); }

  /// Ad(T), (E5): maps a right perturbation to the equal left one.
  Jacobian adjoint() const {
    Jacobian ad;
    ad << z_[0], -z_[1], t_[1],  //
        z_[1], z_[0], -t_[0],    //
        Scalar(0), Scalar(0), Scalar(1);
    return ad;
  }

  /// this^-1 * b. J_self = -Ad(this^-1 b)^-1, J_b = I.
  SE2 between(const SE2& b, Jacobian* J_self = nullptr, Jacobian* J_b = nullptr) const {
    const SE2 d = inverse() * b;
    if (J_self) *J_self = -d.inverse().adjoint();
    if (J_b) J_b->setIdentity();
    return d;
  }

  /// this (+) xi = this * exp(xi). J_self = Ad(exp(xi))^-1, J_xi = Jr(xi).
  SE2 plus(const Tangent& xi, Jacobian* J_self = nullptr, Jacobian* J_xi = nullptr) const {
    return compose(exp(xi, J_xi), J_self);
  }

  /// this (-) b = log(b^-1 * this), so that b.plus(a.minus(b)) == a. J_self = Jr(tau)^-1 and
  /// J_b = -Jl(tau)^-1 = -Jr(-tau)^-1, tau being the result.
  Tangent minus(const SE2& b, Jacobian* J_self = nullptr, Jacobian* J_b = nullptr) const {
    const Tangent tau = b.between(*this).log(J_self);
    if (J_b) *J_b = -right_jacobian_inverse(-tau);
    return tau;
  }

  /// a * exp(t log(a^-1 b)): a at t = 0, b at t = 1, the constant-twist motion between them;
  /// t may leave [0, 1] to extrapolate. With d = a^-1 b, tau = log(d), u = t tau, chain rule:
  /// J_a = Ad(exp(u))^-1 - t Jr(u) Jr(tau)^-1 Ad(d)^-1, J_b = t Jr(u) Jr(tau)^-1, J_t = Jr(u) tau.
  static SE2 interpolate(const SE2& a, const SE2& b, Scalar t, Jacobian* J_a = nullptr,
                         Jacobian* J_b = nullptr, Tangent* J_t = nullptr) {
    if (!J_a && !J_b && !J_t) return a * exp(t * a.between(b).log());
    Jacobian d_d_a, d_tau_d, d_e_u, d_z_a;
    const SE2 d = a.between(b, &d_d_a);
    const Tangent tau = d.log(&d_tau_d);
    const SE2 e = exp(t * tau, &d_e_u);
    const SE2 z = a.compose(e, &d_z_a);
    const Jacobian d_z_d = t * d_e_u * d_tau_d;
    if (J_a) *J_a = d_z_a + d_z_d * d_d_a;
    if (J_b) *J_b = d_z_d;
    if (J_t) *J_t = d_e_u * tau;
    return z;
  }

  /// Jr(xi), (E3): exp(xi + d) = exp(xi) exp(Jr(xi) d) to first order in d.
  static Jacobian right_jacobian(const Tangent& xi) {
    return right_jacobian(xi, exp_coefficients(xi[2]));
  }

  /// Jr(xi)^-1, (E4): log(exp(xi) exp(d)) = xi + Jr(xi)^-1 d to first order in d.
  /// Precondition: |theta| < 2 pi.
  static Jacobian right_jacobian_inverse(const Tangent& xi) {
    return right_jacobian_inverse(xi, log_coefficients(xi[2]));
  }

  /// The Lie algebra element [0 -theta rho_x; theta 0 rho_y; 0 0 0].
  static Matrix3 hat(const Tangent& xi) {
    Matrix3 m;
    m << Scalar(0), -xi[2], xi[0],  //
        xi[2], Scalar(0), xi[1],    //
        Scalar(0), Scalar(0), Scalar(0);
    return m;
  }

  /// Inverse of hat; reads entries (0,2), (1,2), (1,0) only.
  static Tangent vee(const Matrix3& m) { return Tangent(m(0, 2), m(1, 2), m(1, 0)); }

  /// The same pose in another Scalar type, renormalised in that type.
  template <typename Other>
  SE2<Other> cast() const {
    return SE2<Other>::from_unit_complex(z_.template cast<Other>(), t_.template cast<Other>());
  }

  /// Restores |z| = 1 exactly (to rounding). Precondition: z != 0.
  void normalize() { z_ /= z_.norm(); }

  /// True when the unit complexes differ by at most tol and the translations by at most tol,
  /// relative to the smaller translation norm when that exceeds 1 [m].
  bool isApprox(const SE2& other,
                Scalar tol = Eigen::NumTraits<Scalar>::dummy_precision()) const {
    using std::max;
    using std::min;
    const Scalar scale = max(Scalar(1), min(t_.norm(), other.t_.norm()));
    return (z_ - other.z_).norm() <= tol && (t_ - other.t_).norm() <= tol * scale;
  }

 private:
  struct RawTag {};
  // Takes z as given: callers guarantee |z| = 1.
  SE2(const UnitComplex& z, const Point& t, RawTag) : z_(z), t_(t) {}

  static UnitComplex unit_complex_of(Scalar theta) {
    using std::cos;
    using std::sin;
    return UnitComplex(cos(theta), sin(theta));
  }

  // cos(theta), sin(theta) and A, B, C, D of (E1), (E3), from one sine and cosine of theta.
  struct ExpCoefficients {
    Scalar cos, sin, a, b, c, d;
  };

  // alpha and E of (E2), (E4).
  struct LogCoefficients {
    Scalar alpha, e;
  };

  // Horner evaluation of sum_i coefficients[i] x^i.
  template <int N>
  static Scalar polynomial(const double (&coefficients)[N], Scalar x) {
    Scalar r(coefficients[N - 1]);
    for (int i = N - 2; i >= 0; --i) r = r * x + Scalar(coefficients[i]);
    return r;
  }

  // sin(x)/x given sin(x). Below |x| = 1e-2 the series' first omitted term, x^6/5040, is under
  // double's epsilon, and it avoids 0/0 at x = 0.
  static Scalar sinc(Scalar x, Scalar sin_x) {
    using std::abs;
    const Scalar x2 = x * x;
    if (abs(x) < Scalar(1e-2)) return Scalar(1) - x2 / Scalar(6) * (Scalar(1) - x2 / Scalar(20));
    return sin_x / x;
  }

  static ExpCoefficients exp_coefficients(Scalar theta) {
    using std::abs;
    using std::cos;
    using std::sin;
    ExpCoefficients k;
    k.cos = cos(theta);
    k.sin = sin(theta);
    k.a = sinc(theta, k.sin);
    if (k.cos >= Scalar(0)) {
      // 1 - cos = sin^2 / (1 + cos) with 1 + cos >= 1: no cancellation near theta = 0.
      const Scalar inv_one_plus_cos = Scalar(1) / (Scalar(1) + k.cos);
      k.b = k.sin * k.a * inv_one_plus_cos;
      k.d = k.a * k.a * inv_one_plus_cos;
    } else {
      // Here 1 - cos >= 1 and |theta| > pi/2.
      k.b = (Scalar(1) - k.cos) / theta;
      k.d = k.b / theta;
    }
    if (abs(theta) < Scalar(1)) {
      // C = sum_k (-1)^k theta^(2k+1) / (2k+3)!; the first omitted term is < 2e-19 C at
      // |theta| = 1.
      static constexpr double kC[] = {1.0 / 6.0,
                                      -1.0 / 120.0,
                                      1.0 / 5040.0,
                                      -1.0 / 362880.0,
                                      1.0 / 39916800.0,
                                      -1.0 / 6227020800.0,
                                      1.0 / 1307674368000.0,
                                      -1.0 / 355687428096000.0,
                                      1.0 / 121645100408832000.0};
      k.c = theta * polynomial(kC, theta * theta);
    } else {
      k.c = (theta - k.sin) / (theta * theta);
    }
    return k;
  }

  static LogCoefficients log_coefficients(Scalar theta) {
    using std::abs;
    using std::tan;
    LogCoefficients k;
    if (abs(theta) < Scalar(1)) {
      // x cot(x) = 1 - sum_n |B_2n| (2x)^2n / (2n)! with x = theta/2 (B_2n Bernoulli numbers), so
      // E = -sum_n |B_2n| theta^(2n-1) / (2n)!; the first omitted term is < 5e-20 E at |theta| = 1.
      static constexpr double kE[] = {1.0 / 12.0,
                                      1.0 / 720.0,
                                      1.0 / 30240.0,
                                      1.0 / 1209600.0,
                                      1.0 / 47900160.0,
                                      691.0 / 1307674368000.0,
                                      1.0 / 74724249600.0,
                                      3617.0 / 10670622842880000.0,
                                      43867.0 / 5109094217170944000.0,
                                      174611.0 / 802857662698291200000.0,
                                      77683.0 / 14101100039391805440000.0,
                                      236364091.0 / 1693824136731743669452800000.0};
      k.e = -theta * polynomial(kE, theta * theta);
      k.alpha = Scalar(1) + theta * k.e;
    } else {
      const Scalar h = theta / Scalar(2);
      k.alpha = h / tan(h);
      k.e = (k.alpha - Scalar(1)) / theta;
    }
    return k;
  }

  static Jacobian right_jacobian(const Tangent& xi, const ExpCoefficients& k) {
    Jacobian j;
    j << k.a, k.b, k.c * xi[0] - k.d * xi[1],  //
        -k.b, k.a, k.d * xi[0] + k.c * xi[1],   //
        Scalar(0), Scalar(0), Scalar(1);
    return j;
  }

  static Jacobian right_jacobian_inverse(const Tangent& xi, const LogCoefficients& k) {
    const Scalar half_theta = xi[2] / Scalar(2);
    Jacobian j;
    j << k.alpha, -half_theta, xi[1] / Scalar(2) - k.e * xi[0],  //
        half_theta, k.alpha, -xi[0] / Scalar(2) - k.e * xi[1],   //
        Scalar(0), Scalar(0), Scalar(1);
    return j;
  }

  UnitComplex z_;  // (cos(theta), sin(theta)), |z_| = 1
  Point t_;        // [m]
};

using SE2d = SE2<double>;
using SE2f = SE2<float>;

}  // namespace drtr
