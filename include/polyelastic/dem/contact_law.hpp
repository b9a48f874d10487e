#pragma once
// Contact laws of the paper (Eqs. 1-2) as stateless kernels: a law is a type
// with a static force() that maps the kinematics of one contact point and its
// tangential history to the force, and says whether it keeps history at all.
// The one pair loop (pair_loop.hpp) is templated on the law, so a
// frictionless scene compiles without any history or torque code.
//
// Normal force (paper Eq. 1), with overlap delta = -delta_n > 0:
//     f~_n = -k_n delta_n - gamma delta_n' = k_n delta - gamma v_n,
//     f_n  = max(0, f~_n)             (no attraction, also not from damping)
// where v_n = (relative velocity of j's contact point w.r.t. i's) . n and
// gamma = 2 beta sqrt(m_eff k_n), m_eff = m_i m_j / (m_i + m_j): the damping
// ratio beta is set once from a restitution coefficient e of the undamped-cap
// oscillator, beta = -ln e / sqrt(pi^2 + ln^2 e) (restitution_to_beta), so that
// every pair has the same e whatever its masses.
//
// Tangential force (paper Eq. 2), incremental spring with Coulomb cap:
//     xi <- R(xi)  (history rotated into the current contact plane, keeping |xi|)
//     xi <- xi + v_t dt,   f_t = -k_t xi - gamma_t v_t,
//     if |f_t| > mu f_n:   f_t <- mu f_n f_t/|f_t|,  xi <- -(f_t + gamma_t v_t)/k_t,
// with k_t = alpha_t k_n, gamma_t = tangential_damping x gamma (0 by default:
// Eq. 2 has no tangential dashpot; LAMMPS' gran/hooke/history uses 1/2).
// The force returned is the force exerted by i on j: f_n n + f_t.
#include <cmath>

#include "polyelastic/dem/vec3.hpp"

namespace polyelastic::dem {

/// Damping ratio beta of the linear spring-dashpot from the restitution
/// coefficient e in (0, 1]: e = exp(-pi beta / sqrt(1 - beta^2)).
inline double restitution_to_beta(double e) {
  const double l = std::log(e);
  return -l / std::sqrt(M_PI * M_PI + l * l);
}

/// Per-scene constants of a contact law (code units: d = 1, k_n = 1, rho = 1).
struct LawParams {
  double kn = 1;          ///< normal stiffness
  double kt = 0;          ///< tangential stiffness alpha_t k_n
  double mu = 0;          ///< Coulomb friction coefficient mu_s
  double damp = 0;        ///< 2 beta sqrt(k_n): gamma = damp sqrt(m_eff)
  double damp_t = 0;      ///< tangential_damping x damp
  double dt = 0;          ///< time step (0: evaluate without advancing history)
};

/// What the pair loop knows about one contact point.
struct ContactKinematics {
  V3 n;             ///< unit normal from i to j
  double overlap;   ///< > 0
  V3 vrel;          ///< velocity of j's contact point relative to i's (incl. the affine flow)
  double sqrt_meff; ///< sqrt(m_i m_j / (m_i + m_j))
};

struct ContactResult {
  V3 force;            ///< force of i on j
  double fn = 0;       ///< normal force magnitude (Eq. 1)
  bool sliding = false;
};

/// Eq. 1 only: frictionless (mu = 0) contacts. No tangential history.
struct FrictionlessLinear {
  static constexpr bool kHistory = false;
  struct History {};
  static ContactResult force(const ContactKinematics& c, const LawParams& p, History&) {
    const double vn = dot(c.vrel, c.n);
    double fn = p.kn * c.overlap - p.damp * c.sqrt_meff * vn;
    fn = fn > 0 ? fn : 0;
    return {fn * c.n, fn, false};
  }
};

/// Eqs. 1-2: frictional contacts with an incremental tangential spring.
struct FrictionalLinear {
  static constexpr bool kHistory = true;
  using History = V3;  ///< xi, accumulated tangential displacement of j relative to i
  static ContactResult force(const ContactKinematics& c, const LawParams& p, History& xi) {
    const double vn = dot(c.vrel, c.n);
    double fn = p.kn * c.overlap - p.damp * c.sqrt_meff * vn;
    fn = fn > 0 ? fn : 0;
    // Rotate the history into the current contact plane (projection, then
    // rescaling to its former length so that a rigid rotation of the pair
    // neither creates nor destroys spring energy).
    const double x2 = norm2(xi);
    if (x2 > 0) {
      V3 proj = xi - dot(xi, c.n) * c.n;
      const double p2 = norm2(proj);
      xi = p2 > 0 ? proj * std::sqrt(x2 / p2) : V3{};
    }
    const V3 vt = c.vrel - vn * c.n;
    xi += p.dt * vt;
    const double gt = p.damp_t * c.sqrt_meff;
    V3 ft = -p.kt * xi - gt * vt;
    const double ft2 = norm2(ft), cap = p.mu * fn;
    bool sliding = false;
    if (ft2 > cap * cap) {
      ft *= cap / std::sqrt(ft2);
      // Keep the spring at the Coulomb limit: the history is what the capped
      // force implies (with gamma_t = 0 it is zero when fn = 0, so a contact
      // that stops pressing forgets).
      xi = p.kt > 0 ? (-1.0 / p.kt) * (ft + gt * vt) : V3{};
      sliding = true;
    }
    return {fn * c.n + ft, fn, sliding};
  }
};

}  // namespace polyelastic::dem
