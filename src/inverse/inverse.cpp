#include "polyelastic/inverse/inverse.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <gsl/gsl_statistics_double.h>
#include <gsl/gsl_sort.h>

#include "polyelastic/common/error.hpp"

namespace polyelastic {

int Measurement::count() const {
  int c = 0;
  for (double v : value) c += (v == v) ? 1 : 0;
  return c;
}

void validate_measurement(const Measurement& m, const std::string& source) {
  auto fail = [&](const std::string& what) {
    throw InputError(source, m.line, (m.id.empty() ? std::string() : "'" + m.id + "': ") + what);
  };
  if (m.id.empty()) fail("empty id");
  bool any_velocity = false;
  for (std::size_t j = 0; j < 4; ++j) {
    const std::string vn = kVelocityNames[j];
    const double v = m.velocity[j], s = m.sigma_velocity[j];
    if (v == v) {
      any_velocity = true;
      if (!std::isfinite(v) || v <= 0) fail(vn + " must be a positive wave speed (m/s)");
      if (!(m.rho == m.rho)) fail(vn + " given without rho: a wave speed needs the bulk density (kg/m^3)");
      const auto mod = static_cast<std::size_t>(kVelocityModulus[j]);
      if (m.value[mod] == m.value[mod] && !m.from_velocity[mod])
        fail(std::string(kModulusNames[mod]) + " given both directly and by " + vn);
    }
    if (s == s) {
      if (v != v) fail("sigma_" + vn + " given without " + vn);
      if (!std::isfinite(s) || s <= 0) fail("sigma_" + vn + " must be a positive finite number");
    }
  }
  if (m.rho == m.rho && (!std::isfinite(m.rho) || m.rho <= 0)) fail("rho must be a positive density (kg/m^3)");
  if (m.sigma_rho == m.sigma_rho) {
    if (m.rho != m.rho) fail("sigma_rho given without rho");
    if (!std::isfinite(m.sigma_rho) || m.sigma_rho < 0) fail("sigma_rho must be a non-negative finite number");
  }
  if (m.void_ratio == m.void_ratio) {
    if (!std::isfinite(m.void_ratio) || m.void_ratio <= 0)
      fail("void ratio e = " + std::to_string(m.void_ratio) + " must be positive (Phi = 1/(1 + e))");
    if (m.phi == m.phi) fail("both phi and void_ratio given: give one (Phi = 1/(1 + e))");
  }
  if (m.sigma_void_ratio == m.sigma_void_ratio) {
    if (m.void_ratio != m.void_ratio) fail("sigma_void_ratio given without void_ratio");
    if (!std::isfinite(m.sigma_void_ratio) || m.sigma_void_ratio < 0)
      fail("sigma_void_ratio must be a non-negative finite number");
  }
  if (m.pressure == m.pressure && (!std::isfinite(m.pressure) || m.pressure <= 0))
    fail("pressure p must be positive");
  if (m.friction == m.friction && (!std::isfinite(m.friction) || m.friction < 0))
    fail("friction mu must be a finite number >= 0");
  if (m.sigma_pressure == m.sigma_pressure) {
    if (m.pressure != m.pressure) fail("sigma_p given without p");
    if (!std::isfinite(m.sigma_pressure) || m.sigma_pressure < 0) fail("sigma_p must be a non-negative finite number");
  }
  if (m.count() == 0 && !any_velocity)
    fail("no modulus given (any of C11 C22 C12 C23 C44 C55 K, or a wave speed vp_z vp_x vs_zx vs_xy, is needed)");
  for (std::size_t i = 0; i < kNumModuli; ++i) {
    const std::string nm = kModulusNames[i];
    const double v = m.value[i], s = m.sigma[i];
    if (v == v) {
      if (!std::isfinite(v)) fail(nm + " is not a finite number");
      if (v <= 0) fail(nm + " = " + std::to_string(v) + ": moduli must be positive");
    }
    if (s == s) {
      if (v != v) fail("sigma_" + nm + " given without " + nm);
      if (!std::isfinite(s) || s <= 0) fail("sigma_" + nm + " must be a positive finite number");
    }
  }
  if (m.phi == m.phi && (!std::isfinite(m.phi) || m.phi <= 0 || m.phi > 1))
    fail("phi = " + std::to_string(m.phi) + " is not a packing fraction in (0, 1]");
  if (m.sigma_phi == m.sigma_phi) {
    if (m.phi != m.phi) fail("sigma_phi given without phi");
    if (!std::isfinite(m.sigma_phi) || m.sigma_phi < 0) fail("sigma_phi must be a non-negative finite number");
  }
}

double pascal_per_unit(const std::string& unit) {
  if (unit == "Pa") return 1.0;
  if (unit == "kPa") return 1e3;
  if (unit == "MPa") return 1e6;
  if (unit == "GPa") return 1e9;
  throw ConfigError("unknown unit '" + unit + "' (expected Pa, kPa, MPa or GPa)");
}

Measurement resolve_lab_quantities(const Measurement& in, const LabUnits& units, const std::string& source) {
  Measurement m = in;
  bool any_velocity = false;
  for (double v : m.velocity) any_velocity = any_velocity || (v == v);
  if (any_velocity && !units.physical())
    throw InputError(source, m.line,
                     "'" + m.id + "': wave speeds give moduli in Pa: give the unit of the moduli, pressures "
                     "and E (--unit) and how to get E* (--estar, --kn/--d or --hertz)");
  if (units.physical()) {
    const double f = units.pascal_per_unit;
    for (std::size_t i = 0; i < kNumModuli; ++i) {
      if (m.from_velocity[i]) continue;
      m.value[i] *= f;
      m.sigma[i] *= f;
    }
    m.pressure *= f;
    m.sigma_pressure *= f;
  }
  for (std::size_t j = 0; j < 4; ++j) {
    const double v = m.velocity[j];
    if (!(v == v)) continue;
    // C = rho V^2 (SI: kg/m^3 (m/s)^2 = Pa); the speed's error enters twice.
    const auto i = static_cast<std::size_t>(kVelocityModulus[j]);
    m.value[i] = m.rho * v * v;
    const double sv = m.sigma_velocity[j];
    m.sigma[i] = (sv == sv) ? 2.0 * m.value[i] * sv / v : kNotGiven;
    m.from_velocity[i] = true;
    m.velocity[j] = m.sigma_velocity[j] = kNotGiven;
  }
  if (any_velocity && m.sigma_rho == m.sigma_rho) m.density_rel_sigma = m.sigma_rho / m.rho;
  if (m.void_ratio == m.void_ratio) {
    const double e = m.void_ratio;
    m.phi = 1.0 / (1.0 + e);
    if (m.sigma_void_ratio == m.sigma_void_ratio) m.sigma_phi = m.sigma_void_ratio / ((1.0 + e) * (1.0 + e));
    m.void_ratio = m.sigma_void_ratio = kNotGiven;
  }
  return m;
}

void InverseOptions::validate() const {
  if (!(std::isfinite(sigma_rel) && sigma_rel > 0)) throw ConfigError("sigma_rel must be positive");
  if (!(std::isfinite(sigma_abs) && sigma_abs >= 0)) throw ConfigError("sigma_abs must be >= 0");
  if (!(std::isfinite(estar) && estar > 0)) throw ConfigError("estar must be positive");
  if (monte_carlo_samples < 0) throw ConfigError("monte_carlo_samples must be >= 0");
  if (monte_carlo_samples > 0 && monte_carlo_samples < 20)
    throw ConfigError("monte_carlo_samples must be 0 (linearized) or at least 20");
  if (!(confidence > 0 && confidence < 1)) throw ConfigError("confidence must lie in (0, 1)");
  if (!(ac_lower >= -0.5 && ac_upper <= 1.0 && ac_lower < ac_upper))
    throw ConfigError("a_c bounds must satisfy -1/2 <= ac_lower < ac_upper <= 1 (Eq. 10)");
  if (max_iterations < 1) throw ConfigError("max_iterations must be >= 1");
  if (!(tolerance > 0 && tolerance < 1e-2)) throw ConfigError("tolerance must lie in (0, 1e-2)");
  if (!(std::isfinite(sigma_estar_rel) && sigma_estar_rel >= 0)) throw ConfigError("sigma_estar_rel must be >= 0");
  if (hertz.enabled) {
    if (estar != 1.0 || sigma_estar_rel != 0.0)
      throw ConfigError("Hertz contacts derive E* from E, nu and p: do not give estar as well");
    if (!(std::isfinite(hertz.E) && hertz.E > 0))
      throw ConfigError("Hertz contacts need the grain Young's modulus E > 0 (--E)");
    if (!(std::isfinite(hertz.nu) && hertz.nu > -1 && hertz.nu < 0.5))
      throw ConfigError("Hertz contacts need the grain Poisson's ratio nu in (-1, 0.5) (--nu)");
    if (!(std::isfinite(hertz.sigma_E) && hertz.sigma_E >= 0 && std::isfinite(hertz.sigma_nu) && hertz.sigma_nu >= 0))
      throw ConfigError("sigma of E and nu must be >= 0");
    if (!(std::isfinite(hertz.prefactor) && hertz.prefactor > 0)) throw ConfigError("Hertz prefactor must be > 0");
  }
}

const char* flag_name(InverseFlag f) {
  switch (f) {
    case kFlagPhiZcOutsideCalibration: return "phi_zc_outside_calibration";
    case kFlagAcOutsideCalibration: return "ac_outside_calibration";
    case kFlagAcOnBound: return "ac_on_bound";
    case kFlagPhiZcOnBound: return "phi_zc_on_bound";
    case kFlagAcNotIdentifiable: return "ac_not_identifiable";
    case kFlagPhiZcNotIdentifiable: return "phi_zc_not_identifiable";
    case kFlagNoDof: return "no_dof";
    case kFlagNotConverged: return "not_converged";
    case kFlagMonteCarloFailures: return "monte_carlo_failures";
    case kFlagDiagonalWeights: return "diagonal_weights";
    case kFlagFrictionOutsideCalibration: return "friction_outside_calibration";
  }
  return "unknown";
}

const char* status_name(InverseStatus s) {
  switch (s) {
    case InverseStatus::kConverged: return "converged";
    case InverseStatus::kNotIdentifiable: return "not_identifiable";
    case InverseStatus::kFailed: return "failed";
  }
  return "unknown";
}

std::string InverseResult::flags_string() const {
  std::string out;
  for (int b = 0; b < kNumInverseFlags; ++b) {
    const auto f = static_cast<InverseFlag>(1u << b);
    if (has(f)) out += (out.empty() ? "" : ";") + std::string(flag_name(f));
  }
  return out;
}

void check_alpha_t(const Calibration& c, const std::string& path, double alpha_t) {
  if (std::abs(c.alpha_t - alpha_t) > 1e-9)
    throw InputError(path, 0,
                     "calibration is for alpha_t = " + std::to_string(c.alpha_t) +
                         ", but alpha_t = " + std::to_string(alpha_t) + " was asked");
}

namespace {

constexpr int kMaxK = static_cast<int>(kNumModuli);
using VecK = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxK, 1>;
using MatK = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxK, kMaxK>;
using MatK2 = Eigen::Matrix<double, Eigen::Dynamic, 2, 0, kMaxK, 2>;
using MatKP = Eigen::Matrix<double, Eigen::Dynamic, kNumModelParameters, 0, kMaxK, kNumModelParameters>;
// Factor of the common part of the data covariance: calibration (14 columns),
// stress scale and density (one column each).
using MatKF = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxK, kNumModelParameters + 2>;

// One fit's data divided by the known part c of the stress scale: modulus i
// has value y_i and standard error sigma_i, and the model h(x) B g_i(a) with
// B = n + m x (Eq. 27), g_i = r_i + s_i a (Eq. 29; K has r = 1, s = 0) and
//   h = 1                       for linear contacts, E* = c (k_n/d or given),
//   h = x^(-1/3)                for Hertz-Mindlin, E* = c x^(-1/3) with
//                               c = Etilde (p/Etilde)^(1/3) (paper Sect. 7).
// Common relative errors: sigma_lnc of c on every modulus, sigma_lnrho of the
// density on the moduli derived from wave speeds (rho_mask = 1).
struct Problem {
  int k = 0;
  std::array<Modulus, kMaxK> id{};
  std::array<double, kMaxK> y{}, sigma{}, r{}, s{}, rho_mask{};
  double n = 0, m = 0;
  // Interparticle friction of the state (Eq. 29': s_ij + t_ij mu); 0 when
  // unknown and the calibration has no friction slope (then it has no effect).
  double mu = 0;
  bool fit_ac = true;  // false when no given modulus depends on a_c
  bool hertz = false;
  double sigma_lnc = 0, sigma_lnrho = 0;
  double x_lo = 0, a_lo = -0.5, a_hi = 1.0;
  // Model error of Eq. 29 (Calibration::model_error): relative 6 x 6
  // covariance of C11..C55; T maps the six onto the given moduli (K by the
  // Eq. 23 weights). sigma0 = sqrt(sigma^2 + R_ii y_i^2): the diagonal weights
  // of the start, which also allow sigma = 0 (no measurement noise beyond the
  // model error) when R is there.
  bool has_R = false;
  // R6 = growth.matrix, the calibration's R; it grows with the state: S R6 S
  // at (a_c, K) = (a, n + m x) (ModelErrorCovariance::growth, with the
  // calibration's n, m), evaluated at the current estimate.
  ModelErrorCovariance growth;
  double k_n = 0, k_m = 0;
  Eigen::Matrix<double, Eigen::Dynamic, 6, 0, kMaxK, 6> T;
  std::array<double, kMaxK> sigma0{};
};

double scale_h(const Problem& P, double x) { return P.hertz ? 1.0 / std::cbrt(x) : 1.0; }

void set_model(Problem& P, const ModelParameters& mp) {
  P.n = mp.n;
  P.m = mp.m;
  for (int i = 0; i < P.k; ++i) {
    if (P.id[i] == Modulus::K) {
      P.r[i] = 1.0;
      P.s[i] = 0.0;
    } else {
      P.r[i] = mp.r.get(P.id[i]);
      P.s[i] = mp.anisotropy_slope(P.id[i], P.mu);
    }
  }
  bool any_s = false;
  for (int i = 0; i < P.k; ++i) any_s = any_s || (P.s[i] != 0.0);
  P.fit_ac = any_s;
  // K > 0 (Eq. 27) bounds x from below at the unjamming value -n/m; Phi Z_c is
  // non-negative in any case. The bound is kept a hair inside so that the
  // a_c column of the Jacobian (proportional to K) does not vanish there.
  const double xu = std::max(-mp.n / mp.m, 0.0);
  P.x_lo = xu + 1e-9 * std::max(1.0, xu);
}

double clamp(double v, double lo, double hi) { return std::min(std::max(v, lo), hi); }

// Start for diagonal weights by variable projection. For fixed a the model is
// linear in B, so the best B(a) = N(a)/D(a) with N = sum w y g, D = sum w g^2,
// and chi2(a) = sum w y^2 - N^2/D. N is linear and D quadratic in a, so the
// stationary point of N^2/D other than N = 0 solves a linear equation:
//   a* = (p v - q u) / (q v - p t),
//   p = sum w y r, q = sum w y s, u = sum w r^2, v = sum w r s, t = sum w s^2.
// This is the exact unbounded weighted least-squares solution; the bounds are
// handled by comparing it with the box edges of a, and by the LM refinement.
void closed_form_start(const Problem& P, double& x, double& a) {
  double p = 0, q = 0, u = 0, v = 0, t = 0;
  for (int i = 0; i < P.k; ++i) {
    const double w = 1.0 / (P.sigma0[i] * P.sigma0[i]);
    p += w * P.y[i] * P.r[i];
    q += w * P.y[i] * P.s[i];
    u += w * P.r[i] * P.r[i];
    v += w * P.r[i] * P.s[i];
    t += w * P.s[i] * P.s[i];
  }
  // best_B is h(x) (n + m x); h = 1 for linear contacts.
  double best_a = 0, best_B = u > 0 ? p / u : 0, best_R = -1;
  if (P.fit_ac) {
    double cand[3] = {P.a_lo, P.a_hi, 0.5 * (P.a_lo + P.a_hi)};
    const double den = q * v - p * t;
    if (std::abs(den) > 1e-300) cand[2] = clamp((p * v - q * u) / den, P.a_lo, P.a_hi);
    for (double c : cand) {
      const double N = p + q * c, D = u + 2 * v * c + t * c * c;
      if (!(D > 0) || !(N > 0)) continue;
      const double R = N * N / D;
      if (R > best_R) {
        best_R = R;
        best_a = c;
        best_B = N / D;
      }
    }
    if (best_R < 0) {  // no candidate with K > 0: fall back to the middle of the box
      best_a = 0.5 * (P.a_lo + P.a_hi);
      best_B = 1.0;
    }
  }
  a = best_a;
  x = std::max((best_B - P.n) / P.m, P.x_lo);
  if (P.hertz && best_B > 0) {
    // Solve x^(-1/3)(n + m x) = best_B; the left side increases with x for
    // n <= 0 (derivative x^(-4/3)(2 m x - n)/3 > 0), and on x > n/(2m) otherwise.
    auto phi = [&](double xv) { return (P.n + P.m * xv) / std::cbrt(xv); };
    double lo = std::max(P.x_lo, P.n > 0 ? P.n / (2 * P.m) : 0.0);
    if (!(lo > 0)) lo = 1e-12;
    double hi = std::max(2.0 * lo, 1.0);
    while (phi(hi) < best_B && hi < 1e12) hi *= 2;
    for (int it = 0; it < 200 && hi - lo > 1e-14 * hi; ++it) {
      const double mid = 0.5 * (lo + hi);
      (phi(mid) < best_B ? lo : hi) = mid;
    }
    x = std::max(0.5 * (lo + hi), P.x_lo);
  }
}

// Whitening of residuals: by the standard errors (diagonal), or by a matrix W
// with W^T W = V^-1 for the full data covariance V = D + F F^T, D = diag(sigma^2),
// F the common parts (calibration, stress scale, density; covariance_factor).
// W = (I + S^2)^(-1/2) Q^T D^(-1/2) with Q S R^T the SVD of D^(-1/2) F, so V
// is never formed: near K = 0 its calibration part (d f/d n = g = O(1)) exceeds
// the data part (O(K^2)) by 20 orders of magnitude and a Cholesky factor of V
// fails or loses the data part entirely, while 1 + s^2 keeps it exactly.
struct Whitener {
  bool full = false;
  MatK w;
  std::array<double, kMaxK> inv_sigma{};

  void set_diagonal(const Problem& P) {
    full = false;
    for (int i = 0; i < P.k; ++i) inv_sigma[i] = 1.0 / P.sigma0[i];
  }
  // With a model-error covariance the base part of V is a full matrix
  // B = D + R (R = T diag(f) R6 diag(f) T^T, f the model values; Eq. 29's
  // misfit as correlated error). It is of the size of the data part (both
  // scale with the moduli), so its Cholesky factor L is well conditioned;
  // then V = L (I + U U^T) L^T with U = L^-1 F, W = (I + S^2)^-1/2 Q^T L^-1.
  bool set_full(const Problem& P, const MatKF& F, const MatK& base) {
    full = true;
    Eigen::LLT<MatK> llt(base);
    if (llt.info() != Eigen::Success) return false;
    const MatK Linv = llt.matrixL().solve(MatK::Identity(P.k, P.k));
    if (F.cols() == 0) {
      w = Linv;
      return w.allFinite();
    }
    const MatKF U = Linv * F;
    Eigen::JacobiSVD<MatKF> svd(U, Eigen::ComputeFullU);
    const auto& sv = svd.singularValues();
    w = svd.matrixU().transpose();
    for (int i = 0; i < P.k; ++i) {
      const double si = i < sv.size() ? sv[i] : 0.0;
      w.row(i) /= std::sqrt(1.0 + si * si);
    }
    w = (w * Linv).eval();
    return w.allFinite();
  }
  bool set_full(const Problem& P, const MatKF& F) {
    full = true;
    MatKF U = F;
    for (int i = 0; i < P.k; ++i) U.row(i) /= P.sigma[i];
    Eigen::JacobiSVD<MatKF> svd(U, Eigen::ComputeFullU);
    const auto& sv = svd.singularValues();  // min(P.k, columns of F) values; the others are 0
    w = svd.matrixU().transpose();
    for (int i = 0; i < P.k; ++i) {
      const double si = i < sv.size() ? sv[i] : 0.0;
      w.row(i) /= std::sqrt(1.0 + si * si);
    }
    for (int j = 0; j < P.k; ++j) w.col(j) /= P.sigma[j];
    return w.allFinite();
  }
  void apply(VecK& e) const {
    if (full) {
      e = (w * e).eval();
    } else {
      for (int i = 0; i < e.size(); ++i) e[i] *= inv_sigma[i];
    }
  }
  void apply(MatK2& J) const {
    if (full) {
      J = (w * J).eval();
    } else {
      for (int i = 0; i < J.rows(); ++i) J.row(i) *= inv_sigma[i];
    }
  }
};

// Whitened residual e = W (f - y) and Jacobian W df/d(x, a) at (x, a).
void evaluate(const Problem& P, const Whitener& W, double x, double a, VecK& e, MatK2* J) {
  const double B = P.n + P.m * x;
  const double h = scale_h(P, x);
  // d(h B)/dx: m for linear contacts; h (m - B/(3x)) for Hertz.
  const double dhB = P.hertz ? h * (P.m - B / (3.0 * x)) : P.m;
  e.resize(P.k);
  if (J) J->resize(P.k, 2);
  for (int i = 0; i < P.k; ++i) {
    const double g = P.r[i] + P.s[i] * a;
    e[i] = h * B * g - P.y[i];
    if (J) {
      (*J)(i, 0) = dhB * g;
      (*J)(i, 1) = h * B * P.s[i];
    }
  }
  W.apply(e);
  if (J) W.apply(*J);
}

double cost(const Problem& P, const Whitener& W, double x, double a) {
  VecK e;
  evaluate(P, W, x, a, e, nullptr);
  return e.squaredNorm();
}

// Projected Levenberg-Marquardt for the two unknowns with box bounds: a
// variable at a bound whose gradient points out of the box is held there
// (active set) and the step is taken in the others. Returns the iterations
// used; `converged` is false when max_iterations was reached.
int levenberg_marquardt(const Problem& P, const Whitener& W, double& x, double& a, int max_it,
                        double tol, bool& converged) {
  converged = false;
  double c = cost(P, W, x, a);
  double lambda = 1e-4;
  VecK e;
  MatK2 J;
  int it = 0;
  for (; it < max_it; ++it) {
    evaluate(P, W, x, a, e, &J);
    const Eigen::Matrix2d H = J.transpose() * J;
    const Eigen::Vector2d g = J.transpose() * e;  // half the gradient of the cost
    bool free_x = !(x <= P.x_lo && g[0] > 0);
    bool free_a = P.fit_ac && !((a <= P.a_lo && g[1] > 0) || (a >= P.a_hi && g[1] < 0));
    if (!free_x && !free_a) {
      converged = true;
      break;
    }
    bool accepted = false;
    double dx = 0, da = 0;
    for (int tries = 0; tries < 30 && !accepted; ++tries) {
      dx = da = 0;
      if (free_x && free_a) {
        Eigen::Matrix2d A = H;
        A(0, 0) *= 1 + lambda;
        A(1, 1) *= 1 + lambda;
        const double det = A(0, 0) * A(1, 1) - A(0, 1) * A(1, 0);
        if (!(std::abs(det) > 0)) {
          lambda *= 10;
          continue;
        }
        dx = -(A(1, 1) * g[0] - A(0, 1) * g[1]) / det;
        da = -(A(0, 0) * g[1] - A(1, 0) * g[0]) / det;
      } else if (free_x) {
        if (!(H(0, 0) > 0)) break;
        dx = -g[0] / (H(0, 0) * (1 + lambda));
      } else {
        if (!(H(1, 1) > 0)) break;
        da = -g[1] / (H(1, 1) * (1 + lambda));
      }
      const double xn = std::max(x + dx, P.x_lo);
      const double an = P.fit_ac ? clamp(a + da, P.a_lo, P.a_hi) : a;
      const double step = std::max(std::abs(xn - x) / (std::abs(x) + 1.0), std::abs(an - a));
      if (step <= tol) {  // the (projected) step is negligible: at the optimum
        converged = true;
        return it + 1;
      }
      const double cn = cost(P, W, xn, an);
      if (cn <= c) {
        accepted = true;
        x = xn;
        a = an;
        const double rel = (c - cn) / std::max(c, 1e-300);
        c = cn;
        lambda = std::max(lambda * 0.1, 1e-12);
        if (rel < 1e-15 || step < 10 * tol) {
          converged = true;
          return it + 1;
        }
      } else {
        lambda *= 10;
      }
    }
    if (!accepted) {  // no decrease along any damped step: a stationary point
      converged = true;
      ++it;
      break;
    }
  }
  return it;
}

// The parts of the data covariance common to several moduli, as a factor,
// V = D + F F^T (Whitener::set_full), linearized at (x, a) with the model
// values f (not the data, which would bias the estimate low, "Peelle's
// pertinent puzzle"): the columns of F are
//   h J_p Sigma_p^(1/2) (calibration), sigma_lnc f (stress scale), sigma_lnrho (mask f) (density).
MatKF covariance_factor(const Problem& P, const ModelParameters& mp,
                        const Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>* cov_sqrt,
                        double x, double a) {
  const double h = scale_h(P, x);
  const int nc = (cov_sqrt ? kNumModelParameters : 0) + (P.sigma_lnc > 0 ? 1 : 0) + (P.sigma_lnrho > 0 ? 1 : 0);
  MatKF F = MatKF::Zero(P.k, nc);
  int col = 0;
  if (cov_sqrt) {
    MatKP Jp(P.k, kNumModelParameters);
    for (int i = 0; i < P.k; ++i) Jp.row(i) = h * mp.gradient_parameters(P.id[i], x, a, P.mu).transpose();
    F.leftCols(kNumModelParameters) = Jp * (*cov_sqrt);
    col = kNumModelParameters;
  }
  if (P.sigma_lnc > 0 || P.sigma_lnrho > 0) {
    const double B = P.n + P.m * x;
    for (int i = 0; i < P.k; ++i) {
      const double f = h * B * (P.r[i] + P.s[i] * a);
      if (P.sigma_lnc > 0) F(i, col) = P.sigma_lnc * f;
      if (P.sigma_lnrho > 0) F(i, col + (P.sigma_lnc > 0 ? 1 : 0)) = P.sigma_lnrho * P.rho_mask[i] * f;
    }
  }
  return F;
}

// D + R at (x, a): the measurement variances and the model error of Eq. 29
// linearized with the model values f_j = h B (r_j + s_j a) of C11..C55.
MatK base_covariance(const Problem& P, const ModelParameters& mp, double x, double a) {
  Eigen::Matrix<double, 6, 1> f;
  const double h = scale_h(P, x);
  for (int j = 0; j < 6; ++j) f[j] = h * mp.modulus(static_cast<Modulus>(j), x, a, P.mu);
  const Eigen::Matrix<double, 6, 6> Ra = f.asDiagonal() * P.growth.covariance_at(a, P.k_n + P.k_m * x) * f.asDiagonal();
  MatK B = P.T * Ra * P.T.transpose();
  for (int i = 0; i < P.k; ++i) B(i, i) += P.sigma[i] * P.sigma[i];
  return 0.5 * (B + B.transpose());
}

struct FitOutcome {
  double x = 0, a = 0, chi2 = 0;
  Eigen::Matrix2d H = Eigen::Matrix2d::Zero();  // whitened J^T J at the estimate
  int iterations = 0;
  bool converged = false;
  bool diagonal_weights = false;  // the estimate is the diagonal-weight one (sandwich_information)
  bool ok = false;
};

using CovSqrt = Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>;

// W for the full data covariance V(x, a) (covariance_factor, base_covariance).
bool whiten_at(const Problem& P, const ModelParameters& mp, const CovSqrt* cov_sqrt, double x, double a,
               Whitener& W) {
  const MatKF F = covariance_factor(P, mp, cov_sqrt, x, a);
  return P.has_R ? W.set_full(P, F, base_covariance(P, mp, x, a)) : W.set_full(P, F);
}

// The fallback of the effective-variance iteration (fit below) when it does
// not settle: the estimate of diagonal weights D0 = diag(sigma0^2), which does
// not depend on V, with the covariance it has when the data covariance is
// V(x, a), the sandwich
//   Cov = A^-1 J0^T D0^-1 V D0^-1 J0 A^-1,  A = J0^T D0^-1 J0,
// J0 = df/d(x, a) (a_c's column only when a_c is fitted). The iteration can
// fail near unjamming with a calibration covariance: V's calibration part
// along f (from n and m, d f / d n = g: a pure change of scale) is then far
// larger than the data part, so the data no longer pin K, and the step with
// V frozen goes towards K = 0, where the model is 0 for every a_c, a_c's
// Jacobian column vanishes and a_c wanders (docs/stability.md). A maximum of
// the likelihood with V(x, a) (ln det V included) keeps a_c but goes to the
// K = 0 bound itself, since ln det V grows with K. The diagonal-weight
// estimate keeps both, and the sandwich still carries the calibration part.
// Returns the inverse of Cov, i.e. in the place of the whitened J^T J.
Eigen::Matrix2d sandwich_information(const Problem& P, const ModelParameters& mp, const CovSqrt* cov_sqrt,
                                     double x, double a) {
  Whitener D0;
  D0.set_diagonal(P);
  VecK e;
  MatK2 J;
  evaluate(P, D0, x, a, e, &J);  // D0^-1/2 J0
  const MatKF F = covariance_factor(P, mp, cov_sqrt, x, a);
  MatK V = P.has_R ? base_covariance(P, mp, x, a) : MatK(MatK::Zero(P.k, P.k));
  if (!P.has_R)
    for (int i = 0; i < P.k; ++i) V(i, i) = P.sigma[i] * P.sigma[i];
  if (F.cols() > 0) V += F * F.transpose();
  for (int i = 0; i < P.k; ++i) {
    V.row(i) /= P.sigma0[i];
    V.col(i) /= P.sigma0[i];
  }
  const int nu = P.fit_ac ? 2 : 1;
  const Eigen::MatrixXd Jd = J.leftCols(nu);
  const Eigen::MatrixXd Ainv = (Jd.transpose() * Jd).inverse();
  const Eigen::MatrixXd cov = Ainv * (Jd.transpose() * V * Jd) * Ainv;
  Eigen::Matrix2d info = Eigen::Matrix2d::Zero();
  info.topLeftCorner(nu, nu) = cov.inverse();
  return 0.5 * (info + info.transpose());
}

// The whole fit: closed-form start, LM with diagonal weights, then (with a
// calibration covariance) the effective-variance iteration: V is evaluated at
// the current estimate, LM is rerun with V fixed, until the estimate settles.
FitOutcome fit(const Problem& P, const ModelParameters& mp,
               const Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>* cov_sqrt, int max_it,
               double tol) {
  FitOutcome out;
  double x = 0, a = 0;
  closed_form_start(P, x, a);
  Whitener W;
  W.set_diagonal(P);
  bool conv = false;
  out.iterations = levenberg_marquardt(P, W, x, a, max_it, tol, conv);
  if (cov_sqrt || P.sigma_lnc > 0 || P.sigma_lnrho > 0 || P.has_R) {
    auto whiten = [&]() { return whiten_at(P, mp, cov_sqrt, x, a, W); };
    const double x_diag = x, a_diag = a;
    const bool conv_diag = conv;
    bool settled = false;
    for (int outer = 0; outer < 20 && !settled; ++outer) {
      if (!whiten()) return out;
      const double x0 = x, a0 = a;
      out.iterations += levenberg_marquardt(P, W, x, a, max_it, tol, conv);
      settled = std::abs(x - x0) / (std::abs(x) + 1.0) < 1e-10 && std::abs(a - a0) < 1e-10;
    }
    if (!settled) {
      // Not a fixed point after 20 rounds: the diagonal-weight estimate with
      // its sandwich covariance (sandwich_information says why).
      x = x_diag;
      a = a_diag;
      conv = conv_diag;
      out.diagonal_weights = true;
    }
    if (!whiten()) return out;
  }
  VecK e;
  MatK2 J;
  evaluate(P, W, x, a, e, &J);
  out.x = x;
  out.a = a;
  out.chi2 = e.squaredNorm();
  out.H = out.diagonal_weights ? sandwich_information(P, mp, cov_sqrt, x, a) : Eigen::Matrix2d(J.transpose() * J);
  out.converged = conv;
  out.ok = std::isfinite(out.chi2) && std::isfinite(x) && std::isfinite(a);
  return out;
}

Estimate make_estimate(double value, double sigma, double z, double lo_bound, double hi_bound) {
  Estimate e;
  e.available = true;
  e.value = value;
  e.sigma = sigma;
  // Linearized interval, cut to the physical box (K > 0, Eq. 10 for a_c).
  e.lower = std::max(value - z * sigma, lo_bound);
  e.upper = std::min(value + z * sigma, hi_bound);
  return e;
}

}  // namespace

Inverter::Inverter(const Calibration& calibration, const InverseOptions& options)
    : cal_(calibration), opt_(options) {
  opt_.validate();
  if (!(cal_.params.m > 0)) throw ConfigError("calibration has m <= 0: Eq. 27 cannot be inverted");
  z_ = gsl_cdf_ugaussian_Pinv(0.5 + 0.5 * opt_.confidence);
  x_lo_ = std::max(-cal_.params.n / cal_.params.m, 0.0);
  cov_.setZero();
  cov_sqrt_.setZero();
  use_cov_ = opt_.propagate_calibration && cal_.covariance.has_value();
  use_model_error_ = opt_.model_error && cal_.model_error.has_value();
  if (use_model_error_) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(cal_.model_error->matrix);
    model_error_sqrt_ = es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
  }
  if (use_cov_) {
    cov_ = *cal_.covariance;
    n_varied_ = cov_.bottomRows(kNumModelParameters - kNumEq29Parameters).cwiseAbs().maxCoeff() > 0
                    ? kNumModelParameters
                    : kNumEq29Parameters;
    // The factor of the parameters that vary, in the first n_varied_ columns
    // (without a friction slope: Eq. 29's 14, the factor of before t existed).
    if (n_varied_ == kNumModelParameters) {
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>> es(cov_);
      const auto lam = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
      cov_sqrt_ = es.eigenvectors() * lam.asDiagonal();
    } else {
      using Cov14 = Eigen::Matrix<double, kNumEq29Parameters, kNumEq29Parameters>;
      Eigen::SelfAdjointEigenSolver<Cov14> es(Cov14(cov_.topLeftCorner(kNumEq29Parameters, kNumEq29Parameters)));
      const auto lam = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
      cov_sqrt_.topLeftCorner(kNumEq29Parameters, kNumEq29Parameters) = es.eigenvectors() * lam.asDiagonal();
    }
  }
}

InverseResult Inverter::invert(const Measurement& meas, std::uint64_t index) const {
  InverseResult res;
  res.id = meas.id;
  Problem P;
  // The known part c of the stress scale and its relative error.
  double c = opt_.estar;
  P.sigma_lnc = opt_.sigma_estar_rel;
  if (opt_.hertz.enabled) {
    const double p = meas.pressure;
    if (!(p > 0)) {
      res.status = InverseStatus::kFailed;
      res.message = "Hertz contacts need the confining pressure p of the row";
      return res;
    }
    const auto& H = opt_.hertz;
    const double nu = H.nu, Et = H.E / (1 - nu * nu);
    // E* = prefactor Etilde^(2/3) p^(1/3) (Phi Z_c)^(-1/3) (paper Sect. 7): c is all but the last factor.
    c = H.prefactor * std::cbrt(Et * Et * p);
    const double sp = (meas.sigma_pressure == meas.sigma_pressure) ? meas.sigma_pressure / p : 0.0;
    const double sEt2 = (H.sigma_E / H.E) * (H.sigma_E / H.E) +
                        std::pow(2 * nu * H.sigma_nu / (1 - nu * nu), 2);  // (d ln Etilde)^2
    P.sigma_lnc = std::sqrt(4.0 / 9.0 * sEt2 + sp * sp / 9.0);
    P.hertz = true;
  }
  P.sigma_lnrho = meas.density_rel_sigma;
  for (std::size_t i = 0; i < kNumModuli; ++i) {
    const double v = meas.value[i];
    if (!(v == v)) continue;
    const int k = P.k++;
    P.id[k] = static_cast<Modulus>(i);
    P.y[k] = v / c;
    P.rho_mask[k] = meas.from_velocity[i] ? 1.0 : 0.0;
    const double s = meas.sigma[i];
    P.sigma[k] = (s == s) ? s / c : (opt_.sigma_abs > 0 ? opt_.sigma_abs / c : opt_.sigma_rel * P.y[k]);
  }
  res.n_moduli = P.k;
  P.a_lo = opt_.ac_lower;
  P.a_hi = opt_.ac_upper;
  if (cal_.params.friction_dependent()) {
    // Eq. 29': the state's moduli depend on its friction at fixed (Phi Z_c, a_c).
    if (!std::isfinite(meas.friction)) {
      res.status = InverseStatus::kFailed;
      res.message = "the calibration has a friction slope (t_ij, Eq. 29'): give the interparticle friction "
                    "of the state (column mu, or --friction)";
      return res;
    }
    P.mu = meas.friction;
    const auto& fr = cal_.fit.frictions;
    if (!fr.empty() && (P.mu < *std::min_element(fr.begin(), fr.end()) - 1e-12 ||
                        P.mu > *std::max_element(fr.begin(), fr.end()) + 1e-12))
      res.flags |= kFlagFrictionOutsideCalibration;
  }
  set_model(P, cal_.params);
  P.has_R = use_model_error_;
  if (P.has_R) {
    P.growth = *cal_.model_error;
    P.k_n = cal_.params.n;
    P.k_m = cal_.params.m;
    P.T.setZero(P.k, 6);
    for (int i = 0; i < P.k; ++i) {
      if (P.id[i] == Modulus::K) {
        // K = Eq. 23 of C11..C23: its model error is that combination of theirs.
        static constexpr double kW[6] = {1.0 / 9, 2.0 / 9, 4.0 / 9, 2.0 / 9, 0.0, 0.0};  // Eq. 23
        for (int j = 0; j < 6; ++j) P.T(i, j) = kW[j];
      } else {
        P.T(i, static_cast<int>(P.id[i])) = 1.0;
      }
    }
  }
  for (int i = 0; i < P.k; ++i) {
    const double rii = P.has_R ? P.T.row(i) * P.growth.matrix * P.T.row(i).transpose() : 0.0;
    P.sigma0[i] = std::sqrt(P.sigma[i] * P.sigma[i] + rii * P.y[i] * P.y[i]);
  }
  if (P.k == 0) {
    res.status = InverseStatus::kFailed;
    res.message = "no modulus given";
    return res;
  }
  for (int i = 0; i < P.k; ++i) {
    // sigma = 0 (no noise beyond the model error) is allowed when the model
    // error gives the modulus a variance of its own.
    if (!(P.y[i] > 0 && std::isfinite(P.y[i]) && P.sigma[i] >= 0 && std::isfinite(P.sigma[i]) &&
          P.sigma0[i] > 0)) {
      res.status = InverseStatus::kFailed;
      res.message = std::string("invalid value or sigma of ") + name(P.id[i]);
      return res;
    }
  }
  for (int i = 0; i < P.k; ++i) {
    // r = s = 0 (C12, C23 of the EMT row at alpha_t = 1, Eqs. 20-21): the
    // model gives 0 for every state, so the measured value only adds a
    // constant to chi2 and a zero row to the Jacobian. Say so instead.
    if (P.id[i] != Modulus::K && P.r[i] == 0.0 && P.s[i] == 0.0) {
      res.status = InverseStatus::kFailed;
      res.message = std::string("the calibration predicts ") + name(P.id[i]) +
                    " = 0 for every state (r = s = 0, e.g. EMT at alpha_t = 1): leave " + name(P.id[i]) +
                    " out";
      return res;
    }
  }
  if (!P.fit_ac) res.flags |= kFlagAcNotIdentifiable;
  const int n_unknowns = P.fit_ac ? 2 : 1;
  if (P.fit_ac && P.k == 1) {
    // One modulus fixes only the product (n + m x)(r + s a): neither factor.
    res.flags |= kFlagAcNotIdentifiable | kFlagPhiZcNotIdentifiable;
    res.status = InverseStatus::kNotIdentifiable;
    res.message = std::string("only ") + name(P.id[0]) +
                  " given: one modulus determines (n + m Phi Z_c)(r + s a_c), not Phi Z_c and a_c "
                  "separately; give K or a second modulus";
    return res;
  }

  const FitOutcome F = fit(P, cal_.params, use_cov_ ? &cov_sqrt_ : nullptr, opt_.max_iterations, opt_.tolerance);
  res.iterations = F.iterations;
  if (!F.ok) {
    res.status = InverseStatus::kFailed;
    res.message = "the fit did not produce finite values (data covariance not positive definite?)";
    return res;
  }
  if (!F.converged) res.flags |= kFlagNotConverged;
  if (F.diagonal_weights) res.flags |= kFlagDiagonalWeights;

  // Linearized covariance of (x, a): (J^T V^-1 J)^-1 at the estimate.
  Eigen::Matrix2d C = Eigen::Matrix2d::Constant(kNotGiven);
  if (P.fit_ac) {
    const double h00 = F.H(0, 0), h11 = F.H(1, 1), h01 = F.H(0, 1);
    const double det = h00 * h11 - h01 * h01;
    // Columns of the whitened Jacobian nearly parallel: the data fix one
    // combination of x and a_c only (e.g. moduli whose r_ij/s_ij coincide).
    if (!(h00 > 0 && h11 > 0) || det <= 1e-12 * h00 * h11) {
      res.flags |= kFlagAcNotIdentifiable | kFlagPhiZcNotIdentifiable;
      res.status = InverseStatus::kNotIdentifiable;
      res.message = "the given moduli determine only one combination of Phi Z_c and a_c "
                    "(Jacobian of rank 1)";
      return res;
    }
    C << h11 / det, -h01 / det, -h01 / det, h00 / det;
  } else {
    if (!(F.H(0, 0) > 0)) {
      res.flags |= kFlagPhiZcNotIdentifiable;
      res.status = InverseStatus::kNotIdentifiable;
      res.message = "Phi Z_c not identifiable";
      return res;
    }
    C(0, 0) = 1.0 / F.H(0, 0);
  }

  const double inf = std::numeric_limits<double>::infinity();
  res.status = InverseStatus::kConverged;
  res.estar = c * scale_h(P, F.x);
  res.phi_zc = make_estimate(F.x, std::sqrt(C(0, 0)), z_, x_lo_, inf);
  if (P.fit_ac) {
    res.ac = make_estimate(F.a, std::sqrt(C(1, 1)), z_, opt_.ac_lower, opt_.ac_upper);
    res.corr_phi_zc_ac = C(0, 1) / std::sqrt(C(0, 0) * C(1, 1));
  }
  const bool have_phi = meas.phi == meas.phi;
  const double sphi = (meas.sigma_phi == meas.sigma_phi) ? meas.sigma_phi : 0.0;
  if (have_phi) {
    // Z_c = x / Phi with Phi measured independently of the moduli.
    const double zc = F.x / meas.phi;
    const double sz = std::sqrt(C(0, 0) / (meas.phi * meas.phi) +
                                zc * zc * sphi * sphi / (meas.phi * meas.phi));
    res.zc = make_estimate(zc, sz, z_, x_lo_ / meas.phi, inf);
  }
  res.chi2 = F.chi2;
  res.dof = P.k - n_unknowns;
  if (res.dof > 0) {
    res.p_value = gsl_cdf_chisq_Q(F.chi2, res.dof);
  } else {
    res.flags |= kFlagNoDof;
    res.p_value = kNotGiven;
  }

  if (F.x <= P.x_lo + 1e-7 * std::max(1.0, P.x_lo)) res.flags |= kFlagPhiZcOnBound;
  if (P.fit_ac && (F.a <= opt_.ac_lower + 1e-9 || F.a >= opt_.ac_upper - 1e-9)) res.flags |= kFlagAcOnBound;
  const FitDiagnostics& fd = cal_.fit;
  if (fd.phi_zc_max > fd.phi_zc_min && (F.x < fd.phi_zc_min || F.x > fd.phi_zc_max))
    res.flags |= kFlagPhiZcOutsideCalibration;
  if (P.fit_ac && fd.ac_max > fd.ac_min && (F.a < fd.ac_min || F.a > fd.ac_max))
    res.flags |= kFlagAcOutsideCalibration;

  if (opt_.monte_carlo_samples > 0) {
    // Parametric bootstrap: data drawn around the fitted moduli with their
    // sigmas, calibration parameters from N(p, Sigma_p) when propagated, Phi
    // from N(Phi, sigma_Phi); each draw refitted with diagonal weights (its
    // parameter uncertainty is in the draw, not in the weights).
    const int N = opt_.monte_carlo_samples;
    std::unique_ptr<gsl_rng, void (*)(gsl_rng*)> rng(gsl_rng_alloc(gsl_rng_mt19937), gsl_rng_free);
    gsl_rng_set(rng.get(), static_cast<unsigned long>(opt_.seed + index));
    std::array<double, kMaxK> fhat{};
    for (int i = 0; i < P.k; ++i)
      fhat[i] = scale_h(P, F.x) * cal_.params.modulus(P.id[i], F.x, P.fit_ac ? F.a : 0.0, P.mu);
    std::vector<double> xs, as, zs;
    xs.reserve(N);
    as.reserve(N);
    zs.reserve(N);
    const ParameterVector p0 = cal_.params.to_vector();
    int failures = 0;
    for (int smp = 0; smp < N; ++smp) {
      Problem Q = P;
      ModelParameters mp = cal_.params;
      if (use_cov_) {
        // Draws only for the parameters the calibration varies: without a
        // friction slope (t and its covariance 0) the 14 of Eq. 29, so that the
        // stream of a calibration without one is what it was before t existed.
        ParameterVector xi = ParameterVector::Zero();
        for (int j = 0; j < n_varied_; ++j) xi[j] = gsl_ran_gaussian(rng.get(), 1.0);
        mp = ModelParameters::from_vector(p0 + cov_sqrt_ * xi);
      }
      // Common relative errors (stress scale, density) as one draw per row.
      const double fc = 1 + P.sigma_lnc * gsl_ran_gaussian(rng.get(), 1.0);
      const double fr = 1 + P.sigma_lnrho * gsl_ran_gaussian(rng.get(), 1.0);
      for (int i = 0; i < P.k; ++i)
        Q.y[i] = fhat[i] * fc * (P.rho_mask[i] > 0 ? fr : 1.0) + P.sigma[i] * gsl_ran_gaussian(rng.get(), 1.0);
      if (P.has_R) {
        // One correlated model-error draw of C11..C55 for the state, relative to the fitted model.
        Eigen::Matrix<double, 6, 1> xi, f6;
        for (int j = 0; j < 6; ++j) {
          xi[j] = gsl_ran_gaussian(rng.get(), 1.0);
          f6[j] = scale_h(P, F.x) * cal_.params.modulus(static_cast<Modulus>(j), F.x, P.fit_ac ? F.a : 0.0, P.mu);
        }
        const double a_draw = P.fit_ac ? F.a : 0.0;
        const Eigen::Matrix<double, 6, 6> S = cal_.model_error->growth(a_draw, cal_.params.n + cal_.params.m * F.x);
        const Eigen::Matrix<double, 6, 1> d = f6.cwiseProduct(S * (model_error_sqrt_ * xi));
        for (int i = 0; i < P.k; ++i) Q.y[i] += P.T.row(i).dot(d);
      }
      // The model error stays in the refit's weights (it is data error, like
      // sigma): the point estimate is the full-V estimate, and so must each
      // resample's be, or the spread is that of another, less efficient estimator.
      double phi_s = 0;
      if (have_phi) {
        do {
          phi_s = meas.phi + sphi * gsl_ran_gaussian(rng.get(), 1.0);
        } while (!(phi_s > 0));
      }
      if (!(mp.m > 0)) {
        ++failures;
        continue;
      }
      set_model(Q, mp);
      Q.fit_ac = P.fit_ac;
      Q.sigma_lnc = Q.sigma_lnrho = 0;  // drawn above, not in the weights
      const FitOutcome G = fit(Q, mp, nullptr, opt_.max_iterations, opt_.tolerance);
      if (!G.ok) {
        ++failures;
        continue;
      }
      xs.push_back(G.x);
      as.push_back(G.a);
      if (have_phi) zs.push_back(G.x / phi_s);
    }
    res.mc_samples_used = static_cast<int>(xs.size());
    if (failures > 0) res.flags |= kFlagMonteCarloFailures;
    if (xs.size() < 20) {
      res.status = InverseStatus::kFailed;
      res.message = "Monte-Carlo: fewer than 20 resamples gave a solution";
      return res;
    }
    const double alpha = 0.5 * (1.0 - opt_.confidence);
    auto summarize = [&](std::vector<double>& v, Estimate& est) {
      est.sigma = gsl_stats_sd(v.data(), 1, v.size());
      std::sort(v.begin(), v.end());
      est.lower = gsl_stats_quantile_from_sorted_data(v.data(), 1, v.size(), alpha);
      est.upper = gsl_stats_quantile_from_sorted_data(v.data(), 1, v.size(), 1.0 - alpha);
    };
    if (P.fit_ac) {
      res.corr_phi_zc_ac = gsl_stats_correlation(xs.data(), 1, as.data(), 1, xs.size());
      summarize(as, res.ac);
    }
    summarize(xs, res.phi_zc);
    if (have_phi) summarize(zs, res.zc);
  }
  return res;
}

std::vector<InverseResult> Inverter::invert(const std::vector<Measurement>& ms) const {
  std::vector<InverseResult> out;
  out.reserve(ms.size());
  for (std::size_t j = 0; j < ms.size(); ++j) out.push_back(invert(ms[j], j));
  return out;
}

}  // namespace polyelastic
