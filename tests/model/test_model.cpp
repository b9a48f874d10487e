#include <cmath>
#include <limits>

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
  EXPECT_DOUBLE_EQ(p.modulus(Modulus::K, x, a, 0.0), -0.378 + 0.145 * x);
  EXPECT_DOUBLE_EQ(p.modulus(Modulus::C11, x, a, 0.0), (-0.378 + 0.145 * x) * (2.617 + 4.151 * a));
  EXPECT_DOUBLE_EQ(p.moduli(x, a, 0.0).C44, (-0.378 + 0.145 * x) * (1.132 - 1.694 * a));
  EXPECT_NEAR(p.unjamming_phi_zc(), 2.6069, 1e-4);  // paper: "~2.6 for polyhedra"
}

TEST(Model, GradientsMatchFiniteDifferences) {
  const auto p = dodecahedra();
  const double x = 6.0, a = 0.3, h = 1e-6;
  for (std::size_t i = 0; i < kNumModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    const Eigen::Vector2d g = p.gradient_state(id, x, a, 0.0);
    EXPECT_NEAR(g[0], (p.modulus(id, x + h, a, 0.0) - p.modulus(id, x - h, a, 0.0)) / (2 * h), 1e-7);
    EXPECT_NEAR(g[1], (p.modulus(id, x, a + h, 0.0) - p.modulus(id, x, a - h, 0.0)) / (2 * h), 1e-7);
    const ParameterVector gp = p.gradient_parameters(id, x, a, 0.0);
    const ParameterVector v = p.to_vector();
    for (int k = 0; k < kNumModelParameters; ++k) {
      ParameterVector vp = v, vm = v;
      vp[k] += h;
      vm[k] -= h;
      const double fd = (ModelParameters::from_vector(vp).modulus(id, x, a, 0.0) -
                         ModelParameters::from_vector(vm).modulus(id, x, a, 0.0)) / (2 * h);
      EXPECT_NEAR(gp[k], fd, 1e-7) << name(id) << " " << parameter_names()[k];
    }
  }
}

// Eq. 29': s_ij + t_ij mu in place of s_ij; Eq. 29 itself when t = 0, whatever
// mu (also an unknown one), and the gradients carry t's column K a mu.
TEST(Model, FrictionSlopeIsEq29WithTheSlopeAtTheFriction) {
  ModelParameters p = dodecahedra();
  EXPECT_FALSE(p.friction_dependent());
  const double x = 6.5, a = 0.3, mu = 0.25, h = 1e-6;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t i = 0; i < kNumModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    EXPECT_EQ(p.modulus(id, x, a, nan), p.modulus(id, x, a, 0.0)) << name(id);
    const ParameterVector g = p.gradient_parameters(id, x, a, nan);
    for (int k = 0; k < kNumModelParameters; ++k) EXPECT_TRUE(std::isfinite(g[k])) << parameter_names()[k];
  }
  p.t = TIModuli{4.4, -3.7, 1.7, -0.03, -1.7, -1.1};
  EXPECT_TRUE(p.friction_dependent());
  EXPECT_DOUBLE_EQ(p.modulus(Modulus::C22, x, a, mu), (-0.378 + 0.145 * x) * (2.542 + (-3.258 - 3.7 * mu) * a));
  EXPECT_DOUBLE_EQ(p.modulus(Modulus::K, x, a, mu), -0.378 + 0.145 * x);  // Eq. 27: no slope of its own
  for (std::size_t i = 0; i < kNumModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    const Eigen::Vector2d gs = p.gradient_state(id, x, a, mu);
    EXPECT_NEAR(gs[1], (p.modulus(id, x, a + h, mu) - p.modulus(id, x, a - h, mu)) / (2 * h), 1e-7);
    const ParameterVector gp = p.gradient_parameters(id, x, a, mu);
    const ParameterVector v = p.to_vector();
    for (int k = 0; k < kNumModelParameters; ++k) {
      ParameterVector vp = v, vm = v;
      vp[k] += h;
      vm[k] -= h;
      const double fd = (ModelParameters::from_vector(vp).modulus(id, x, a, mu) -
                         ModelParameters::from_vector(vm).modulus(id, x, a, mu)) / (2 * h);
      EXPECT_NEAR(gp[k], fd, 1e-7) << name(id) << " " << parameter_names()[k];
    }
  }
  EXPECT_EQ(t_index(Modulus::C11), kNumEq29Parameters);
  EXPECT_EQ(parameter_names()[t_index(Modulus::C55)], "t_C55");
  EXPECT_THROW(t_index(Modulus::K), ConfigError);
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
