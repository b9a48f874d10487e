#include <gtest/gtest.h>

#include "polyelastic/common/error.hpp"
#include "polyelastic/model/model.hpp"

using namespace polyelastic;

namespace {
ModelParameters dodecahedra() {
  // Paper Table 1, "Simulation (dodecahedra)".
  ModelParameters p;
  p.n = -0.378;
  p.m = 0.145;
  p.r = TIModuli{2.617, 2.542, 0.225, 0.213, 1.132, 1.234};
  p.s = TIModuli{4.151, -3.258, 0.387, 0.100, -1.694, 0.500};
  return p;
}
}  // namespace

TEST(Model, Eq29Values) {
  const auto p = dodecahedra();
  const double x = 7.5, a = 0.2;
  EXPECT_DOUBLE_EQ(p.modulus(Modulus::K, x, a), -0.378 + 0.145 * x);
  EXPECT_DOUBLE_EQ(p.modulus(Modulus::C11, x, a), (-0.378 + 0.145 * x) * (2.617 + 4.151 * a));
  EXPECT_DOUBLE_EQ(p.moduli(x, a).C44, (-0.378 + 0.145 * x) * (1.132 - 1.694 * a));
  EXPECT_NEAR(p.unjamming_phi_zc(), 2.6069, 1e-4);  // paper: "~2.6 for polyhedra"
}

TEST(Model, GradientsMatchFiniteDifferences) {
  const auto p = dodecahedra();
  const double x = 6.0, a = 0.3, h = 1e-6;
  for (std::size_t i = 0; i < kNumModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    const Eigen::Vector2d g = p.gradient_state(id, x, a);
    EXPECT_NEAR(g[0], (p.modulus(id, x + h, a) - p.modulus(id, x - h, a)) / (2 * h), 1e-7);
    EXPECT_NEAR(g[1], (p.modulus(id, x, a + h) - p.modulus(id, x, a - h)) / (2 * h), 1e-7);
    const ParameterVector gp = p.gradient_parameters(id, x, a);
    const ParameterVector v = p.to_vector();
    for (int k = 0; k < kNumModelParameters; ++k) {
      ParameterVector vp = v, vm = v;
      vp[k] += h;
      vm[k] -= h;
      const double fd = (ModelParameters::from_vector(vp).modulus(id, x, a) -
                         ModelParameters::from_vector(vm).modulus(id, x, a)) / (2 * h);
      EXPECT_NEAR(gp[k], fd, 1e-7) << name(id) << " " << parameter_names()[k];
    }
  }
}

TEST(Model, VectorRoundTrip) {
  const auto p = dodecahedra();
  const auto q = ModelParameters::from_vector(p.to_vector());
  EXPECT_EQ(q.to_vector(), p.to_vector());
  EXPECT_EQ(parameter_names()[r_index(Modulus::C23)], "r_C23");
  EXPECT_EQ(parameter_names()[s_index(Modulus::C55)], "s_C55");
  EXPECT_THROW(r_index(Modulus::K), ConfigError);
  EXPECT_THROW(s_index(Modulus::K), ConfigError);
}
