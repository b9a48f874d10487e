#pragma once
// The macro-elasticity model of paper Eq. 29,
//   C_ij = E* (n + m x) (r_ij + s_ij a_c),   x = Phi Z_c,
// with K = E* (n + m x) as the gauge (r_K = 1, s_K = 0; Eq. 27).
// Everything here is over E*: callers normalize measured moduli first.
//
// Friction slope (not in the paper; docs/calibrate.md, "A friction slope of
// the anisotropy"). The paper finds n, m, r_ij, s_ij independent of the
// interparticle friction mu. At our precision s_ij is not: the slope of
// C_ij / K against a_c grows with mu (N = 150 dodecahedra: s_C22 -1.15 at
// mu 0.1, -2.00 at 0.4, standard errors 0.02-0.06). The optional t_ij make it
// linear in mu,
//   C_ij = E* (n + m x) (r_ij + (s_ij + t_ij mu) a_c),            (Eq. 29')
// which is Eq. 29 whenever t = 0 (the default, and every published row), so
// every evaluation takes the state's mu explicitly: a friction-dependent
// calibration can never be evaluated without one.
#include <array>
#include <string>

#include <Eigen/Core>

#include "polyelastic/elasticity/voigt.hpp"

namespace polyelastic {

/// Number of model parameters: n, m, r_C11..r_C55, s_C11..s_C55, t_C11..t_C55.
inline constexpr int kNumModelParameters = 20;
/// The parameters of Eq. 29 proper (n, m, r, s): the first 14 of the vector.
inline constexpr int kNumEq29Parameters = 14;
using ParameterVector = Eigen::Matrix<double, kNumModelParameters, 1>;

/// Parameter names in vector order, also the order of covariance matrices in
/// calibration files: n m r_C11 r_C22 r_C12 r_C23 r_C44 r_C55 s_C11 ... s_C55
/// t_C11 ... t_C55 (files of calibrations without a friction slope store the
/// first 14 only).
const std::array<std::string, kNumModelParameters>& parameter_names();
/// Index in ParameterVector of r_ij / s_ij / t_ij of a TI modulus (not K).
int r_index(Modulus m);
int s_index(Modulus m);
int t_index(Modulus m);
inline constexpr int kIndexN = 0;
inline constexpr int kIndexM = 1;

struct ModelParameters {
  double n = 0;  ///< intercept of K/E* in Phi Z_c (Eq. 27), negative in DEM
  double m = 0;  ///< slope of K/E* in Phi Z_c (Eq. 27; EMT: Eq. 26)
  TIModuli r;    ///< r_ij, Eq. 28
  TIModuli s;    ///< s_ij, Eq. 28 (at mu = 0 when t != 0)
  TIModuli t;    ///< t_ij, the friction slope of s_ij (Eq. 29'); all 0 = Eq. 29

  ParameterVector to_vector() const;
  static ModelParameters from_vector(const ParameterVector& p);

  /// Some t_ij != 0: the moduli depend on the friction at fixed (Phi Z_c, a_c).
  bool friction_dependent() const;
  /// The slope of C_ij / K in a_c at friction mu: s_ij + t_ij mu (Eq. 29').
  /// Where t_ij = 0 it is s_ij whatever mu, also an unknown (NaN) one.
  double anisotropy_slope(Modulus id, double mu) const {
    const double tt = t.get(id);
    return tt == 0.0 ? s.get(id) : s.get(id) + tt * mu;
  }
  /// Isotropic part K/E* = n + m x (Eq. 27).
  double bulk(double phi_zc) const { return n + m * phi_zc; }
  /// One modulus over E* by Eq. 29' at friction mu (K by Eq. 27). With t = 0
  /// (Eq. 29) mu has no effect.
  double modulus(Modulus id, double phi_zc, double a_c, double mu) const;
  /// All six TI moduli over E* by Eq. 29'.
  TIModuli moduli(double phi_zc, double a_c, double mu) const;
  /// d modulus / d(phi_zc) and d modulus / d(a_c).
  Eigen::Vector2d gradient_state(Modulus id, double phi_zc, double a_c, double mu) const;
  /// d modulus / d(parameters), in ParameterVector order.
  ParameterVector gradient_parameters(Modulus id, double phi_zc, double a_c, double mu) const;
  /// Value of x = Phi Z_c where K vanishes (-n/m): the unjamming point of Sect. 6.2.
  double unjamming_phi_zc() const { return -n / m; }
};

/// Generic Eq. 29 in any scalar type (double or ceres::Jet), for cost functors.
/// r and s are the r_ij, s_ij of the modulus (Eq. 29': s_ij + t_ij mu); for K
/// pass r = 1, s = 0.
template <typename T>
T eq29(const T& n, const T& m, const T& r, const T& s, const T& phi_zc, const T& a_c) {
  return (n + m * phi_zc) * (r + s * a_c);
}

}  // namespace polyelastic
