#pragma once
// The macro-elasticity model of paper Eq. 29,
//   C_ij = E* (n + m x) (r_ij + s_ij a_c),   x = Phi Z_c,
// with K = E* (n + m x) as the gauge (r_K = 1, s_K = 0; Eq. 27).
// Everything here is over E*: callers normalize measured moduli first.
#include <array>
#include <string>

#include <Eigen/Core>

#include "polyelastic/elasticity/voigt.hpp"

namespace polyelastic {

/// Number of model parameters: n, m, r_C11..r_C55, s_C11..s_C55.
inline constexpr int kNumModelParameters = 14;
using ParameterVector = Eigen::Matrix<double, kNumModelParameters, 1>;

/// Parameter names in vector order, also the order of covariance matrices in
/// calibration files: n m r_C11 r_C22 r_C12 r_C23 r_C44 r_C55 s_C11 ... s_C55.
const std::array<std::string, kNumModelParameters>& parameter_names();
/// Index in ParameterVector of r_ij / s_ij of a TI modulus (not K).
int r_index(Modulus m);
int s_index(Modulus m);
inline constexpr int kIndexN = 0;
inline constexpr int kIndexM = 1;

struct ModelParameters {
  double n = 0;  ///< intercept of K/E* in Phi Z_c (Eq. 27), negative in DEM
  double m = 0;  ///< slope of K/E* in Phi Z_c (Eq. 27; EMT: Eq. 26)
  TIModuli r;    ///< r_ij, Eq. 28
  TIModuli s;    ///< s_ij, Eq. 28

  ParameterVector to_vector() const;
  static ModelParameters from_vector(const ParameterVector& p);

  /// Isotropic part K/E* = n + m x (Eq. 27).
  double bulk(double phi_zc) const { return n + m * phi_zc; }
  /// One modulus over E* by Eq. 29 (K by Eq. 27).
  double modulus(Modulus id, double phi_zc, double a_c) const;
  /// All six TI moduli over E* by Eq. 29.
  TIModuli moduli(double phi_zc, double a_c) const;
  /// d modulus / d(phi_zc) and d modulus / d(a_c).
  Eigen::Vector2d gradient_state(Modulus id, double phi_zc, double a_c) const;
  /// d modulus / d(parameters), in ParameterVector order.
  ParameterVector gradient_parameters(Modulus id, double phi_zc, double a_c) const;
  /// Value of x = Phi Z_c where K vanishes (-n/m): the unjamming point of Sect. 6.2.
  double unjamming_phi_zc() const { return -n / m; }
};

/// Generic Eq. 29 in any scalar type (double or ceres::Jet), for cost functors.
/// r and s are the r_ij, s_ij of the modulus; for K pass r = 1, s = 0.
template <typename T>
T eq29(const T& n, const T& m, const T& r, const T& s, const T& phi_zc, const T& a_c) {
  return (n + m * phi_zc) * (r + s * a_c);
}

}  // namespace polyelastic
