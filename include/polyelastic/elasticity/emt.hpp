#pragma once
// Effective medium theory (affine assumption, paper Sect. 6.1) for a TI contact
// network with the second-order orientation distribution of paper Eq. 10,
//   P(Omega) = [1 + a_c (3 cos^2 theta - 1)] / (4 pi),
// theta measured from the compression axis z (= TI axis 1).
//
// The closed forms below are the moduli of the Voigt matrix with engineering
// shear (DESIGN.md): C55 = C_zxzx = C_yzyz and C44 = C_xyxy are the ratios
// shear stress / engineering shear strain. The paper's Eq. 21 text speaks of
// derivatives in eps_q = eps_11 - eps_22, but its closed forms are these
// Voigt shear moduli; tests/elasticity/test_emt.cpp checks that against the
// quadrature of Eqs. 18-19.
#include "polyelastic/elasticity/voigt.hpp"

namespace polyelastic {

/// Paper Eqs. 20-21: the TI moduli divided by n_c <l^2> k_n, for stiffness ratio
/// alpha_t = k_t / k_n and anisotropy a_c. Linear in both arguments; physical
/// only for 0 <= alpha_t and -1/2 <= a_c <= 1 (P(Omega) >= 0), but evaluated
/// for any value since it is a polynomial.
TIModuli emt_moduli_reduced(double alpha_t, double a_c);

/// Paper Eq. 22: K / (n_c <l^2> k_n) = 1/9, independent of alpha_t and a_c.
inline constexpr double emt_bulk_reduced() { return 1.0 / 9.0; }

/// Table 1, "EMT (expression)" row: by Eq. 28 applied to Eqs. 20-22,
/// r_ij = C_ij/K at a_c = 0 and s_ij = d(C_ij/K)/d a_c, i.e. 9 x the constant
/// and 9 x the a_c coefficient of emt_moduli_reduced(). They satisfy the
/// consistency relations sum_w r = 1, sum_w s = 0 with the Eq. 23 weights
/// (1, 2, 4, 2)/9 on (11, 22, 12, 23), and r22 - r23 = 2 r44, s22 - s23 = 2 s44.
TIModuli emt_r(double alpha_t);
TIModuli emt_s(double alpha_t);

/// Paper Eq. 26: m = <l^2> d / (18 V_p), given <l^2>/d^2 and V_p/d^3.
/// Throws ConfigError unless both are positive and finite.
double emt_m(double mean_l2_over_d2, double vp_over_d3);
/// Eq. 26 for touching spheres (l = d, V_p = pi d^3 / 6): m = 1 / (3 pi) = 0.1061.
/// Table 1 prints 0.105, which is Eq. 26 with the <l^2> of the paper's
/// simulations (<l^2>/d^2 ~ 0.99 for spheres), not this value.
double emt_m_spheres();

/// V_p/d^3 of a sphere of diameter d, and of any particle when d is its
/// equal-volume diameter (the project's length unit).
inline constexpr double kSphereVolumeOverD3 = 3.14159265358979323846 / 6.0;

/// The whole Table 1 EMT row of Eq. 29's parameters: r_ij, s_ij (Eq. 28 from
/// Eqs. 20-22), n = 0 (K^EMT vanishes only at Phi Z_c = 0, Eq. 25) and m (Eq. 26).
struct EmtRow {
  double alpha_t = 0;
  double mean_l2_over_d2 = 1;  ///< <l^2>/d^2 used for m
  double vp_over_d3 = 0;       ///< V_p/d^3 used for m
  TIModuli r, s;
  double n = 0, m = 0;
};
/// Builds the EMT row. Throws ConfigError for alpha_t outside [0, 1] or a
/// non-positive <l^2> or V_p. Defaults: touching spheres of diameter d
/// (for polyhedra d is the equal-volume diameter, so V_p = pi d^3/6 as well).
EmtRow emt_row(double alpha_t, double mean_l2_over_d2 = 1.0,
               double vp_over_d3 = kSphereVolumeOverD3);

/// Full reduced EMT stiffness tensor (Voigt, engineering shear, over
/// n_c <l^2> k_n) by numerical angular integration of Eqs. 18-19 over Eq. 10
/// with GSL adaptive quadrature (theta in [0, pi] outside, phi in [0, 2 pi]
/// inside). Independent of the closed forms, it is their check: the energy
/// density per contact is k_n (n.En)^2 + k_t [|En|^2 - (n.En)^2], the second
/// term being the two tangential lines of Eq. 19 together (t, s span the
/// plane normal to n). tol is both the absolute and relative GSL tolerance.
/// Throws NumericalError if any inner or outer integral fails to converge.
Voigt6 emt_voigt_by_quadrature(double alpha_t, double a_c, double tol = 1e-11);

}  // namespace polyelastic
