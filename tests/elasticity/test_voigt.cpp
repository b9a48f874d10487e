#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Geometry>

#include "polyelastic/elasticity/voigt.hpp"

using namespace polyelastic;

namespace {
TIModuli sample() { return TIModuli{3.0, 2.5, 0.4, 0.3, 1.1, 0.9}; }  // C22-C23 = 2.2 = 2 C44
}

TEST(Voigt, BulkModulusEq23) {
  const TIModuli t = sample();
  EXPECT_DOUBLE_EQ(t.K(), (3.0 + 4 * 0.4 + 2 * 2.5 + 2 * 0.3) / 9.0);
  // K is also one ninth of sum_ij C_iijj of the Voigt matrix.
  const Voigt6 v = to_voigt(t);
  const double k9 = v.topLeftCorner<3, 3>().sum() / 9.0;
  EXPECT_NEAR(k9, t.K(), 1e-15);
  EXPECT_NEAR(t.sym_residual(), 0.0, 1e-15);
}

TEST(Voigt, AxisConventionZIsAxisOne) {
  const Voigt6 v = to_voigt(sample());
  EXPECT_EQ(v(kZZ, kZZ), 3.0);
  EXPECT_EQ(v(kXX, kXX), 2.5);
  EXPECT_EQ(v(kXY, kXY), 1.1);
  EXPECT_EQ(v(kZX, kZX), 0.9);
  const TIModuli back = ti_entries(v);
  EXPECT_EQ(back.as_array(), sample().as_array());
}

TEST(Voigt, TIIsInvariantUnderRotationAboutZ) {
  const Voigt6 v = to_voigt(sample());
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.37, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LT((rotate(v, R) - v).cwiseAbs().maxCoeff(), 1e-13);
  // ... but not about x.
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(0.37, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_GT((rotate(v, Rx) - v).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Voigt, RotationalAverageIsTheTIProjection) {
  // A random symmetric stiffness: its average about z is TI (Eq. 6 holds,
  // invariant under any z rotation) and averaging twice changes nothing.
  Voigt6 a = Voigt6::Random();
  Voigt6 v = a * a.transpose() + 6 * Voigt6::Identity();
  const Voigt6 p = ti_rotational_average(v);
  EXPECT_LT((ti_rotational_average(p) - p).cwiseAbs().maxCoeff(), 1e-12);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LT((rotate(p, R) - p).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(ti_entries(p).sym_residual(), 0.0, 1e-12);
  // The projection keeps the invariant sum_ij C_iijj (bulk modulus).
  const double sp = p.topLeftCorner<3, 3>().sum(), sv = v.topLeftCorner<3, 3>().sum();
  EXPECT_NEAR(sp, sv, 1e-12);
  EXPECT_LT(asymmetry(p), 1e-14);
}

TEST(Voigt, RotateBy90DegreesAboutXSwapsYandZ) {
  TIModuli t = sample();
  const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Voigt6 w = rotate(to_voigt(t), R);
  EXPECT_NEAR(w(kYY, kYY), t.C11, 1e-13);
  EXPECT_NEAR(w(kZZ, kZZ), t.C22, 1e-13);
  EXPECT_NEAR(w(kXX, kXX), t.C22, 1e-13);
  EXPECT_NEAR(w(kXY, kXY), t.C55, 1e-13);
  EXPECT_NEAR(w(kYZ, kYZ), t.C55, 1e-13);
  EXPECT_NEAR(w(kZX, kZX), t.C44, 1e-13);
}
