#include "polyelastic/probe/ti_probes.hpp"

#include <cmath>

#include <Eigen/LU>
#include <Eigen/QR>

#include "polyelastic/common/error.hpp"

namespace polyelastic::probe {

AxialProbeFit ti_from_axial_probes(const AxialProbe& p1, const AxialProbe& p2) {
  if (p1.axis != kZZ || p1.shear != kZX || p2.axis != kXX || p2.shear != kXY)
    throw ConfigError(
        "Eqs. 4-5 need probe 1 along z with the zx shear and probe 2 along x with the xy shear");
  // Unknowns x = (C11, C12, C22, C23); three normal rows per probe.
  Eigen::Matrix<double, 6, 4> M = Eigen::Matrix<double, 6, 4>::Zero();
  Eigen::Matrix<double, 6, 1> b;
  const AxialProbe* p[2] = {&p1, &p2};
  for (int k = 0; k < 2; ++k) {
    const Voigt6Vector& e = p[k]->strain;
    const Voigt6Vector& s = p[k]->stress;
    const int r = 3 * k;
    M.row(r) << e[kZZ], e[kXX] + e[kYY], 0, 0;       // sigma_zz
    M.row(r + 1) << 0, e[kZZ], e[kXX], e[kYY];       // sigma_xx
    M.row(r + 2) << 0, e[kZZ], e[kYY], e[kXX];       // sigma_yy
    b[r] = s[kZZ];
    b[r + 1] = s[kXX];
    b[r + 2] = s[kYY];
  }
  const Eigen::ColPivHouseholderQR<Eigen::Matrix<double, 6, 4>> qr(M);
  if (qr.rank() < 4)
    throw ConfigError("Eqs. 4-5: the probe strains do not determine C11, C12, C22, C23 (rank " +
                      std::to_string(qr.rank()) + " of 4)");
  if (p1.strain[kZX] == 0 || p2.strain[kXY] == 0)
    throw ConfigError("Eqs. 4-5: the probes carry no shear strain (C44, C55 undetermined)");
  const Eigen::Vector4d x = qr.solve(b);
  AxialProbeFit fit;
  fit.ti.C11 = x[0];
  fit.ti.C12 = x[1];
  fit.ti.C22 = x[2];
  fit.ti.C23 = x[3];
  // Eq. 4 second row and Eq. 5 second row: 2 C eps_tensor = C gamma.
  fit.ti.C55 = p1.stress[kZX] / p1.strain[kZX];
  fit.ti.C44 = p2.stress[kXY] / p2.strain[kXY];
  const double bn = b.norm();
  fit.rms_residual = bn > 0 ? (M * x - b).norm() / bn : 0.0;
  return fit;
}

AxialProbe predict_axial_probe(const Voigt6& C, int axis, int shear, double delta) {
  if (axis < 0 || axis > 2 || shear < 3 || shear > 5)
    throw ConfigError("predict_axial_probe: axis must be a normal and shear a shear Voigt index");
  AxialProbe p;
  p.axis = axis;
  p.shear = shear;
  Voigt6Vector e = Voigt6Vector::Zero();
  e[axis] = -delta;  // compressive, as in the paper
  e[shear] = delta;
  int h[2], n = 0;
  for (int k = 0; k < 3; ++k)
    if (k != axis) h[n++] = k;
  // Held normal stresses vanish: C_hh e_h = -(C e_imposed)_h.
  const Voigt6Vector s0 = C * e;
  Eigen::Matrix2d Chh;
  Chh << C(h[0], h[0]), C(h[0], h[1]), C(h[1], h[0]), C(h[1], h[1]);
  const Eigen::Vector2d eh = Chh.partialPivLu().solve(-Eigen::Vector2d(s0[h[0]], s0[h[1]]));
  e[h[0]] = eh[0];
  e[h[1]] = eh[1];
  p.strain = e;
  p.stress = C * e;
  return p;
}

AxialProbeFit ti_axial_probes_of(const Voigt6& C, double delta) {
  return ti_from_axial_probes(predict_axial_probe(C, kZZ, kZX, delta),
                              predict_axial_probe(C, kXX, kXY, delta));
}

std::array<double, 3> sym_residual_axes(const Voigt6& C) {
  // About axis a the transverse plane is (b, c) and its shear the Voigt index
  // of the pair (b, c): x -> (y, z) yz, y -> (z, x) zx, z -> (x, y) xy.
  const int b[3] = {kYY, kZZ, kXX}, c[3] = {kZZ, kXX, kYY}, s[3] = {kYZ, kZX, kXY};
  std::array<double, 3> r{};
  for (int a = 0; a < 3; ++a) {
    const double c22 = 0.5 * (C(b[a], b[a]) + C(c[a], c[a]));
    const double c23 = 0.5 * (C(b[a], c[a]) + C(c[a], b[a]));
    const double c44 = C(s[a], s[a]);
    r[a] = (c22 - c23 - 2.0 * c44) / c44;
  }
  return r;
}

}  // namespace polyelastic::probe
