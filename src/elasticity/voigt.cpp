#include "polyelastic/elasticity/voigt.hpp"

#include <cmath>

#include "polyelastic/common/error.hpp"

namespace polyelastic {

Modulus modulus_from_name(const std::string& n) {
  for (std::size_t i = 0; i < kNumModuli; ++i)
    if (n == kModulusNames[i]) return static_cast<Modulus>(i);
  throw ConfigError("unknown modulus '" + n + "' (expected one of C11 C22 C12 C23 C44 C55 K)");
}

double TIModuli::get(Modulus m) const {
  switch (m) {
    case Modulus::C11: return C11;
    case Modulus::C22: return C22;
    case Modulus::C12: return C12;
    case Modulus::C23: return C23;
    case Modulus::C44: return C44;
    case Modulus::C55: return C55;
    case Modulus::K: return K();
  }
  return 0.0;
}

void TIModuli::set(Modulus m, double v) {
  switch (m) {
    case Modulus::C11: C11 = v; return;
    case Modulus::C22: C22 = v; return;
    case Modulus::C12: C12 = v; return;
    case Modulus::C23: C23 = v; return;
    case Modulus::C44: C44 = v; return;
    case Modulus::C55: C55 = v; return;
    case Modulus::K: throw ConfigError("K is derived from C11..C23 (Eq. 23) and cannot be set");
  }
}

TIModuli TIModuli::from_array(const std::array<double, kNumTIModuli>& a) {
  return TIModuli{a[0], a[1], a[2], a[3], a[4], a[5]};
}

Voigt6 to_voigt(const TIModuli& t) {
  Voigt6 v = Voigt6::Zero();
  v(kZZ, kZZ) = t.C11;
  v(kXX, kXX) = v(kYY, kYY) = t.C22;
  v(kZZ, kXX) = v(kXX, kZZ) = v(kZZ, kYY) = v(kYY, kZZ) = t.C12;
  v(kXX, kYY) = v(kYY, kXX) = t.C23;
  v(kXY, kXY) = t.C44;
  v(kYZ, kYZ) = v(kZX, kZX) = t.C55;
  return v;
}

TIModuli ti_entries(const Voigt6& v) {
  TIModuli t;
  t.C11 = v(kZZ, kZZ);
  t.C22 = 0.5 * (v(kXX, kXX) + v(kYY, kYY));
  t.C12 = 0.25 * (v(kZZ, kXX) + v(kXX, kZZ) + v(kZZ, kYY) + v(kYY, kZZ));
  t.C23 = 0.5 * (v(kXX, kYY) + v(kYY, kXX));
  t.C44 = v(kXY, kXY);
  t.C55 = 0.5 * (v(kYZ, kYZ) + v(kZX, kZX));
  return t;
}

namespace {

// Voigt index of the tensor index pair (i, j).
constexpr int kPair[3][3] = {{kXX, kXY, kZX}, {kXY, kYY, kYZ}, {kZX, kYZ, kZZ}};

}  // namespace

Voigt6 rotate(const Voigt6& v, const Eigen::Matrix3d& R) {
  // C'_ijkl = R_ia R_jb R_kc R_ld C_abcd, done as four successive one-index
  // contractions (3^5 operations each) rather than the 3^8 direct sum.
  double c[3][3][3][3], t[3][3][3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) c[i][j][k][l] = v(kPair[i][j], kPair[k][l]);
  for (int pass = 0; pass < 4; ++pass) {
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k)
          for (int l = 0; l < 3; ++l) {
            double s = 0;
            // contract the first index with R, then cycle the indices so that
            // after four passes every index has been rotated once.
            for (int a = 0; a < 3; ++a) s += R(i, a) * c[a][j][k][l];
            t[j][k][l][i] = s;
          }
    std::copy(&t[0][0][0][0], &t[0][0][0][0] + 81, &c[0][0][0][0]);
  }
  Voigt6 out;
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j)
      for (int k = 0; k < 3; ++k)
        for (int l = k; l < 3; ++l) out(kPair[i][j], kPair[k][l]) = c[i][j][k][l];
  return out;
}

Voigt6 ti_rotational_average(const Voigt6& v) {
  constexpr int kAngles = 8;
  Voigt6 sum = Voigt6::Zero();
  for (int a = 0; a < kAngles; ++a) {
    const double th = 2.0 * M_PI * a / kAngles;
    Eigen::Matrix3d R;
    R << std::cos(th), -std::sin(th), 0, std::sin(th), std::cos(th), 0, 0, 0, 1;
    sum += rotate(v, R);
  }
  return sum / kAngles;
}

double asymmetry(const Voigt6& v) {
  const double scale = v.cwiseAbs().maxCoeff();
  if (scale == 0.0) return 0.0;
  return (v - v.transpose()).cwiseAbs().maxCoeff() / scale;
}

}  // namespace polyelastic
