#pragma once
// Effective medium theory (affine assumption) for a TI contact network with the
// second-order orientation distribution of paper Eq. 10,
//   P(Omega) = [1 + a_c (3 cos^2 theta - 1)] / (4 pi).
#include "polyelastic/elasticity/voigt.hpp"

namespace polyelastic {

/// Paper Eqs. 20-21: the TI moduli divided by n_c <l^2> k_n, for stiffness ratio
/// alpha_t = k_t / k_n and anisotropy a_c.
TIModuli emt_moduli_reduced(double alpha_t, double a_c);

/// Paper Eq. 22: K / (n_c <l^2> k_n) = 1/9, independent of alpha_t and a_c.
inline constexpr double emt_bulk_reduced() { return 1.0 / 9.0; }

/// Table 1, "EMT (expression)" row: r_ij = C_ij/K at a_c = 0 and s_ij the slope
/// of C_ij/K in a_c, as functions of alpha_t (Eq. 28 applied to Eqs. 20-22).
TIModuli emt_r(double alpha_t);
TIModuli emt_s(double alpha_t);

/// Paper Eq. 26: m = <l^2> d / (18 V_p), given <l^2>/d^2 and V_p/d^3.
double emt_m(double mean_l2_over_d2, double vp_over_d3);
/// Eq. 26 for touching spheres (l = d, V_p = pi d^3 / 6): m = 1 / (3 pi).
double emt_m_spheres();

/// Full reduced EMT stiffness tensor (Voigt, over n_c <l^2> k_n) by numerical
/// angular integration of Eqs. 18-19 over Eq. 10 with GSL adaptive quadrature.
/// Used to check the closed forms; abs/rel tolerances passed to GSL.
Voigt6 emt_voigt_by_quadrature(double alpha_t, double a_c, double tol = 1e-11);

}  // namespace polyelastic
