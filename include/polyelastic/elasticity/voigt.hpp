#pragma once
// Voigt matrices and transversely isotropic (TI) moduli.
//
// Conventions (DESIGN.md, held everywhere):
//  - Voigt order xx yy zz yz zx xy (indices 0..5) with engineering shear strains,
//    so sigma_yz = V(3,3) * gamma_yz and V(3,3) = C_yzyz  (paper Eq. 3).
//  - TI axis 1 is the compression axis z; axes 2, 3 are x, y. Hence
//      C11 = C_zzzz, C22 = C_xxxx = C_yyyy, C12 = C_zzxx, C23 = C_xxyy,
//      C44 = C_xyxy (shear in the 2-3 plane), C55 = C_zxzx = C_yzyz.
//  - Compressive stress and strain positive (signs cancel in a stiffness).
#include <array>
#include <cstddef>
#include <string>

#include <Eigen/Core>

namespace polyelastic {

using Voigt6 = Eigen::Matrix<double, 6, 6>;

enum VoigtIndex : int { kXX = 0, kYY = 1, kZZ = 2, kYZ = 3, kZX = 4, kXY = 5 };

/// The seven moduli the project reports, in this fixed order everywhere
/// (files, fits, inversions): C11 C22 C12 C23 C44 C55 K.
enum class Modulus : int { C11 = 0, C22, C12, C23, C44, C55, K };
inline constexpr std::size_t kNumTIModuli = 6;  ///< C11..C55 (K excluded)
inline constexpr std::size_t kNumModuli = 7;    ///< with K
inline constexpr std::array<const char*, kNumModuli> kModulusNames = {
    "C11", "C22", "C12", "C23", "C44", "C55", "K"};
/// "C11" -> Modulus::C11 ...; throws ConfigError for an unknown name.
Modulus modulus_from_name(const std::string& name);
inline const char* name(Modulus m) { return kModulusNames[static_cast<std::size_t>(m)]; }

/// The six TI moduli about z (axis 1 = z). Five are independent in exact TI
/// symmetry (C22 - C23 = 2 C44, Eq. 6); all six are kept because measurements
/// and probes give them separately and the Eq. 6 residual is a quality check.
struct TIModuli {
  double C11 = 0, C22 = 0, C12 = 0, C23 = 0, C44 = 0, C55 = 0;

  /// Bulk modulus, paper Eq. 23: K = (C11 + 4 C12 + 2 C22 + 2 C23) / 9.
  double K() const { return (C11 + 4.0 * C12 + 2.0 * C22 + 2.0 * C23) / 9.0; }
  /// Eq. 6 residual relative to C44: (C22 - C23 - 2 C44) / C44.
  double sym_residual() const { return (C22 - C23 - 2.0 * C44) / C44; }
  /// Value by id (K computed by Eq. 23).
  double get(Modulus m) const;
  void set(Modulus m, double v);  ///< C11..C55 only; K is derived
  std::array<double, kNumTIModuli> as_array() const { return {C11, C22, C12, C23, C44, C55}; }
  static TIModuli from_array(const std::array<double, kNumTIModuli>& a);
};

/// Full 6x6 Voigt matrix of an exactly TI medium about z.
Voigt6 to_voigt(const TIModuli& t);

/// Reads the TI moduli off a general Voigt matrix by averaging the entries that
/// TI symmetry makes equal (C22 from xx,xx and yy,yy; C12 from the four zz-xx,
/// zz-yy entries; C23 from xx,yy; C44 from xy,xy; C55 from yz,yz and zx,zx).
/// This is what the paper's probes measure: the six values stay independent and
/// sym_residual() tells how far the medium is from TI.
TIModuli ti_entries(const Voigt6& v);

/// Orthogonal projection onto TI symmetry: the average of the stiffness tensor
/// over all rotations about z (exact with 8 equally spaced angles, as the
/// rotated entries are trigonometric polynomials of degree <= 4). The result
/// satisfies Eq. 6 exactly.
Voigt6 ti_rotational_average(const Voigt6& v);

/// Rotates a Voigt stiffness by the rotation matrix R (C'_ijkl = R_ia R_jb R_kc R_ld C_abcd).
Voigt6 rotate(const Voigt6& v, const Eigen::Matrix3d& R);

/// Largest relative asymmetry |V - V^T|_max / |V|_max (major symmetry check).
double asymmetry(const Voigt6& v);

}  // namespace polyelastic
