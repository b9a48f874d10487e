// Effective medium theory (paper Sect. 6.1): closed forms (Eqs. 20-22, Table 1
// EMT rows, Eq. 26) against an independent angular quadrature of Eqs. 18-19
// over P(Omega) of Eq. 10, and against the digits printed in Table 1.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "polyelastic/common/error.hpp"
#include "polyelastic/elasticity/emt.hpp"

using namespace polyelastic;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Eq. 23 weights of (C11, C22, C12, C23) in K, applied to r or s: "sum_w".
double sum_w(const TIModuli& t) { return (t.C11 + 2 * t.C22 + 4 * t.C12 + 2 * t.C23) / 9.0; }

// Rounds to 3 decimals, as Table 1 prints.
double round3(double x) { return std::round(x * 1000.0) / 1000.0; }

const std::vector<double> kAlphas = {0.0, 0.35, 0.8, 1.0};
const std::vector<double> kAnisotropies = {-0.5, 0.0, 0.3, 1.0};

}  // namespace

// (a) The closed forms of Eqs. 20-21, placed in the Voigt matrix by the
// project's conventions (axis 1 = z, engineering shear), equal the numerical
// integral of the second derivatives of the Eq. 18 energy over Eq. 10. This
// is what pins down that C55 is C_zxzx (not C_xyxy) and that Eq. 21 is an
// engineering-shear modulus.
TEST(Emt, QuadratureOfEqs18to19MatchesClosedFormsEqs20to21) {
  for (double at : kAlphas)
    for (double ac : kAnisotropies) {
      SCOPED_TRACE("alpha_t = " + std::to_string(at) + ", a_c = " + std::to_string(ac));
      const Voigt6 q = emt_voigt_by_quadrature(at, ac);
      const Voigt6 closed = to_voigt(emt_moduli_reduced(at, ac));
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
          SCOPED_TRACE("Voigt entry (" + std::to_string(i) + ", " + std::to_string(j) + ")");
          EXPECT_NEAR(q(i, j), closed(i, j), 1e-8);
        }
    }
}

// The entries that TI symmetry about z makes zero (normal-shear coupling and
// coupling between different shears) vanish in the quadrature too, and the
// quadrature is exactly TI: C_xxxx = C_yyyy, C_yzyz = C_zxzx, Eq. 6.
TEST(Emt, QuadratureHasTISymmetryAndVanishingEntries) {
  for (double at : kAlphas)
    for (double ac : kAnisotropies) {
      SCOPED_TRACE("alpha_t = " + std::to_string(at) + ", a_c = " + std::to_string(ac));
      const Voigt6 q = emt_voigt_by_quadrature(at, ac);
      for (int i = 0; i < 3; ++i)
        for (int j = 3; j < 6; ++j) {
          EXPECT_NEAR(q(i, j), 0.0, 1e-12) << "normal-shear entry " << i << "," << j;
          EXPECT_NEAR(q(j, i), 0.0, 1e-12) << "shear-normal entry " << j << "," << i;
        }
      for (int i = 3; i < 6; ++i)
        for (int j = 3; j < 6; ++j)
          if (i != j) {
          EXPECT_NEAR(q(i, j), 0.0, 1e-12) << "shear-shear entry " << i << "," << j;
        }
      EXPECT_NEAR(q(kXX, kXX), q(kYY, kYY), 1e-10);
      EXPECT_NEAR(q(kZZ, kXX), q(kZZ, kYY), 1e-10);
      EXPECT_NEAR(q(kYZ, kYZ), q(kZX, kZX), 1e-10);
      EXPECT_NEAR(ti_entries(q).sym_residual(), 0.0, 1e-9);  // Eq. 6: C22 - C23 = 2 C44
    }
}

// Eq. 22: K / (n_c <l^2> k_n) = 1/9 for every alpha_t and a_c, both from the
// quadrature (one ninth of sum C_iijj) and from the closed forms via Eq. 23.
TEST(Emt, BulkModulusIsOneNinthEq22) {
  EXPECT_DOUBLE_EQ(emt_bulk_reduced(), 1.0 / 9.0);
  for (double at : kAlphas)
    for (double ac : kAnisotropies) {
      SCOPED_TRACE("alpha_t = " + std::to_string(at) + ", a_c = " + std::to_string(ac));
      const Voigt6 q = emt_voigt_by_quadrature(at, ac);
      const double k_quadrature = q.topLeftCorner<3, 3>().sum() / 9.0;
      EXPECT_NEAR(k_quadrature, 1.0 / 9.0, 1e-9);
      EXPECT_NEAR(emt_moduli_reduced(at, ac).K(), 1.0 / 9.0, 1e-15);
    }
}

// An isotropic case worked by hand, so that quadrature and closed form are not
// only consistent with each other: a_c = 0, alpha_t = 0 gives C_ijkl / (n_c
// <l^2> k_n) = <n_i n_j n_k n_l> = (d_ij d_kl + d_ik d_jl + d_il d_jk) / 15.
TEST(Emt, IsotropicFrictionlessByHand) {
  const Voigt6 q = emt_voigt_by_quadrature(0.0, 0.0);
  EXPECT_NEAR(q(kZZ, kZZ), 3.0 / 15, 1e-10);
  EXPECT_NEAR(q(kZZ, kXX), 1.0 / 15, 1e-10);
  EXPECT_NEAR(q(kXY, kXY), 1.0 / 15, 1e-10);
}

// (b) Table 1, "EMT (value)" row at alpha_t = 0.8, to its printed digits.
TEST(Emt, Table1EmtValueRowAtAlpha08) {
  const TIModuli r = emt_r(0.8), s = emt_s(0.8);
  struct Entry {
    const char* name;
    double closed;     // the closed form (Table 1 expression row) at 0.8
    double printed;    // Table 1 "EMT (value)"
    double rounded;    // the closed form correctly rounded to 3 decimals
  };
  const std::vector<Entry> entries = {
      {"r11", r.C11, 2.760, 2.760},  {"s11", s.C11, 2.332, 2.331},
      {"r22", r.C22, 2.760, 2.760},  {"s22", s.C22, -1.166, -1.166},
      {"r12", r.C12, 0.120, 0.120},  {"s12", s.C12, 0.034, 0.034},
      {"r23", r.C23, 0.120, 0.120},  {"s23", s.C23, -0.069, -0.069},
      {"r44", r.C44, 1.320, 1.320},  {"s44", s.C44, -0.549, -0.549},
      {"r55", r.C55, 1.320, 1.320},  {"s55", s.C55, 0.274, 0.274},
  };
  for (const Entry& e : entries) {
    SCOPED_TRACE(e.name);
    EXPECT_NEAR(round3(e.closed), e.rounded, 1e-12);
    if (std::string(e.name) == "s11") {
      // Printing slip in Table 1: s11 = (72 + 12 x 0.8)/35 = 81.6/35 = 2.33143,
      // which rounds to 2.331; the table prints 2.332, one unit of the last
      // digit too high. Documented here, not absorbed into a tolerance.
      EXPECT_NEAR(e.closed, 81.6 / 35.0, 1e-15);
      EXPECT_NEAR(e.printed - e.rounded, 0.001, 1e-12);
    } else {
      EXPECT_NEAR(e.printed, e.rounded, 1e-12);
    }
  }
}

// Table 1 EMT n and m. n = 0 (Eq. 25 has no intercept). m of Eq. 26 for
// touching spheres is 1/(3 pi) = 0.1061, which Table 1 does not print: its
// 0.105 is Eq. 26 with the <l^2> of the paper's simulations.
TEST(Emt, Table1EmtNandM) {
  const EmtRow row = emt_row(0.8);
  EXPECT_EQ(row.n, 0.0);
  EXPECT_NEAR(emt_m_spheres(), 1.0 / (3.0 * kPi), 1e-15);
  EXPECT_NEAR(row.m, emt_m_spheres(), 1e-15);
  EXPECT_NEAR(round3(emt_m_spheres()), 0.106, 1e-12);  // not the printed 0.105

  // With V_p = pi d^3/6, m = <l^2>/(3 pi d^2): the printed 0.105 (i.e. m in
  // [0.1045, 0.1055)) means <l^2>/d^2 in [0.98489, 0.99432); the centre value
  // is 0.105 x 3 pi = 0.98960.
  const double l2_centre = 0.105 * 3.0 * kPi;
  EXPECT_NEAR(l2_centre, 0.98960, 5e-6);
  EXPECT_NEAR(emt_m(l2_centre, kPi / 6.0), 0.105, 1e-15);
  EXPECT_NEAR(emt_row(0.8, l2_centre).m, 0.105, 1e-15);
  EXPECT_NEAR(round3(emt_m(0.98490, kPi / 6.0)), 0.105, 1e-12);
  EXPECT_NEAR(round3(emt_m(0.99430, kPi / 6.0)), 0.105, 1e-12);
  EXPECT_NEAR(round3(emt_m(0.98480, kPi / 6.0)), 0.104, 1e-12);
  EXPECT_NEAR(round3(emt_m(0.99440, kPi / 6.0)), 0.106, 1e-12);
}

// (c) Eq. 28 from Eqs. 20-22: with K = 1/9, r_ij = 9 x the a_c-independent
// part and s_ij = 9 x the a_c coefficient of emt_moduli_reduced().
TEST(Emt, RAndSAreNineTimesTheEq20to21Coefficients) {
  for (double at : kAlphas) {
    SCOPED_TRACE("alpha_t = " + std::to_string(at));
    const auto c0 = emt_moduli_reduced(at, 0.0).as_array();
    const auto c1 = emt_moduli_reduced(at, 1.0).as_array();
    const auto r = emt_r(at).as_array(), s = emt_s(at).as_array();
    for (std::size_t i = 0; i < kNumTIModuli; ++i) {
      SCOPED_TRACE(kModulusNames[i]);
      EXPECT_NEAR(r[i], 9.0 * c0[i], 1e-14);
      EXPECT_NEAR(s[i], 9.0 * (c1[i] - c0[i]), 1e-14);
    }
    // and C_ij / K = r_ij + s_ij a_c at any a_c (Eq. 28)
    for (double ac : kAnisotropies) {
      const TIModuli c = emt_moduli_reduced(at, ac);
      for (std::size_t i = 0; i < kNumTIModuli; ++i) {
        const auto id = static_cast<Modulus>(i);
        EXPECT_NEAR(c.get(id) / c.K(), emt_r(at).get(id) + emt_s(at).get(id) * ac, 1e-13);
      }
    }
  }
}

// The printed Table 1 expression row, transcribed from the paper, is what
// emt_r / emt_s return (and so, by the test above, consistent with Eqs. 20-21).
TEST(Emt, Table1ExpressionRowAsPrinted) {
  for (double a : kAlphas) {
    SCOPED_TRACE("alpha_t = " + std::to_string(a));
    const TIModuli r = emt_r(a), s = emt_s(a);
    EXPECT_NEAR(r.C11, (9 + 6 * a) / 5, 1e-15);
    EXPECT_NEAR(s.C11, (72 + 12 * a) / 35, 1e-15);
    EXPECT_NEAR(r.C22, (9 + 6 * a) / 5, 1e-15);
    EXPECT_NEAR(s.C22, -(36 + 6 * a) / 35, 1e-15);
    EXPECT_NEAR(r.C12, (3 - 3 * a) / 5, 1e-15);
    EXPECT_NEAR(s.C12, (6 - 6 * a) / 35, 1e-15);
    EXPECT_NEAR(r.C23, (3 - 3 * a) / 5, 1e-15);
    EXPECT_NEAR(s.C23, -(12 - 12 * a) / 35, 1e-15);
    EXPECT_NEAR(r.C44, (6 + 9 * a) / 10, 1e-15);
    EXPECT_NEAR(s.C44, -(12 + 9 * a) / 35, 1e-15);
    EXPECT_NEAR(r.C55, (6 + 9 * a) / 10, 1e-15);
    EXPECT_NEAR(s.C55, (12 + 9 * a) / 70, 1e-15);
  }
}

// The consistency relations the fit may impose (DESIGN.md) hold exactly for
// the EMT row: sum_w r = 1 and sum_w s = 0 with the Eq. 23 weights (the gauge
// r_K = 1, s_K = 0), and Eq. 6 for r and s separately.
TEST(Emt, ConsistencyRelations) {
  for (double a : kAlphas) {
    SCOPED_TRACE("alpha_t = " + std::to_string(a));
    const TIModuli r = emt_r(a), s = emt_s(a);
    EXPECT_NEAR(sum_w(r), 1.0, 1e-15);
    EXPECT_NEAR(r.K(), 1.0, 1e-15);  // TIModuli::K() applies the same weights
    EXPECT_NEAR(sum_w(s), 0.0, 1e-15);
    EXPECT_NEAR(r.C22 - r.C23, 2 * r.C44, 1e-15);
    EXPECT_NEAR(s.C22 - s.C23, 2 * s.C44, 1e-15);
  }
}

TEST(Emt, RowValidatesItsArguments) {
  EXPECT_THROW(emt_row(-0.1), ConfigError);
  EXPECT_THROW(emt_row(1.1), ConfigError);
  EXPECT_THROW(emt_row(std::nan("")), ConfigError);
  EXPECT_THROW(emt_row(0.8, 0.0), ConfigError);
  EXPECT_THROW(emt_row(0.8, 1.0, -1.0), ConfigError);
  EXPECT_THROW(emt_m(1.0, 0.0), ConfigError);
  EXPECT_THROW(emt_m(std::nan(""), 0.5), ConfigError);
  EXPECT_THROW(emt_voigt_by_quadrature(0.8, 0.0, 0.0), ConfigError);
  const EmtRow row = emt_row(0.5, 0.9, 0.6);
  EXPECT_EQ(row.alpha_t, 0.5);
  EXPECT_NEAR(row.m, 0.9 / (18 * 0.6), 1e-15);
  EXPECT_EQ(row.r.as_array(), emt_r(0.5).as_array());
  EXPECT_EQ(row.s.as_array(), emt_s(0.5).as_array());
}
