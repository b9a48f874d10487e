#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "polyelastic/common/error.hpp"
#include "polyelastic/probe/ti_probes.hpp"

using namespace polyelastic;
using namespace polyelastic::probe;

namespace {

// An exactly TI medium about z (Eq. 6 holds: C44 = (C22 - C23) / 2).
TIModuli ti_medium() {
  TIModuli t;
  t.C11 = 0.9;
  t.C22 = 0.55;
  t.C12 = 0.16;
  t.C23 = 0.11;
  t.C44 = 0.5 * (t.C22 - t.C23);
  t.C55 = 0.21;
  return t;
}

Voigt6 random_spd(unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  Eigen::Matrix<double, 6, 6> a;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) a(i, j) = g(rng);
  return a * a.transpose() + 6 * Voigt6::Identity();
}

}  // namespace

// Eqs. 4-5 on an exactly TI medium return its moduli, and the predicted probes
// are those of the paper: axial compression, held lateral stresses at zero.
TEST(AxialProbes, ExactOnATransverselyIsotropicMedium) {
  const TIModuli t = ti_medium();
  const Voigt6 C = to_voigt(t);
  const AxialProbe p1 = predict_axial_probe(C, kZZ, kZX, 1e-7);
  EXPECT_DOUBLE_EQ(p1.strain[kZZ], -1e-7);
  EXPECT_NEAR(p1.stress[kXX], 0, 1e-20);
  EXPECT_NEAR(p1.stress[kYY], 0, 1e-20);
  // Eq. 4, third row: C12 e11 + (C22 + C23) e22 = 0.
  EXPECT_NEAR(p1.strain[kXX] / p1.strain[kZZ], -t.C12 / (t.C22 + t.C23), 1e-12);
  EXPECT_NEAR(p1.strain[kXX], p1.strain[kYY], 1e-20);
  const AxialProbeFit f = ti_axial_probes_of(C);
  EXPECT_NEAR(f.ti.C11, t.C11, 1e-12);
  EXPECT_NEAR(f.ti.C22, t.C22, 1e-12);
  EXPECT_NEAR(f.ti.C12, t.C12, 1e-12);
  EXPECT_NEAR(f.ti.C23, t.C23, 1e-12);
  EXPECT_NEAR(f.ti.C44, t.C44, 1e-12);
  EXPECT_NEAR(f.ti.C55, t.C55, 1e-12);
  EXPECT_LT(f.rms_residual, 1e-10);
  EXPECT_NEAR(f.ti.sym_residual(), 0, 1e-10);
}

// A cubic medium (axes along x, y, z) is of the TI form on the normal rows with
// C11 = C22, C12 = C23; the scheme then reports C44 = C55 = c44 and the Eq. 6
// residual is the cubic anisotropy (c11 - c12 - 2 c44) / c44, as for
// sym_residual_axes about every axis.
TEST(AxialProbes, CubicMediumGivesItsAnisotropyAsTheEq6Residual) {
  const double c11 = 1.0, c12 = 0.3, c44 = 0.25;
  Voigt6 C = Voigt6::Zero();
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) C(a, b) = a == b ? c11 : c12;
    C(3 + a, 3 + a) = c44;
  }
  const AxialProbeFit f = ti_axial_probes_of(C);
  EXPECT_NEAR(f.ti.C11, c11, 1e-12);
  EXPECT_NEAR(f.ti.C22, c11, 1e-12);
  EXPECT_NEAR(f.ti.C12, c12, 1e-12);
  EXPECT_NEAR(f.ti.C23, c12, 1e-12);
  EXPECT_NEAR(f.ti.C44, c44, 1e-12);
  EXPECT_NEAR(f.ti.C55, c44, 1e-12);
  const double cubic = (c11 - c12 - 2 * c44) / c44;
  EXPECT_NEAR(f.ti.sym_residual(), cubic, 1e-12);
  for (double r : sym_residual_axes(C)) EXPECT_NEAR(r, cubic, 1e-12);
}

// The residual about z is ti_entries' own; a TI medium rotated so that its
// axis lies along x has zero residual about x (and not about z).
TEST(SymResidualAxes, AboutEachAxis) {
  const Voigt6 G = random_spd(3);
  EXPECT_DOUBLE_EQ(sym_residual_axes(G)[2], ti_entries(G).sym_residual());
  const Voigt6 C = to_voigt(ti_medium());
  const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Voigt6 Cx = rotate(C, R);  // TI axis z -> x
  const auto r = sym_residual_axes(Cx);
  EXPECT_NEAR(r[0], 0, 1e-12);
  EXPECT_GT(std::abs(r[2]), 0.1);
  // Isotropic: zero about every axis.
  const double lam = 0.4, mu = 0.3;
  Voigt6 I = Voigt6::Zero();
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) I(a, b) = lam + (a == b ? 2 * mu : 0);
    I(3 + a, 3 + a) = mu;
  }
  for (double x : sym_residual_axes(I)) EXPECT_NEAR(x, 0, 1e-12);
}

// For a medium that is not TI the least squares does not reproduce the
// probes exactly (residual > 0) but stays the stationary point of the six
// normal rows: perturbing any fitted modulus increases the residual.
TEST(AxialProbes, LeastSquaresOnAGeneralMedium) {
  const Voigt6 C = random_spd(7) * 0.1;
  const AxialProbe p1 = predict_axial_probe(C, kZZ, kZX, 1e-6);
  const AxialProbe p2 = predict_axial_probe(C, kXX, kXY, 1e-6);
  const AxialProbeFit f = ti_from_axial_probes(p1, p2);
  EXPECT_GT(f.rms_residual, 1e-6);
  auto resid = [&](const TIModuli& t) {
    const Voigt6 T = to_voigt(t);
    double s = 0;
    for (const AxialProbe* p : {&p1, &p2}) {
      const Voigt6Vector r = T * p->strain - p->stress;
      for (int k = 0; k < 3; ++k) s += r[k] * r[k];
    }
    return s;
  };
  const double s0 = resid(f.ti);
  for (Modulus m : {Modulus::C11, Modulus::C22, Modulus::C12, Modulus::C23}) {
    TIModuli t = f.ti;
    t.set(m, t.get(m) * 1.001);
    EXPECT_GT(resid(t), s0);
  }
  EXPECT_DOUBLE_EQ(f.ti.C55, p1.stress[kZX] / p1.strain[kZX]);
  EXPECT_DOUBLE_EQ(f.ti.C44, p2.stress[kXY] / p2.strain[kXY]);
}

TEST(AxialProbes, RejectsProbesThatDoNotDetermineTheModuli) {
  const Voigt6 C = to_voigt(ti_medium());
  const AxialProbe p1 = predict_axial_probe(C, kZZ, kZX, 1e-7);
  const AxialProbe p2 = predict_axial_probe(C, kXX, kXY, 1e-7);
  EXPECT_THROW(ti_from_axial_probes(p2, p1), ConfigError);  // swapped roles
  AxialProbe zero = p2;
  zero.strain.setZero();
  EXPECT_THROW(ti_from_axial_probes(p1, zero), ConfigError);
  EXPECT_THROW(predict_axial_probe(C, kYZ, kZX, 1e-7), ConfigError);
}
