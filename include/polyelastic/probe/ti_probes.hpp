#pragma once
// Transversely isotropic (TI) moduli from the paper's two stress-controlled
// axial probes (paper Sect. 4, Eqs. 4-5), and the Eq. 6 symmetry residual
// about each of the three cell axes.
//
// The paper's scheme (axis 1 = z, axes 2, 3 = x, y; voigt.hpp conventions):
//  - probe 1 (Eq. 4): a small axial strain on axis 1 (z) with the stresses on
//    the two lateral axes held (delta sigma_xx = delta sigma_yy = 0), together
//    with a shear in the 1-2 plane (zx) that gives C55 = delta sigma_zx /
//    gamma_zx (2 C55 eps_12 = delta sigma_12 with tensor eps_12 = gamma / 2);
//  - probe 2 (Eq. 5): a small axial strain on axis 2 with the stresses on
//    axes 1 and 3 held, together with a shear in the 2-3 plane that gives
//    C44 = delta sigma_23 / gamma_23.
// The paper writes "along y" for probe 2 but labels its strain eps'_22, i.e.
// axis 2, which is x in this project's convention; by TI symmetry the two
// transverse axes are equivalent, so axis 2 = x is used.
//
// From the three normal rows of each probe,
//     d sigma_zz = C11 e_zz + C12 (e_xx + e_yy)
//     d sigma_xx = C12 e_zz + C22 e_xx + C23 e_yy
//     d sigma_yy = C12 e_zz + C23 e_xx + C22 e_yy,
// with the MEASURED strain and stress increments (the held stresses are then
// ~0, but whatever the servo left is used rather than assumed zero), the four
// unknowns C11, C12, C22, C23 are found by least squares over the six rows.
// This is Eqs. 4-5 without the approximation e_22 = e_33 of Eq. 4 (which makes
// two of its rows identical; the paper counts 7 equations, 5 normal + 2 shear,
// for 5 independent moduli). The six moduli are independent; Eq. 6
// (C22 - C23 = 2 C44) is then a check on the measurement, as in the paper.
#include <array>

#include <Eigen/Core>

#include "polyelastic/elasticity/voigt.hpp"

namespace polyelastic::probe {

using Voigt6Vector = Eigen::Matrix<double, 6, 1>;

/// One stress-controlled probe: the homogeneous strain increment (Voigt,
/// engineering shear, tension positive) and the stress increment (Voigt,
/// tension positive) it produced, both relative to a reference state.
struct AxialProbe {
  int axis = kZZ;    ///< imposed normal axis (kZZ for probe 1, kXX for probe 2)
  int shear = kZX;   ///< imposed shear component (kZX for probe 1, kXY for probe 2)
  Voigt6Vector strain = Voigt6Vector::Zero();
  Voigt6Vector stress = Voigt6Vector::Zero();
};

struct AxialProbeFit {
  TIModuli ti;             ///< C11 C22 C12 C23 from the least squares, C44 C55 from the shears
  double rms_residual = 0; ///< rms of the six normal-row residuals / rms of the stress increments
};

/// Eqs. 4-5 by least squares (see the file comment). `p1` must impose kZZ with
/// shear kZX, `p2` kXX with shear kXY; throws ConfigError otherwise, or if the
/// strains give a rank-deficient system (e.g. zero increments).
AxialProbeFit ti_from_axial_probes(const AxialProbe& p1, const AxialProbe& p2);

/// What the probe `axis`/`shear` measures on a medium of stiffness C (tension
/// positive): axial strain -delta (compressive, as in the paper) and shear
/// strain +delta imposed, the two other normal stresses held at zero, the
/// other shear strains held at zero (the cell is not sheared there). Exact for
/// any C, TI or not: feeding two of these to ti_from_axial_probes gives what
/// the paper's scheme reports for C, to compare with a dynamic measurement.
AxialProbe predict_axial_probe(const Voigt6& C, int axis, int shear, double delta);

/// Eqs. 4-5 applied to the stiffness C (the two predicted probes above).
AxialProbeFit ti_axial_probes_of(const Voigt6& C, double delta = 1e-7);

/// Eq. 6 residual (C22 - C23 - 2 C44) / C44 with the TI axis 1 along x, y and
/// z in turn (index 0, 1, 2): about axis a, with b, c the other two,
/// ((C_bbbb + C_cccc)/2 - C_bbcc - 2 C_bcbc) / C_bcbc. Index 2 equals
/// ti_entries(C).sym_residual(). At an isotropic state all three vanish in
/// the mean; their spread over axes and samples is the finite-size noise.
std::array<double, 3> sym_residual_axes(const Voigt6& C);

}  // namespace polyelastic::probe
