#pragma once
// Shared fixtures of the inverse tests: the paper's Table 1 dodecahedra row.
#include "polyelastic/inverse/inverse.hpp"

namespace polyelastic::test {

inline Calibration dodecahedra_calibration() {
  // Paper Table 1, "Simulation (dodecahedra)", alpha_t = 0.8.
  Calibration c;
  c.shape = "dodecahedron";
  c.alpha_t = 0.8;
  c.params.n = -0.378;
  c.params.m = 0.145;
  c.params.r = TIModuli{2.617, 2.542, 0.225, 0.213, 1.132, 1.234};
  c.params.s = TIModuli{4.151, -3.258, 0.387, 0.100, -1.694, 0.500};
  c.published = true;
  return c;
}

/// Exact model moduli at (x, a_c) for the six TI moduli (and K if asked), at
/// friction mu (Eq. 29'; no effect without a friction slope).
inline Measurement exact_measurement(const ModelParameters& p, double x, double a, bool with_k = false,
                                     double mu = 0.0) {
  Measurement m;
  m.id = "exact";
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    m.set(id, p.modulus(id, x, a, mu));
  }
  if (with_k) m.set(Modulus::K, p.bulk(x));
  return m;
}

}  // namespace polyelastic::test
