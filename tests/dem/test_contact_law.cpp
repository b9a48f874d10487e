#include <gtest/gtest.h>

#include <cmath>

#include "polyelastic/dem/contact_law.hpp"
#include "polyelastic/dem/engine.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

TEST(ContactLaw, BetaFromRestitutionInvertsTheDampedOscillator) {
  for (double e : {0.1, 0.43, 0.5, 0.9, 1.0}) {
    const double b = restitution_to_beta(e);
    EXPECT_NEAR(std::exp(-M_PI * b / std::sqrt(1 - b * b)), e, 1e-14);
  }
}

// Head-on collision of two spheres with the engine, against the closed-form
// solution of m_eff delta'' = -(k delta + gamma delta') that ends when the
// normal force k delta + gamma delta' reaches zero (Eq. 1 forbids attraction):
// delta = v0/w e^{-zeta t} sin(w t), w = sqrt(w0^2 - zeta^2), and the force
// vanishes at w t_c = pi - atan(2 zeta w / (w0^2 - 2 zeta^2)).
TEST(ContactLaw, TwoParticleCollisionMatchesAnalyticSpringDashpot) {
  for (double e : {0.43, 0.7}) {
    EngineOptions opt;
    opt.restitution = e;
    opt.dt_fraction = 2e-4;
    opt.mu = 0;
    Scene s;
    s.cell = PeriodicCell::cubic(10.0);
    const double v0 = 0.05;
    s.particles.add({4.0, 5.0, 5.0}, 0.5, 1.0);
    s.particles.add({5.02, 5.0, 5.0}, 0.5, 1.0);
    s.particles.v[0] = 0.5 * v0;
    s.particles.v[3] = -0.5 * v0;
    Engine eng(s, opt);
    const double m = eng.particles().mass[0], meff = m / 2;
    const double beta = restitution_to_beta(e);
    const double gamma = 2 * beta * std::sqrt(meff * opt.kn);
    const double zeta = gamma / (2 * meff), w0sq = opt.kn / meff, w = std::sqrt(w0sq - zeta * zeta);
    const double tc = (M_PI - std::atan(2 * zeta * w / (w0sq - 2 * zeta * zeta))) / w;
    const double e_exact = -std::exp(-zeta * tc) * (std::cos(w * tc) - zeta / w * std::sin(w * tc));
    // Run until the spheres are in contact, time the force, then read the velocity.
    double t_on = -1, t_off = -1;
    for (int k = 0; k < 200000 && t_off < 0; ++k) {
      eng.run(1);
      const bool pressing = eng.contact_stress().trace() > 0;
      if (pressing && t_on < 0) t_on = eng.time() - 0.5 * eng.dt();
      if (!pressing && t_on >= 0) t_off = eng.time() - 0.5 * eng.dt();
    }
    ASSERT_GT(t_off, 0);
    const double vrel = eng.particles().v[3] - eng.particles().v[0];
    EXPECT_NEAR((t_off - t_on) / tc, 1.0, 1e-3) << "e = " << e;
    EXPECT_NEAR(vrel / v0, e_exact, 1e-3) << "e = " << e;
    // The cap makes the realised restitution larger than the uncapped e.
    EXPECT_GT(e_exact, e);
  }
}

TEST(ContactLaw, TangentialSpringThenCoulombCap) {
  LawParams p;
  p.kn = 1;
  p.kt = 0.8;
  p.mu = 0.3;
  p.dt = 0.01;
  ContactKinematics c{V3(0, 0, 1), 0.01, V3(0.1, 0, 0), 0.5};  // no normal velocity: f_n = k_n delta
  V3 xi;
  const double fn = p.kn * 0.01, cap = p.mu * fn;
  int k = 0;
  for (; k < 1000; ++k) {
    const ContactResult r = FrictionalLinear::force(c, p, xi);
    EXPECT_NEAR(r.fn, fn, 1e-15);
    const double ft = std::hypot(r.force.x, r.force.y);
    const double elastic = p.kt * 0.1 * p.dt * (k + 1);  // linear spring while sticking
    if (elastic <= cap) {
      EXPECT_FALSE(r.sliding);
      EXPECT_NEAR(ft, elastic, 1e-14);
      EXPECT_LT(r.force.x, 0);  // opposes the motion of j relative to i
    } else {
      EXPECT_TRUE(r.sliding);
      EXPECT_NEAR(ft, cap, 1e-15);
      EXPECT_NEAR(norm(xi), cap / p.kt, 1e-15);  // spring held at the limit
    }
  }
  // Reversing the motion unloads elastically from the cap: one step later
  // the force is below the cap by k_t v dt.
  c.vrel = V3(-0.1, 0, 0);
  const ContactResult r = FrictionalLinear::force(c, p, xi);
  EXPECT_FALSE(r.sliding);
  EXPECT_NEAR(-r.force.x, cap - p.kt * 0.1 * p.dt, 1e-14);
}

TEST(ContactLaw, HistoryRotatesIntoTheNewContactPlaneKeepingItsLength) {
  LawParams p;
  p.kn = 1;
  p.kt = 1;
  p.mu = 10;  // never sliding
  p.dt = 0;   // no new increment: only the rotation
  const V3 xi0(0.002, 0, 0);
  for (double theta : {0.01, 0.3, 1.0}) {
    // Pair rotated by theta about y: n = z -> (sin, 0, cos); xi follows R xi0.
    V3 xi = xi0;
    ContactKinematics c{V3(std::sin(theta), 0, std::cos(theta)), 0.01, V3(), 0.5};
    FrictionalLinear::force(c, p, xi);
    const V3 expect(0.002 * std::cos(theta), 0, -0.002 * std::sin(theta));
    EXPECT_NEAR(xi.x, expect.x, 1e-15);
    EXPECT_NEAR(xi.y, expect.y, 1e-15);
    EXPECT_NEAR(xi.z, expect.z, 1e-15);
    EXPECT_NEAR(dot(xi, c.n), 0.0, 1e-15);
  }
}

TEST(ContactLaw, FrictionlessKeepsNoHistoryAndNoTangentialForce) {
  static_assert(!FrictionlessLinear::kHistory);
  static_assert(sizeof(FrictionlessLinear::History) == 1);  // empty type
  LawParams p;
  p.kn = 1;
  p.damp = 0.5;
  FrictionlessLinear::History h;
  // Separating fast: damping would pull, Eq. 1 clips at zero.
  ContactKinematics c{V3(1, 0, 0), 0.001, V3(1, 0.5, 0), 0.5};
  ContactResult r = FrictionlessLinear::force(c, p, h);
  EXPECT_EQ(r.fn, 0.0);
  c.vrel = V3(-0.01, 0.5, 0);
  r = FrictionlessLinear::force(c, p, h);
  EXPECT_NEAR(r.fn, 0.001 + 0.5 * 0.5 * 0.01, 1e-15);
  EXPECT_EQ(r.force.y, 0.0);
}
