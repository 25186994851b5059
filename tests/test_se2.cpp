// tests/test_se2.cpp: SE(2) group laws, exp/log accuracy at every angle in float and double, and
// every analytic Jacobian against central finite differences taken with the right (+)/(-) of
// se2.hpp's perturbation convention.
#include "drtr/core/se2.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

namespace {

constexpr double kPi = 3.14159265358979323846;

template <typename Scalar>
struct Tolerances;

template <>
struct Tolerances<float> {
  static constexpr float kStep = 1e-3f;      // finite-difference step
  static constexpr float kJacobian = 1e-2f;  // analytic vs numeric Jacobian, relative
  static constexpr float kExact = 2e-5f;     // identities that hold exactly in real arithmetic
};

template <>
struct Tolerances<double> {
  static constexpr double kStep = 1e-6;
  static constexpr double kJacobian = 1e-6;
  static constexpr double kExact = 1e-12;
};

// max |actual - expected| <= tol * max(1, max |expected|), reported with both matrices.
template <typename A, typename B>
::testing::AssertionResult near(const Eigen::MatrixBase<A>& actual,
                                const Eigen::MatrixBase<B>& expected, double tol) {
  const Eigen::MatrixXd a = actual.template cast<double>();
  const Eigen::MatrixXd e = expected.template cast<double>();
  if (a.rows() != e.rows() || a.cols() != e.cols()) {
    return ::testing::AssertionFailure() << "size mismatch";
  }
  const double scale = std::max(1.0, e.cwiseAbs().maxCoeff());
  const double error = (a - e).cwiseAbs().maxCoeff();
  if (error <= tol * scale && std::isfinite(error)) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "max error " << error << " > " << tol * scale
                                       << "\nactual:\n" << a << "\nexpected:\n" << e;
}

template <typename Scalar>
::testing::AssertionResult near(const drtr::SE2<Scalar>& actual,
                                const drtr::SE2<Scalar>& expected, double tol) {
  return near(actual.matrix(), expected.matrix(), tol);
}

// Input retraction and output difference of the convention: (+)/(-) on SE2, +/- on vectors.
template <typename Scalar>
drtr::SE2<Scalar> retract(const drtr::SE2<Scalar>& x, const Eigen::Matrix<Scalar, 3, 1>& d) {
  return x.plus(d);
}
template <typename Scalar, int N>
Eigen::Matrix<Scalar, N, 1> retract(const Eigen::Matrix<Scalar, N, 1>& x,
                                    const Eigen::Matrix<Scalar, N, 1>& d) {
  return x + d;
}
template <typename Scalar>
Eigen::Matrix<Scalar, 3, 1> difference(const drtr::SE2<Scalar>& a, const drtr::SE2<Scalar>& b) {
  return a.minus(b);
}
template <typename Scalar, int N>
Eigen::Matrix<Scalar, N, 1> difference(const Eigen::Matrix<Scalar, N, 1>& a,
                                       const Eigen::Matrix<Scalar, N, 1>& b) {
  return a - b;
}

// Central differences: column i is [f(x (+) h e_i) (-) f(x) - f(x (+) -h e_i) (-) f(x)] / 2h.
template <int In, typename Scalar, typename X, typename F>
auto numeric_jacobian(const F& f, const X& x, Scalar h) {
  using Delta = Eigen::Matrix<Scalar, In, 1>;
  const auto y0 = f(x);
  using Out = decltype(difference(y0, y0));
  Eigen::Matrix<Scalar, Out::RowsAtCompileTime, In> jacobian;
  for (int i = 0; i < In; ++i) {
    Delta d = Delta::Zero();
    d[i] = h;
    const Delta minus_d = -d;
    jacobian.col(i) =
        (difference(f(retract(x, d)), y0) - difference(f(retract(x, minus_d)), y0)) /
        (Scalar(2) * h);
  }
  return jacobian;
}

// exp of a 3x3 matrix by scaling and squaring a Taylor series, in double: a reference that does
// not share any formula with se2.hpp.
Eigen::Matrix3d matrix_exponential(const Eigen::Matrix3d& a) {
  int squarings = 0;
  double norm = a.cwiseAbs().rowwise().sum().maxCoeff();
  while (norm > 0.25) {
    norm /= 2.0;
    ++squarings;
  }
  const Eigen::Matrix3d scaled = a / std::ldexp(1.0, squarings);
  Eigen::Matrix3d term = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d sum = Eigen::Matrix3d::Identity();
  for (int k = 1; k <= 20; ++k) {
    term = (term * scaled / k).eval();
    sum += term;
  }
  for (int i = 0; i < squarings; ++i) sum = (sum * sum).eval();
  return sum;
}

template <typename Scalar>
class SE2Test : public ::testing::Test {
 protected:
  Scalar uniform(double lo, double hi) {
    return static_cast<Scalar>(std::uniform_real_distribution<double>(lo, hi)(rng_));
  }
  typename drtr::SE2<Scalar>::Tangent random_tangent(double max_abs_theta = kPi - 0.1) {
    return typename drtr::SE2<Scalar>::Tangent(uniform(-3, 3), uniform(-3, 3),
                                               uniform(-max_abs_theta, max_abs_theta));
  }
  drtr::SE2<Scalar> random_pose() { return drtr::SE2<Scalar>::exp(random_tangent()); }
  typename drtr::SE2<Scalar>::Point random_point() {
    return typename drtr::SE2<Scalar>::Point(uniform(-10, 10), uniform(-10, 10));
  }

  // Angles where the series/closed-form branches and the limits meet, plus random ones: the
  // points every Jacobian is checked at. Kept 0.1 away from +-pi so that finite differences of
  // log never straddle its cut.
  std::vector<typename drtr::SE2<Scalar>::Tangent> jacobian_tangents() {
    std::vector<typename drtr::SE2<Scalar>::Tangent> out;
    for (const double theta : {0.0, 1e-7, -1e-4, 1e-2, 0.999, -1.001, 2.5, -3.0}) {
      out.emplace_back(uniform(-3, 3), uniform(-3, 3), static_cast<Scalar>(theta));
    }
    for (int i = 0; i < 12; ++i) out.push_back(random_tangent());
    return out;
  }

  std::mt19937 rng_{20240917u};
};

using ScalarTypes = ::testing::Types<float, double>;
struct ScalarNames {
  template <typename T>
  static std::string GetName(int) {
    return std::is_same<T, float>::value ? "float" : "double";
  }
};
TYPED_TEST_SUITE(SE2Test, ScalarTypes, ScalarNames);

// ---------------------------------------------------------------------------------------------
// exp and log

TYPED_TEST(SE2Test, ExpLogRoundTripRandomTangents) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (int i = 0; i < 500; ++i) {
    const auto xi = this->random_tangent(kPi - 1e-3);
    EXPECT_TRUE(near(G::exp(xi).log(), xi, Tol::kExact)) << "xi = " << xi.transpose();
  }
}

TYPED_TEST(SE2Test, ExpLogRoundTripSpecialAngles) {
  using G = drtr::SE2<TypeParam>;
  using Scalar = TypeParam;
  using Tol = Tolerances<TypeParam>;
  using Tangent = typename G::Tangent;
  const double eps = std::numeric_limits<Scalar>::epsilon();
  // pi - 1e-3 in float is still below pi after rounding; pi itself is tested on the group below.
  for (const double theta : {0.0, 1e-7, -1e-7, 1e-4, -1e-4, 1e-2, 0.5, 0.9999, 1.0, 1.0001, -2.0,
                             kPi - 1e-3, -(kPi - 1e-3)}) {
    for (int i = 0; i < 20; ++i) {
      const Tangent xi(this->uniform(-5, 5), this->uniform(-5, 5), static_cast<Scalar>(theta));
      const Tangent back = G::exp(xi).log();
      EXPECT_TRUE(near(back, xi, Tol::kExact)) << "theta = " << theta;
      // The angle keeps its relative precision however small it is.
      EXPECT_LE(std::abs(double(back[2]) - double(xi[2])), 4 * eps * std::abs(double(xi[2])))
          << "theta = " << theta;
    }
  }
}

TYPED_TEST(SE2Test, LogExpIdentityOnTheGroup) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  EXPECT_EQ(G::exp(G::Tangent::Zero()).matrix(), G().matrix());
  EXPECT_EQ(G().log(), G::Tangent::Zero());
  for (const double theta : {kPi, -kPi, 3 * kPi, kPi / 2, 1e-6, 0.0}) {
    const G T = G::from_xytheta(TypeParam(1.5), TypeParam(-0.5), static_cast<TypeParam>(theta));
    EXPECT_TRUE(near(G::exp(T.log()), T, Tol::kExact)) << "theta = " << theta;
  }
  for (int i = 0; i < 200; ++i) {
    const G T = G::from_xytheta(this->uniform(-20, 20), this->uniform(-20, 20),
                                this->uniform(-kPi, kPi));
    EXPECT_TRUE(near(G::exp(T.log()), T, 20 * Tol::kExact));
  }
}

TYPED_TEST(SE2Test, ExpMatchesMatrixExponentialOfHat) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (int i = 0; i < 100; ++i) {
    const auto xi = this->random_tangent(5.0);  // exp takes any angle, not only (-pi, pi]
    const Eigen::Matrix3d expected = matrix_exponential(G::hat(xi).template cast<double>());
    EXPECT_TRUE(near(G::exp(xi).matrix(), expected, 10 * Tol::kExact)) << xi.transpose();
  }
}

TYPED_TEST(SE2Test, HatVeeRoundTrip) {
  using G = drtr::SE2<TypeParam>;
  const auto xi = this->random_tangent();
  EXPECT_EQ(G::vee(G::hat(xi)), xi);
  const typename G::Matrix3 m = G::hat(xi);
  EXPECT_EQ(m(0, 1), -xi[2]);
  EXPECT_EQ(m(2, 2), TypeParam(0));
}

// ---------------------------------------------------------------------------------------------
// Construction, accessors, conversions

TYPED_TEST(SE2Test, AngleIsInHalfOpenRangeMinusPiToPi) {
  using G = drtr::SE2<TypeParam>;
  using Scalar = TypeParam;
  const Scalar pi = static_cast<Scalar>(kPi);
  for (const double theta : {kPi, -kPi, 3 * kPi, -3 * kPi, 0.0, 1.0, -1.0}) {
    const Scalar a = G::from_xytheta(0, 0, static_cast<Scalar>(theta)).angle();
    EXPECT_GT(a, -pi) << theta;
    EXPECT_LE(a, pi) << theta;
  }
  // A rotation block of exactly -I built with a negative zero sine must read +pi, not -pi.
  typename G::Matrix3 m = G::Matrix3::Identity();
  m(0, 0) = Scalar(-1);
  m(1, 1) = Scalar(-1);
  m(1, 0) = -Scalar(0);
  EXPECT_EQ(G::from_unit_complex(typename G::UnitComplex(Scalar(-1), -Scalar(0)),
                                 G::Point::Zero())
                .angle(),
            pi);
  EXPECT_NEAR(G::from_matrix(m).angle(), pi, 4 * std::numeric_limits<Scalar>::epsilon());
  EXPECT_NEAR(G::from_xytheta(0, 0, Scalar(0.25)).angle(), Scalar(0.25),
              std::numeric_limits<Scalar>::epsilon());
}

TYPED_TEST(SE2Test, AccessorsAgree) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  const G T = G::from_xytheta(TypeParam(2), TypeParam(-3), TypeParam(0.7));
  EXPECT_EQ(T.x(), TypeParam(2));
  EXPECT_EQ(T.y(), TypeParam(-3));
  EXPECT_EQ(T.translation(), typename G::Point(2, -3));
  EXPECT_NEAR(T.angle(), TypeParam(0.7), Tol::kExact);
  EXPECT_TRUE(near(T.rotation_matrix(), T.matrix().template topLeftCorner<2, 2>(), 0.0));
  EXPECT_TRUE(near(T.matrix().template topRightCorner<2, 1>(), T.translation(), 0.0));
  EXPECT_TRUE(near((T.rotation_matrix().transpose() * T.rotation_matrix()).eval(),
                   G::Rotation::Identity(), Tol::kExact));
  EXPECT_NEAR(T.rotation_matrix()(1, 0), std::sin(TypeParam(0.7)), Tol::kExact);
  EXPECT_TRUE(near(G(TypeParam(0.7), typename G::Point(2, -3)), T, 0.0));
}

TYPED_TEST(SE2Test, FromMatrixReorthonormalises) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (int i = 0; i < 50; ++i) {
    const G T = this->random_pose();
    EXPECT_TRUE(near(G::from_matrix(T.matrix()), T, Tol::kExact));
    // A uniformly scaled rotation block has the same nearest rotation.
    typename G::Matrix3 scaled = T.matrix();
    scaled.template topLeftCorner<2, 2>() *= TypeParam(2.5);
    EXPECT_TRUE(near(G::from_matrix(scaled), T, Tol::kExact));
    // A noisy block gives an orthonormal rotation at atan2(m10 - m01, m00 + m11).
    typename G::Matrix3 noisy = T.matrix();
    for (int k = 0; k < 4; ++k) noisy(k / 2, k % 2) += this->uniform(-0.05, 0.05);
    const G U = G::from_matrix(noisy);
    EXPECT_TRUE(near((U.rotation_matrix().transpose() * U.rotation_matrix()).eval(),
                     G::Rotation::Identity(), Tol::kExact));
    EXPECT_NEAR(U.angle(), std::atan2(noisy(1, 0) - noisy(0, 1), noisy(0, 0) + noisy(1, 1)),
                Tol::kExact);
    EXPECT_TRUE(near(U.translation(), T.translation(), 0.0));
  }
}

TYPED_TEST(SE2Test, CastAndNormalize) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  const G T = this->random_pose();
  const drtr::SE2d as_double = T.template cast<double>();
  const drtr::SE2f as_float = T.template cast<float>();
  EXPECT_TRUE(near(as_double.matrix(), T.matrix(), Tol::kExact));
  EXPECT_TRUE(near(as_float.matrix(), T.matrix(), 1e-6));
  EXPECT_NEAR(as_float.unit_complex().norm(), 1.0f, 2 * std::numeric_limits<float>::epsilon());

  // from_unit_complex and normalize put an off-unit complex back on the circle, angle unchanged.
  G U = G::from_unit_complex(typename G::UnitComplex(3, 4), typename G::Point(1, 2));
  EXPECT_NEAR(U.unit_complex().norm(), TypeParam(1), 2 * std::numeric_limits<TypeParam>::epsilon());
  EXPECT_NEAR(U.angle(), std::atan2(TypeParam(4), TypeParam(3)), Tol::kExact);
  const G before = U;
  U.normalize();
  EXPECT_TRUE(near(U, before, 4 * std::numeric_limits<TypeParam>::epsilon()));
}

TYPED_TEST(SE2Test, LongCompositionChainStaysOnTheGroup) {
  using G = drtr::SE2<TypeParam>;
  G T;
  for (int i = 0; i < 100000; ++i) T = T * G::exp(this->random_tangent(0.3) / TypeParam(10));
  EXPECT_NEAR(T.unit_complex().norm(), TypeParam(1), 8 * std::numeric_limits<TypeParam>::epsilon());
}

TYPED_TEST(SE2Test, IsApprox) {
  using G = drtr::SE2<TypeParam>;
  using Tangent = typename G::Tangent;
  const G T = this->random_pose();
  const TypeParam tol = Eigen::NumTraits<TypeParam>::dummy_precision();
  EXPECT_TRUE(T.isApprox(T));
  EXPECT_TRUE(T.isApprox(T * G::exp(Tangent(0, 0, tol / 10))));
  EXPECT_FALSE(T.isApprox(T * G::exp(Tangent(0, 0, tol * 10))));
  EXPECT_FALSE(T.isApprox(T * G::exp(Tangent(tol * 10, 0, 0))));
  EXPECT_TRUE(T.isApprox(T * G::exp(Tangent(TypeParam(1e-3), 0, 0)), TypeParam(1e-2)));
  // Translation tolerance is relative for far poses.
  const G far = G::from_xytheta(TypeParam(1000), 0, 0);
  EXPECT_TRUE(far.isApprox(G::from_xytheta(TypeParam(1000) * (1 + tol / 10), 0, 0)));
}

// ---------------------------------------------------------------------------------------------
// Group laws and actions

TYPED_TEST(SE2Test, GroupAxioms) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  const G I;
  for (int i = 0; i < 100; ++i) {
    const G a = this->random_pose(), b = this->random_pose(), c = this->random_pose();
    EXPECT_TRUE(near((a * b) * c, a * (b * c), Tol::kExact));
    EXPECT_TRUE(near(a * I, a, Tol::kExact));
    EXPECT_TRUE(near(I * a, a, Tol::kExact));
    EXPECT_TRUE(near(a * a.inverse(), I, Tol::kExact));
    EXPECT_TRUE(near(a.inverse() * a, I, Tol::kExact));
    EXPECT_TRUE(near((a * b).inverse(), b.inverse() * a.inverse(), Tol::kExact));
    EXPECT_TRUE(near((a * b).matrix(), (a.matrix() * b.matrix()).eval(), Tol::kExact));
    EXPECT_TRUE(near(a.inverse().matrix(), a.matrix().inverse().eval(), Tol::kExact));
    EXPECT_TRUE(near(a.compose(b), a * b, 0.0));
    EXPECT_TRUE(near(a.between(b), a.inverse() * b, 0.0));
  }
}

TYPED_TEST(SE2Test, ActMatchesMatrixProduct) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (int i = 0; i < 100; ++i) {
    const G T = this->random_pose();
    const typename G::Point p = this->random_point();
    const Eigen::Matrix<TypeParam, 3, 1> expected = T.matrix() * p.homogeneous();
    EXPECT_TRUE(near(T * p, expected.template head<2>(), Tol::kExact));
    EXPECT_TRUE(near(T.act(p), T * p, 0.0));
    EXPECT_TRUE(near(T.inverse() * (T * p), p, Tol::kExact));
  }
}

TYPED_TEST(SE2Test, AdjointProperty) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (int i = 0; i < 100; ++i) {
    const G T = this->random_pose(), U = this->random_pose();
    const auto xi = this->random_tangent();
    EXPECT_TRUE(near(T * G::exp(xi), G::exp(T.adjoint() * xi) * T, 10 * Tol::kExact));
    EXPECT_TRUE(near(T.inverse().adjoint(), T.adjoint().inverse().eval(), Tol::kExact));
    EXPECT_TRUE(near((T * U).adjoint(), (T.adjoint() * U.adjoint()).eval(), Tol::kExact));
    // Ad(T) hat(xi) = T hat(xi) T^-1, the defining identity in the Lie algebra.
    EXPECT_TRUE(near(G::hat(T.adjoint() * xi),
                     (T.matrix() * G::hat(xi) * T.inverse().matrix()).eval(), 10 * Tol::kExact));
  }
}

TYPED_TEST(SE2Test, PlusMinusBetween) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (int i = 0; i < 100; ++i) {
    const G a = this->random_pose(), b = this->random_pose();
    const auto xi = this->random_tangent();
    EXPECT_TRUE(near(a.plus(xi), a * G::exp(xi), 0.0));
    EXPECT_TRUE(near(a.plus(xi).minus(a), xi, 10 * Tol::kExact));
    EXPECT_TRUE(near(b.plus(a.minus(b)), a, 10 * Tol::kExact));
    EXPECT_TRUE(near(a.minus(a), G::Tangent::Zero().eval(), Tol::kExact));
    EXPECT_TRUE(near(a.minus(b), (b.inverse() * a).log(), 0.0));
  }
}

TYPED_TEST(SE2Test, InterpolateEndpointsAndKnownMidpoint) {
  using G = drtr::SE2<TypeParam>;
  using Scalar = TypeParam;
  using Tol = Tolerances<TypeParam>;
  const Scalar r = static_cast<Scalar>(std::sqrt(0.5));
  // (1, 1, pi/2) is a quarter turn about (0, 1); halfway is an eighth turn about the same point:
  // t = (I - R(pi/4)) (0, 1) = (sqrt(1/2), 1 - sqrt(1/2)).
  const G step = G::from_xytheta(1, 1, static_cast<Scalar>(kPi / 2));
  const G half = G::from_xytheta(r, 1 - r, static_cast<Scalar>(kPi / 4));
  const G half_back = G::from_xytheta(-r, 1 - r, static_cast<Scalar>(-kPi / 4));
  for (const G& base : {G(), G::from_xytheta(Scalar(0.3), Scalar(-1.2), Scalar(0.7))}) {
    const G a = base, b = base * step;
    EXPECT_TRUE(near(G::interpolate(a, b, 0), a, Tol::kExact));
    EXPECT_TRUE(near(G::interpolate(a, b, 1), b, Tol::kExact));
    EXPECT_TRUE(near(G::interpolate(a, b, Scalar(0.5)), base * half, Tol::kExact));
    EXPECT_TRUE(near(G::interpolate(a, b, Scalar(-0.5)), base * half_back, Tol::kExact));
    // The Jacobian path returns the same pose.
    typename G::Jacobian J_a, J_b;
    typename G::Tangent J_t;
    EXPECT_TRUE(near(G::interpolate(a, b, Scalar(0.5), &J_a, &J_b, &J_t), base * half,
                     Tol::kExact));
    // At the endpoints the result is one of the inputs, so its Jacobians are I and 0.
    G::interpolate(a, b, 0, &J_a, &J_b);
    EXPECT_TRUE(near(J_a, G::Jacobian::Identity(), Tol::kExact));
    EXPECT_TRUE(near(J_b, G::Jacobian::Zero(), Tol::kExact));
    G::interpolate(a, b, 1, &J_a, &J_b);
    EXPECT_TRUE(near(J_a, G::Jacobian::Zero(), Tol::kExact));
    EXPECT_TRUE(near(J_b, G::Jacobian::Identity(), Tol::kExact));
  }
}

// ---------------------------------------------------------------------------------------------
// Analytic Jacobians against central finite differences

TYPED_TEST(SE2Test, JacobianOfExp) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (const auto& xi : this->jacobian_tangents()) {
    typename G::Jacobian J;
    G::exp(xi, &J);
    const auto numeric = numeric_jacobian<3>([](const auto& v) { return G::exp(v); }, xi,
                                             Tol::kStep);
    EXPECT_TRUE(near(J, numeric, Tol::kJacobian)) << "xi = " << xi.transpose();
    EXPECT_TRUE(near(G::right_jacobian(xi), J, 0.0));
  }
}

TYPED_TEST(SE2Test, JacobianOfLog) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (const auto& xi : this->jacobian_tangents()) {
    const G T = G::exp(xi);
    typename G::Jacobian J;
    T.log(&J);
    const auto numeric = numeric_jacobian<3>([](const G& X) { return X.log(); }, T, Tol::kStep);
    EXPECT_TRUE(near(J, numeric, Tol::kJacobian)) << "xi = " << xi.transpose();
    EXPECT_TRUE(near(G::right_jacobian_inverse(T.log()), J, 0.0));
  }
}

TYPED_TEST(SE2Test, RightJacobianInverseTimesRightJacobianIsIdentity) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  std::vector<typename G::Tangent> tangents = this->jacobian_tangents();
  // Jr^-1 is defined up to |theta| < 2 pi, past log's range.
  tangents.push_back(typename G::Tangent(1, -2, 4));
  tangents.push_back(typename G::Tangent(-1, 0.5, -5.5));
  for (const auto& xi : tangents) {
    const typename G::Jacobian product = G::right_jacobian_inverse(xi) * G::right_jacobian(xi);
    EXPECT_TRUE(near(product, G::Jacobian::Identity(), 10 * Tol::kExact))
        << "xi = " << xi.transpose();
  }
}

TYPED_TEST(SE2Test, JacobiansOfCompose) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (const auto& xi : this->jacobian_tangents()) {
    const G a = G::exp(xi), b = this->random_pose();
    typename G::Jacobian J_a, J_b;
    a.compose(b, &J_a, &J_b);
    const auto numeric_a =
        numeric_jacobian<3>([&](const G& X) { return X.compose(b); }, a, Tol::kStep);
    const auto numeric_b =
        numeric_jacobian<3>([&](const G& X) { return a.compose(X); }, b, Tol::kStep);
    EXPECT_TRUE(near(J_a, numeric_a, Tol::kJacobian));
    EXPECT_TRUE(near(J_b, numeric_b, Tol::kJacobian));
  }
}

TYPED_TEST(SE2Test, JacobianOfInverse) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (const auto& xi : this->jacobian_tangents()) {
    const G T = G::exp(xi);
    typename G::Jacobian J;
    T.inverse(&J);
    const auto numeric =
        numeric_jacobian<3>([](const G& X) { return X.inverse(); }, T, Tol::kStep);
    EXPECT_TRUE(near(J, numeric, Tol::kJacobian));
  }
}

TYPED_TEST(SE2Test, JacobiansOfAct) {
  using G = drtr::SE2<TypeParam>;
  using Point = typename G::Point;
  using Tol = Tolerances<TypeParam>;
  for (const auto& xi : this->jacobian_tangents()) {
    const G T = G::exp(xi);
    const Point p = this->random_point();
    typename G::PoseJacobian J_pose;
    typename G::Rotation J_point;
    T.act(p, &J_pose, &J_point);
    const auto numeric_pose =
        numeric_jacobian<3>([&](const G& X) { return X.act(p); }, T, Tol::kStep);
    const auto numeric_point =
        numeric_jacobian<2>([&](const Point& q) { return T.act(q); }, p, Tol::kStep);
    EXPECT_TRUE(near(J_pose, numeric_pose, Tol::kJacobian));
    EXPECT_TRUE(near(J_point, numeric_point, Tol::kJacobian));
  }
}

TYPED_TEST(SE2Test, JacobiansOfBetween) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (const auto& xi : this->jacobian_tangents()) {
    const G a = this->random_pose(), b = a * G::exp(xi);
    typename G::Jacobian J_a, J_b;
    a.between(b, &J_a, &J_b);
    const auto numeric_a =
        numeric_jacobian<3>([&](const G& X) { return X.between(b); }, a, Tol::kStep);
    const auto numeric_b =
        numeric_jacobian<3>([&](const G& X) { return a.between(X); }, b, Tol::kStep);
    EXPECT_TRUE(near(J_a, numeric_a, Tol::kJacobian));
    EXPECT_TRUE(near(J_b, numeric_b, Tol::kJacobian));
  }
}

TYPED_TEST(SE2Test, JacobiansOfPlus) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (const auto& xi : this->jacobian_tangents()) {
    const G a = this->random_pose();
    typename G::Jacobian J_a, J_xi;
    a.plus(xi, &J_a, &J_xi);
    const auto numeric_a =
        numeric_jacobian<3>([&](const G& X) { return X.plus(xi); }, a, Tol::kStep);
    const auto numeric_xi =
        numeric_jacobian<3>([&](const auto& v) { return a.plus(v); }, xi, Tol::kStep);
    EXPECT_TRUE(near(J_a, numeric_a, Tol::kJacobian));
    EXPECT_TRUE(near(J_xi, numeric_xi, Tol::kJacobian));
  }
}

TYPED_TEST(SE2Test, JacobiansOfMinus) {
  using G = drtr::SE2<TypeParam>;
  using Tol = Tolerances<TypeParam>;
  for (const auto& xi : this->jacobian_tangents()) {
    const G b = this->random_pose(), a = b * G::exp(xi);
    typename G::Jacobian J_a, J_b;
    a.minus(b, &J_a, &J_b);
    const auto numeric_a =
        numeric_jacobian<3>([&](const G& X) { return X.minus(b); }, a, Tol::kStep);
    const auto numeric_b =
        numeric_jacobian<3>([&](const G& X) { return a.minus(X); }, b, Tol::kStep);
    EXPECT_TRUE(near(J_a, numeric_a, Tol::kJacobian)) << "xi = " << xi.transpose();
    EXPECT_TRUE(near(J_b, numeric_b, Tol::kJacobian)) << "xi = " << xi.transpose();
  }
}

TYPED_TEST(SE2Test, JacobiansOfInterpolate) {
  using G = drtr::SE2<TypeParam>;
  using Scalar = TypeParam;
  using Tol = Tolerances<TypeParam>;
  using Vector1 = Eigen::Matrix<Scalar, 1, 1>;
  for (const auto& xi : this->jacobian_tangents()) {
    const G a = this->random_pose(), b = a * G::exp(xi);
    for (const double t_double : {0.0, 0.3, 0.5, 1.0, 1.7, -0.4}) {
      const Scalar t = static_cast<Scalar>(t_double);
      typename G::Jacobian J_a, J_b;
      typename G::Tangent J_t;
      G::interpolate(a, b, t, &J_a, &J_b, &J_t);
      const Eigen::Matrix<Scalar, 1, 3> where = xi.transpose();
      const auto numeric_a = numeric_jacobian<3>(
          [&](const G& X) { return G::interpolate(X, b, t); }, a, Tol::kStep);
      const auto numeric_b = numeric_jacobian<3>(
          [&](const G& X) { return G::interpolate(a, X, t); }, b, Tol::kStep);
      const auto numeric_t = numeric_jacobian<1>(
          [&](const Vector1& s) { return G::interpolate(a, b, s[0]); }, Vector1(t), Tol::kStep);
      EXPECT_TRUE(near(J_a, numeric_a, Tol::kJacobian)) << "t = " << t << ", xi = " << where;
      EXPECT_TRUE(near(J_b, numeric_b, Tol::kJacobian)) << "t = " << t << ", xi = " << where;
      EXPECT_TRUE(near(J_t, numeric_t, Tol::kJacobian)) << "t = " << t << ", xi = " << where;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Precision: a low-precision type against a higher one on the same inputs. Each compared entry is
// one coefficient of (E1)-(E4) times +-1, so a closed form that cancels near theta = 0 (theta -
// sin(theta), 1 - cos(theta), alpha - 1) shows up as thousands of ulps here.

template <typename L, typename H>
struct PrecisionPair {
  using Low = L;
  using High = H;
};

template <typename Pair>
class SE2PrecisionTest : public ::testing::Test {};

using PrecisionPairs =
    ::testing::Types<PrecisionPair<float, double>, PrecisionPair<double, long double>>;
struct PrecisionPairNames {
  template <typename T>
  static std::string GetName(int) {
    return std::is_same<typename T::Low, float>::value ? "float_vs_double"
                                                       : "double_vs_long_double";
  }
};
TYPED_TEST_SUITE(SE2PrecisionTest, PrecisionPairs, PrecisionPairNames);

// Worst relative error of low against high, in units of low's epsilon; exact zeros must match.
template <typename A, typename B>
double ulps(const Eigen::MatrixBase<A>& low, const Eigen::MatrixBase<B>& high) {
  using Low = typename A::Scalar;
  using High = typename B::Scalar;
  double worst = 0;
  for (int i = 0; i < low.size(); ++i) {
    const High h = high(i);
    const High difference = std::abs(static_cast<High>(low(i)) - h);
    if (h == 0) {
      if (difference != 0) return std::numeric_limits<double>::infinity();
      continue;
    }
    worst = std::max(worst, static_cast<double>(difference / std::abs(h)) /
                                static_cast<double>(std::numeric_limits<Low>::epsilon()));
  }
  return worst;
}

TYPED_TEST(SE2PrecisionTest, CoefficientsKeepRelativePrecisionAtEveryAngle) {
  using Low = typename TypeParam::Low;
  using High = typename TypeParam::High;
  using GL = drtr::SE2<Low>;
  using GH = drtr::SE2<High>;
  // Rounding of a few operations; the worst is E just above |theta| = 1 (closed form alpha - 1),
  // measured at 3.4 ulps in float and 6.8 in double. A cancelling closed form below |theta| = 1
  // would cost thousands.
  const double tolerance_ulps = 16;
  for (const double theta_double : {0.0, 1e-30, 1e-8, -1e-6, 1e-4, -3e-4, 1e-3, 9e-3, 1.1e-2, -0.1,
                                    0.3, 0.999, 1.0, 1.001, -1.5, 2.0, 3.0, -3.1}) {
    const Low theta = static_cast<Low>(theta_double);
    for (const auto& rho : {Eigen::Matrix<Low, 2, 1>(1, 0), Eigen::Matrix<Low, 2, 1>(0, 1)}) {
      const typename GL::Tangent xi_low(rho[0], rho[1], theta);
      const typename GH::Tangent xi_high = xi_low.template cast<High>();
      const GL T_low = GL::exp(xi_low);
      const GH T_high = GH::exp(xi_high);
      EXPECT_LE(ulps(T_low.translation(), T_high.translation()), tolerance_ulps)
          << "exp translation, theta = " << theta_double;
      EXPECT_LE(ulps(T_low.unit_complex(), T_high.unit_complex()), tolerance_ulps)
          << "exp rotation, theta = " << theta_double;
      EXPECT_LE(ulps(GL::right_jacobian(xi_low), GH::right_jacobian(xi_high)), tolerance_ulps)
          << "Jr, theta = " << theta_double;
      EXPECT_LE(ulps(GL::right_jacobian_inverse(xi_low), GH::right_jacobian_inverse(xi_high)),
                tolerance_ulps)
          << "Jr^-1, theta = " << theta_double;
      // log on the same stored pose. rho_y of log(exp((1, 0, theta))) is a difference of equal
      // terms, so log is judged against the translation's scale rather than entry by entry.
      const typename GL::Tangent log_low = T_low.log();
      const typename GH::Tangent log_high = T_low.template cast<High>().log();
      for (int i = 0; i < 2; ++i) {
        EXPECT_LE(std::abs(static_cast<double>(static_cast<High>(log_low[i]) - log_high[i])),
                  tolerance_ulps * static_cast<double>(std::numeric_limits<Low>::epsilon()))
            << "log rho, theta = " << theta_double;
      }
      EXPECT_LE(ulps(log_low.template tail<1>(), log_high.template tail<1>()), tolerance_ulps)
          << "log theta, theta = " << theta_double;
    }
  }
}

}  // namespace
