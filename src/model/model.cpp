#include "polyelastic/model/model.hpp"

#include <cmath>

#include "polyelastic/common/error.hpp"

namespace polyelastic {

const std::array<std::string, kNumModelParameters>& parameter_names() {
  static const std::array<std::string, kNumModelParameters> names = {
      "n",     "m",     "r_C11", "r_C22", "r_C12", "r_C23", "r_C44",
      "r_C55", "s_C11", "s_C22", "s_C12", "s_C23", "s_C44", "s_C55",
      "t_C11", "t_C22", "t_C12", "t_C23", "t_C44", "t_C55"};
  return names;
}

// K has no r, s of its own (r_K = 1, s_K = 0 fix the gauge, Eq. 27): asking
// for them is a programming error, refused rather than aliased to s_C11.
int r_index(Modulus m) {
  if (m == Modulus::K) throw ConfigError("r_index: K has r = 1 by definition, no parameter");
  return 2 + static_cast<int>(m);
}
int s_index(Modulus m) {
  if (m == Modulus::K) throw ConfigError("s_index: K has s = 0 by definition, no parameter");
  return 2 + static_cast<int>(kNumTIModuli) + static_cast<int>(m);
}
int t_index(Modulus m) {
  if (m == Modulus::K) throw ConfigError("t_index: K has t = 0 by definition, no parameter");
  return 2 + 2 * static_cast<int>(kNumTIModuli) + static_cast<int>(m);
}

ParameterVector ModelParameters::to_vector() const {
  ParameterVector p;
  p[kIndexN] = n;
  p[kIndexM] = m;
  const auto ra = r.as_array(), sa = s.as_array(), ta = t.as_array();
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    p[2 + i] = ra[i];
    p[2 + kNumTIModuli + i] = sa[i];
    p[2 + 2 * kNumTIModuli + i] = ta[i];
  }
  return p;
}

ModelParameters ModelParameters::from_vector(const ParameterVector& p) {
  ModelParameters mp;
  mp.n = p[kIndexN];
  mp.m = p[kIndexM];
  std::array<double, kNumTIModuli> ra{}, sa{}, ta{};
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    ra[i] = p[2 + i];
    sa[i] = p[2 + kNumTIModuli + i];
    ta[i] = p[2 + 2 * kNumTIModuli + i];
  }
  mp.r = TIModuli::from_array(ra);
  mp.s = TIModuli::from_array(sa);
  mp.t = TIModuli::from_array(ta);
  return mp;
}

bool ModelParameters::friction_dependent() const {
  for (double v : t.as_array())
    if (v != 0.0) return true;
  return false;
}

double ModelParameters::modulus(Modulus id, double x, double a, double mu) const {
  if (id == Modulus::K) return bulk(x);                               // Eq. 27
  return eq29(n, m, r.get(id), anisotropy_slope(id, mu), x, a);       // Eq. 29 (29')
}

TIModuli ModelParameters::moduli(double x, double a, double mu) const {
  TIModuli c;
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    c.set(id, modulus(id, x, a, mu));
  }
  return c;
}

Eigen::Vector2d ModelParameters::gradient_state(Modulus id, double x, double a, double mu) const {
  if (id == Modulus::K) return {m, 0.0};
  const double rr = r.get(id), ss = anisotropy_slope(id, mu);
  return {m * (rr + ss * a), bulk(x) * ss};
}

ParameterVector ModelParameters::gradient_parameters(Modulus id, double x, double a, double mu) const {
  ParameterVector g = ParameterVector::Zero();
  if (id == Modulus::K) {
    g[kIndexN] = 1.0;
    g[kIndexM] = x;
    return g;
  }
  const double aniso = r.get(id) + anisotropy_slope(id, mu) * a;
  g[kIndexN] = aniso;
  g[kIndexM] = x * aniso;
  g[r_index(id)] = bulk(x);
  g[s_index(id)] = bulk(x) * a;
  // An unknown mu (NaN, allowed when t = 0) has no friction-slope column: the
  // covariance of a calibration without t is zero there, and 0 x NaN is not 0.
  g[t_index(id)] = std::isfinite(mu) ? bulk(x) * a * mu : 0.0;
  return g;
}

}  // namespace polyelastic
