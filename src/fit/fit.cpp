#include "polyelastic/fit/fit.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <nlohmann/json.hpp>

#include "internal.hpp"
#include "polyelastic/common/error.hpp"

namespace polyelastic {

using fit_detail::FitData;
using fit_detail::FitResult;

const char* to_string(FitMethod m) { return m == FitMethod::Joint ? "joint" : "two-stage"; }
const char* to_string(FitLoss l) {
  switch (l) {
    case FitLoss::None: return "none";
    case FitLoss::Huber: return "huber";
    case FitLoss::Cauchy: return "cauchy";
  }
  return "none";
}
const char* to_string(FitWeights w) { return w == FitWeights::Correlated ? "correlated" : "independent"; }
const char* to_string(RowSelection s) {
  switch (s) {
    case RowSelection::PrePeak: return "pre-peak";
    case RowSelection::MaxStrain: return "max-strain";
    case RowSelection::All: return "all";
  }
  return "pre-peak";
}

const char* to_string(ModelErrorMethod m) {
  switch (m) {
    case ModelErrorMethod::None: return "none";
    case ModelErrorMethod::TrainingResiduals: return "residuals";
    case ModelErrorMethod::LeaveOneFrictionOut: return "lofo";
    case ModelErrorMethod::LeaveOnePackingOut: return "lopo";
    case ModelErrorMethod::NewPacking: return "new-packing";
  }
  return "none";
}

ModelErrorMethod model_error_method_from_string(const std::string& s) {
  if (s == "none") return ModelErrorMethod::None;
  if (s == "residuals") return ModelErrorMethod::TrainingResiduals;
  if (s == "lofo") return ModelErrorMethod::LeaveOneFrictionOut;
  if (s == "lopo") return ModelErrorMethod::LeaveOnePackingOut;
  if (s == "new-packing") return ModelErrorMethod::NewPacking;
  throw ConfigError("unknown model-error method '" + s + "' (expected none, residuals, lofo, lopo or new-packing)");
}

FitMethod fit_method_from_string(const std::string& s) {
  if (s == "joint") return FitMethod::Joint;
  if (s == "two-stage") return FitMethod::TwoStage;
  throw ConfigError("unknown fit method '" + s + "' (expected joint or two-stage)");
}

FitLoss fit_loss_from_string(const std::string& s) {
  if (s == "none") return FitLoss::None;
  if (s == "huber") return FitLoss::Huber;
  if (s == "cauchy") return FitLoss::Cauchy;
  throw ConfigError("unknown loss '" + s + "' (expected none, huber or cauchy)");
}

FitWeights fit_weights_from_string(const std::string& s) {
  if (s == "independent") return FitWeights::Independent;
  if (s == "correlated") return FitWeights::Correlated;
  throw ConfigError("unknown weights '" + s + "' (expected independent or correlated)");
}

const std::array<double, 6>& bulk_weights() {
  // Eq. 23: K = (C11 + 4 C12 + 2 C22 + 2 C23) / 9, in the order C11 C22 C12 C23 C44 C55.
  static const std::array<double, 6> w = {1.0 / 9, 2.0 / 9, 4.0 / 9, 2.0 / 9, 0.0, 0.0};
  return w;
}

ModelParameters canonical_gauge(const ModelParameters& p) {
  const auto& w = bulk_weights();
  const auto r = p.r.as_array();
  double c = 0;
  for (int j = 0; j < 6; ++j) c += w[j] * r[j];
  if (!(std::abs(c) > 0)) throw NumericalError("canonical_gauge: sum_w r = 0, the gauge cannot be fixed");
  ParameterVector v = p.to_vector();
  v[kIndexN] *= c;
  v[kIndexM] *= c;
  for (int q = 2; q < kNumModelParameters; ++q) v[q] /= c;
  return ModelParameters::from_vector(v);
}

void FitOptions::validate() const {
  if (!(peak_tolerance >= 0 && peak_tolerance < 0.5))
    throw ConfigError("peak_tolerance must lie in [0, 0.5) (a relative distance below the largest q/p)");
  if (selection == RowSelection::MaxStrain && !(std::isfinite(max_strain) && max_strain > 0))
    throw ConfigError("max_strain must be a positive finite eps_q bound");
  if (!(std::isfinite(loss_scale) && loss_scale >= 0))
    throw ConfigError("loss_scale must be >= 0 (0 = the default of the loss)");
  if (loss == FitLoss::None && loss_scale > 0)
    throw ConfigError("a loss scale is given but no robust loss (choose huber or cauchy)");
  if (weights == FitWeights::Correlated) {
    if (method != FitMethod::Joint) throw ConfigError("correlated weights apply to the joint fit only");
    if (sigma_rel)
      throw ConfigError("correlated weights are estimated from the residuals: they cannot be combined "
                        "with given relative errors (sigma_rel)");
    if (loss != FitLoss::None) throw ConfigError("correlated weights cannot be combined with a robust loss");
  }
  if (method == FitMethod::TwoStage) {
    if (constraints)
      throw ConfigError("constraints apply to the joint fit only (the two-stage fit satisfies sum_w r = 1 "
                        "and sum_w s = 0 by construction, and cannot impose Eq. 6)");
    if (loss != FitLoss::None) throw ConfigError("a robust loss applies to the joint fit only");
    for (bool u : use_modulus)
      if (!u) throw ConfigError("the two-stage fit uses all six moduli");
    if (friction_slope)
      throw ConfigError("the friction slope (Eq. 29') is fitted by the joint fit only: the paper's two-stage "
                        "fit regresses C_ij / K on a_c alone");
  }
  const Modulus required[] = {Modulus::C11, Modulus::C22, Modulus::C12, Modulus::C23, Modulus::C55};
  for (Modulus m : required)
    if (!use_modulus[static_cast<std::size_t>(m)])
      throw ConfigError(std::string("modulus ") + name(m) +
                        (m == Modulus::C55 ? " cannot be left out: nothing else determines r_C55, s_C55"
                                           : " cannot be left out: the gauge is fixed by K of Eq. 23, "
                                             "which needs C11, C22, C12 and C23"));
  if (!use_modulus[static_cast<std::size_t>(Modulus::C44)] && !constraints)
    throw ConfigError("C44 can be left out only with constraints (r_C44, s_C44 then follow from Eq. 6)");
  if (sigma_rel)
    for (std::size_t j = 0; j < 6; ++j)
      if (use_modulus[j] && !(std::isfinite((*sigma_rel)[j]) && (*sigma_rel)[j] > 0))
        throw ConfigError(std::string("sigma_rel of ") + kModulusNames[j] + " must be positive and finite");
  if (alpha_t && !(*alpha_t >= 0 && *alpha_t <= 1)) throw ConfigError("alpha_t must lie in [0, 1]");
  if (max_iterations < 1 || max_reweightings < 1)
    throw ConfigError("max_iterations and max_reweightings must be >= 1");
}

FileSelection select_rows(const Trajectory& t, const FitOptions& o) {
  FileSelection s;
  s.path = t.path;
  s.n_rows = t.rows.size();
  s.used.assign(s.n_rows, false);
  if (s.n_rows == 0) {
    s.reason = "no rows";
    return s;
  }
  char buf[256];
  switch (o.selection) {
    case RowSelection::All:
      s.used.assign(s.n_rows, true);
      s.reason = "all rows used (--all-rows)";
      break;
    case RowSelection::MaxStrain: {
      for (std::size_t i = 0; i < s.n_rows; ++i) s.used[i] = t.rows[i].eps_q <= o.max_strain;
      const auto n = static_cast<std::size_t>(std::count(s.used.begin(), s.used.end(), true));
      std::snprintf(buf, sizeof buf, "%zu rows with eps_q > %g excluded", s.n_rows - n, o.max_strain);
      s.reason = buf;
      break;
    }
    case RowSelection::PrePeak: {
      // First maximum of q/p in file order (the order of the run): the stress
      // peak. Post-peak softening departs from Eq. 29 (paper Sect. 6.2, Fig. 9).
      // With a tolerance, the last row within it of the maximum (the end of a
      // plateau; FitOptions::peak_tolerance).
      std::size_t k = 0;
      for (std::size_t i = 1; i < s.n_rows; ++i)
        if (t.rows[i].q_over_p > t.rows[k].q_over_p) k = i;
      if (o.peak_tolerance > 0) {
        const double qmax = t.rows[k].q_over_p, floor = qmax - o.peak_tolerance * std::abs(qmax);
        for (std::size_t i = k + 1; i < s.n_rows; ++i)
          if (t.rows[i].q_over_p >= floor) k = i;
      }
      for (std::size_t i = 0; i <= k; ++i) s.used[i] = true;
      s.peak_row = k;
      s.peak_line = k < t.row_line.size() ? t.row_line[k] : 0;
      s.peak_q_over_p = t.rows[k].q_over_p;
      s.peak_eps_q = t.rows[k].eps_q;
      if (k + 1 == s.n_rows)
        std::snprintf(buf, sizeof buf,
                      "peak of q/p (%.4g) at the last row, eps_q = %.4g: no post-peak rows to exclude",
                      s.peak_q_over_p, s.peak_eps_q);
      else
        std::snprintf(buf, sizeof buf,
                      "%zu post-peak rows excluded (after the peak of q/p = %.4g at eps_q = %.4g, line %zu%s)",
                      s.n_rows - k - 1, s.peak_q_over_p, s.peak_eps_q, s.peak_line,
                      o.peak_tolerance > 0 ? "; the last row within --peak-tolerance of the largest q/p" : "");
      s.reason = buf;
      break;
    }
  }
  s.n_used = static_cast<std::size_t>(std::count(s.used.begin(), s.used.end(), true));
  return s;
}

namespace fit_detail {

int FitData::points() const {
  int per_row = 0;
  for (bool u : use) per_row += u ? 1 : 0;
  return per_row * static_cast<int>(rows());
}

bool s_K_imposed(const FitOptions& o) {
  // The two-stage fit holds sum_w s = 0 by construction (each row's C_ij / K
  // sums to 1 with the weights): it counts among its relations.
  return o.s_K_zero || o.constraints || o.method == FitMethod::TwoStage;
}

void relations(const FitOptions& o, Eigen::MatrixXd* C, Eigen::VectorXd* d) {
  const auto& w = bulk_weights();
  const bool s_K = s_K_imposed(o);
  const bool slope = o.friction_slope;
  // Without a friction slope t = 0 exactly (Eq. 29): six relations t_j = 0.
  // With one, the relations on s hold for t too, so that they hold at every mu.
  const int per_aniso = slope ? 2 : 1;
  const int k = 1 + (s_K ? per_aniso : 0) + (o.constraints ? 1 + per_aniso : 0) +
                (slope ? 0 : static_cast<int>(kNumTIModuli));
  C->setZero(k, kNumModelParameters);
  d->setZero(k);
  // Gauge: sum_w r = 1, i.e. K at a_c = 0 is n + m Phi Z_c (Eqs. 23, 27).
  for (int j = 0; j < 6; ++j) (*C)(0, r_index(static_cast<Modulus>(j))) = w[j];
  (*d)(0) = 1.0;
  int row = 1;
  if (s_K) {
    // sum_w s = 0: K independent of a_c at every state (Eq. 27); sum_w t = 0 likewise at every mu.
    for (int j = 0; j < 6; ++j) (*C)(row, s_index(static_cast<Modulus>(j))) = w[j];
    ++row;
    if (slope) {
      for (int j = 0; j < 6; ++j) (*C)(row, t_index(static_cast<Modulus>(j))) = w[j];
      ++row;
    }
  }
  if (o.constraints) {
    // Eq. 6 for every a_c: r22 - r23 - 2 r44 = 0 and s22 - s23 - 2 s44 = 0 (and t, for every mu).
    using IndexOf = int (*)(Modulus);
    std::vector<IndexOf> params = {r_index, s_index};
    if (slope) params.push_back(t_index);
    for (IndexOf idx : params) {
      (*C)(row, idx(Modulus::C22)) = 1;
      (*C)(row, idx(Modulus::C23)) = -1;
      (*C)(row, idx(Modulus::C44)) = -2;
      ++row;
    }
  }
  if (!slope)
    for (std::size_t j = 0; j < kNumTIModuli; ++j) (*C)(row++, t_index(static_cast<Modulus>(j))) = 1;
}

std::array<double, 6> estimate_sigma(const FitData& data, const ParameterVector& p,
                                     const std::array<double, 6>& leverage, bool robust) {
  const ModelParameters mp = ModelParameters::from_vector(p);
  std::array<double, 6> sigma{};
  const std::size_t N = data.rows();
  std::vector<double> e(N);
  for (int j = 0; j < 6; ++j) {
    if (!data.use[j]) continue;
    double rss = 0;
    for (std::size_t i = 0; i < N; ++i) {
      const double mu = mp.modulus(static_cast<Modulus>(j), data.x[i], data.a[i], data.friction[i]);
      e[i] = (data.y[i][j] - mu) / mu;
      rss += e[i] * e[i];
    }
    const double dof = static_cast<double>(N) - leverage[j];
    if (!(dof > 0))
      throw NumericalError(std::string("too few rows to estimate the noise of ") + kModulusNames[j]);
    double s;
    if (robust) {
      // 1.4826 median|e| is sigma for Gaussian noise and ignores outliers;
      // the factor sqrt(N / dof) carries the leverage correction over.
      for (auto& v : e) v = std::abs(v);
      std::nth_element(e.begin(), e.begin() + static_cast<std::ptrdiff_t>(N / 2), e.end());
      s = 1.4826 * e[N / 2] * std::sqrt(static_cast<double>(N) / dof);
    } else {
      s = std::sqrt(rss / dof);
    }
    sigma[static_cast<std::size_t>(j)] = std::max(s, kSigmaFloor);
  }
  return sigma;
}

}  // namespace fit_detail

namespace {

// The friction a row of FitData carries (Eq. 29'). Without a friction slope
// t = 0 and mu has no effect, so a run without 'mu' metadata counts as mu = 0;
// with one, fit_calibration refuses such runs before this is used.
double row_friction(const Trajectory& t) {
  const double mu = t.friction();
  return std::isfinite(mu) ? mu : 0.0;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

double linear_sigma(const fit_detail::Matrix14& cov, const ParameterVector& c) {
  return std::sqrt(std::max(0.0, c.dot(cov * c)));
}


// Relative gradient of modulus j at (x, a) and friction mu: d ln C_j / d p.
ParameterVector relative_gradient(const ModelParameters& mp, int j, double x, double a, double mu) {
  const auto id = static_cast<Modulus>(j);
  return mp.gradient_parameters(id, x, a, mu) / mp.modulus(id, x, a, mu);
}

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

// Growth of the model error with the state (fit.hpp, "Model error";
// ModelErrorCovariance): the relative misfit e_i of state i is N(0, S_i R0 S_i),
//   S_i = s_c,i P + s_d,i (I - P),  P the common mode of the k used moduli,
//   s_d^2 = 1 + beta a_i^2,  s_c^2 = (1 + beta_c a_i^2) (k_ref / K_i)^(2 gamma),
// K_i = n + m x_i (Eq. 27). For given (beta, beta_c, gamma) the maximum-
// likelihood R0 is sum_i S_i^-1 e_i e_i^T S_i^-1 / N, and the profile
// log-likelihood is, up to a constant,
//   l = -1/2 [ sum_i (ln s_c,i^2 + (k - 1) ln s_d,i^2) + N ln det R0 ].
// First the scalar law (beta_c = beta, gamma = 0, S = s I): beta = argmax over
// [0, kMaxAcBeta] (a grid in ln(1 + beta), then golden section). beta = 0 is on
// the boundary of the parameter space, so the likelihood-ratio statistic is a
// 50:50 mixture of 0 and chi^2_1 under "one R for every state" (Self and
// Liang 1987): p = erfc(sqrt(LR / 2)) / 2. Then, with the common mode's own
// law, coordinate ascent from the scalar solution over beta, beta_c and
// gamma in [0, kMaxKGamma]; its LR against the scalar law (two more
// parameters, gamma on its bound) is referred to the 50:50 mixture of chi^2_1
// and chi^2_2, p = [erfc(sqrt(LR / 2)) + exp(-LR / 2)] / 2.
constexpr double kMaxAcBeta = 1e4;  // sd x 100 at a_c = 1: far beyond any measured growth
constexpr double kCommonLawMinLR = 4.0;  // AIC: 2 per added parameter (beta_c, gamma)

struct Growth {
  double beta = 0, beta_c = 0, gamma = 0, k_ref = 1;
  double k_min = 0, k_max = std::numeric_limits<double>::infinity();  // K range of the rows
  double se = std::numeric_limits<double>::quiet_NaN();  // of beta, scalar law
  double lr = 0, p = 1;                                   // scalar law against none
  double lr_common = 0, p_common = 1;                     // common-mode law against the scalar one
  double beta_scalar = 0;                                 // beta of the scalar law
  bool common = false;                                    // the common-mode law was estimated
  bool common_used = false;                               // and kept (LR > kCommonLawMinLR)
};

class GrowthLikelihood {
 public:
  GrowthLikelihood(const std::vector<Vec6>& e, const std::vector<double>& a, const std::vector<double>& K,
                   const std::array<bool, 6>& use, double k_ref)
      : a_(a), K_(K), k_ref_(k_ref) {
    for (int j = 0; j < 6; ++j)
      if (use[static_cast<std::size_t>(j)]) idx_.push_back(j);
    k_ = static_cast<int>(idx_.size());
    for (const Vec6& ei : e) {
      Eigen::VectorXd v(k_);
      for (int q = 0; q < k_; ++q) v[q] = ei[idx_[static_cast<std::size_t>(q)]];
      const double c = v.mean();
      common_.push_back(c);
      shape_.push_back(v.array() - c);
    }
  }
  int moduli() const { return k_; }
  std::size_t rows() const { return common_.size(); }
  // -2 l(beta, beta_c, gamma); +inf when R0 is not positive definite.
  double neg2l(double beta, double beta_c, double gamma) const {
    Eigen::MatrixXd S = Eigen::MatrixXd::Zero(k_, k_);
    double sum_ln = 0;
    for (std::size_t i = 0; i < rows(); ++i) {
      const double a2 = a_[i] * a_[i];
      const double sd2 = 1.0 + beta * a2;
      double sc2 = 1.0 + beta_c * a2;
      if (gamma != 0) sc2 *= std::pow(k_ref_ / std::max(K_[i], 1e-12 * k_ref_), 2 * gamma);
      sum_ln += std::log(sc2) + (k_ - 1) * std::log(sd2);
      const Eigen::VectorXd v = shape_[i] / std::sqrt(sd2) + Eigen::VectorXd::Constant(k_, common_[i] / std::sqrt(sc2));
      S.noalias() += v * v.transpose();
    }
    const double N = static_cast<double>(rows());
    Eigen::LLT<Eigen::MatrixXd> llt(S / N);
    if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
    const double logdet = 2.0 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
    return sum_ln + N * logdet;
  }

 private:
  const std::vector<double>& a_;
  const std::vector<double>& K_;
  double k_ref_;
  std::vector<int> idx_;
  int k_ = 0;
  std::vector<double> common_;
  std::vector<Eigen::VectorXd> shape_;
};

// Minimum of f over u in [lo, hi]: a grid of n intervals, then golden section
// in the bracket of the best grid point. Returns {u, f(u)}.
std::pair<double, double> minimize_1d(const std::function<double(double)>& f, double lo, double hi, int n) {
  std::vector<double> fs(static_cast<std::size_t>(n) + 1);
  int best = 0;
  for (int g = 0; g <= n; ++g) {
    fs[static_cast<std::size_t>(g)] = f(lo + (hi - lo) * g / n);
    if (fs[static_cast<std::size_t>(g)] < fs[static_cast<std::size_t>(best)]) best = g;
  }
  double a = lo + (hi - lo) * std::max(best - 1, 0) / n, b = lo + (hi - lo) * std::min(best + 1, n) / n;
  const double gr = 0.5 * (std::sqrt(5.0) - 1);
  double c1 = b - gr * (b - a), c2 = a + gr * (b - a);
  double f1 = f(c1), f2 = f(c2);
  for (int it = 0; it < 100 && b - a > 1e-10 * std::max(1.0, std::abs(hi)); ++it) {
    if (f1 < f2) {
      b = c2; c2 = c1; f2 = f1; c1 = b - gr * (b - a); f1 = f(c1);
    } else {
      a = c1; c1 = c2; f1 = f2; c2 = a + gr * (b - a); f2 = f(c2);
    }
  }
  double u = 0.5 * (a + b), fu = f(u);
  if (fs[static_cast<std::size_t>(best)] < fu) {  // the grid point itself (e.g. on the boundary)
    u = lo + (hi - lo) * best / n;
    fu = fs[static_cast<std::size_t>(best)];
  }
  return {u, fu};
}

// e: relative misfits; a, x: a_c and Phi Z_c of their rows; mp: the fitted
// model (K = n + m x). common: also estimate the common mode's own law.
Growth fit_growth(const std::vector<Vec6>& e, const std::vector<double>& a, const std::vector<double>& x,
                  const ModelParameters& mp, const std::array<bool, 6>& use, bool common) {
  Growth out;
  std::vector<double> K(x.size());
  bool k_positive = true;
  double sum_ln_k = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    K[i] = mp.n + mp.m * x[i];
    k_positive = k_positive && K[i] > 0;
    if (K[i] > 0) sum_ln_k += std::log(K[i]);
  }
  if (k_positive && !K.empty()) {
    out.k_ref = std::exp(sum_ln_k / static_cast<double>(K.size()));
    out.k_min = *std::min_element(K.begin(), K.end());
    out.k_max = *std::max_element(K.begin(), K.end());
  }
  const GrowthLikelihood L(e, a, K, use, out.k_ref);
  if (L.rows() <= static_cast<std::size_t>(L.moduli()) + 1) return out;
  const double f0 = L.neg2l(0, 0, 0);
  if (!std::isfinite(f0)) return out;
  const double u_max = std::log1p(kMaxAcBeta);
  // Scalar law.
  const auto scalar = [&](double u) { const double b = std::expm1(u); return L.neg2l(b, b, 0); };
  auto [u, fb] = minimize_1d(scalar, 0, u_max, 120);
  if (fb < f0) {
    out.beta = std::expm1(u);
    out.lr = std::max(0.0, f0 - fb);
    out.p = 0.5 * std::erfc(std::sqrt(0.5 * out.lr));
    // Standard error from the curvature of l in beta (observed information).
    const double h = 1e-3 * std::max(out.beta, 1e-3);
    if (out.beta - h > 0 && out.beta + h < kMaxAcBeta) {
      const double d2 = (L.neg2l(out.beta + h, out.beta + h, 0) - 2 * fb + L.neg2l(out.beta - h, out.beta - h, 0)) / (h * h);
      if (d2 > 0) out.se = std::sqrt(2.0 / d2);
    }
  } else {
    fb = f0;
  }
  out.beta_c = out.beta;
  out.beta_scalar = out.beta;
  if (!common || !k_positive) return out;
  // The common mode's own law: coordinate ascent from the scalar solution.
  out.common = true;
  double b = out.beta, bc = out.beta, g = 0, f = fb;
  for (int round = 0; round < 20; ++round) {
    const double f_start = f;
    auto rb = minimize_1d([&](double v) { return L.neg2l(std::expm1(v), bc, g); }, 0, u_max, 60);
    if (rb.second < f) { b = std::expm1(rb.first); f = rb.second; }
    auto rc = minimize_1d([&](double v) { return L.neg2l(b, std::expm1(v), g); }, 0, u_max, 60);
    if (rc.second < f) { bc = std::expm1(rc.first); f = rc.second; }
    auto rg = minimize_1d([&](double v) { return L.neg2l(b, bc, v); }, 0, ModelErrorCovariance::kMaxKGamma, 40);
    if (rg.second < f) { g = rg.first; f = rg.second; }
    if (f_start - f < 1e-8 * std::max(1.0, std::abs(f))) break;
  }
  out.lr_common = std::max(0.0, fb - f);
  out.p_common = 0.5 * (std::erfc(std::sqrt(0.5 * out.lr_common)) + std::exp(-0.5 * out.lr_common));
  // Kept only when it earns its two parameters (Akaike: LR > 2 x 2); else
  // the scalar law, which the out-of-sample checks do not find worse
  // (docs/calibrate.md, "Growth as K falls").
  out.common_used = out.lr_common > kCommonLawMinLR;
  if (out.common_used) {
    out.beta = b;
    out.beta_c = bc;
    out.gamma = g;
  }
  return out;
}

// The relative misfit (C_obs - C_model) / C_model of every used row, zero for moduli not used.
std::vector<Vec6> training_residuals(const FitData& data, const ModelParameters& mp) {
  std::vector<Vec6> out(data.rows(), Vec6::Zero());
  for (std::size_t i = 0; i < data.rows(); ++i)
    for (int j = 0; j < 6; ++j) {
      if (!data.use[j]) continue;
      const double mu = mp.modulus(static_cast<Modulus>(j), data.x[i], data.a[i], data.friction[i]);
      out[i][j] = (data.y[i][j] - mu) / mu;
    }
  return out;
}

// Each row's misfit whitened by its growth, S_i^-1 e_i (ModelErrorCovariance;
// fit.hpp, "Model error"): the rows the covariance estimates below sum over.
// S^-1 of a state with anisotropy a and Phi Z_c x: P / s_c + (I - P) / s_d on the used moduli.
Mat6 inverse_growth(const ModelErrorCovariance& me, double a, double x, const ModelParameters& mp,
                    const std::array<bool, 6>& use) {
  return ModelErrorCovariance::growth_matrix(1.0 / me.common_factor(a, mp.n + mp.m * x), 1.0 / me.shape_factor(a),
                                             use);
}

std::vector<Vec6> whitened_by_growth(const std::vector<Vec6>& e, const std::vector<double>& a,
                                     const std::vector<double>& x, const ModelParameters& mp,
                                     const ModelErrorCovariance& me, const std::array<bool, 6>& use) {
  std::vector<Vec6> out(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) out[i] = inverse_growth(me, a[i], x[i], mp, use) * e[i];
  return out;
}

// Error of a state of a new packing (fit.hpp, "Model error", NewPacking):
// e_i = b_k + w_i, b_k the offset of packing k (covariance B), w_i the
// state's own misfit (W). With m_k the mean residual of packing k (n_k rows),
//   W = sum_k sum_i (e_i - m_k)(e_i - m_k)^T / (N - K),
//   diag B = K/(K - 1) [mean_k m_k m_k^T - mean_k W / n_k]   (the pooled fit removes the grand mean),
// and B takes W's correlations: its own off-diagonal, from K - 1 offsets, has
// rank K - 1 and would leave a new packing's offset in any other direction
// unseen. R = W + (1 + 1/K) B, from the rows whitened by their growth (whitened_by_growth).
// Returns false (R untouched) with fewer than 2 packings.
bool new_packing_model_error(const FitData& data, const std::vector<Vec6>& e, Mat6& R, std::string& note) {
  std::map<std::string, std::vector<std::size_t>> rows;
  for (std::size_t i = 0; i < data.rows(); ++i) rows[data.packing[i]].push_back(i);
  const std::size_t K = rows.size();
  if (K < 2 || rows.count("")) return false;
  const double N = static_cast<double>(data.rows());
  std::vector<Vec6> m;
  std::vector<double> n;
  Mat6 W = Mat6::Zero();
  for (const auto& [key, idx] : rows) {
    Vec6 mk = Vec6::Zero();
    for (std::size_t i : idx) mk += e[i];
    mk /= static_cast<double>(idx.size());
    for (std::size_t i : idx) W.noalias() += (e[i] - mk) * (e[i] - mk).transpose();
    m.push_back(mk);
    n.push_back(static_cast<double>(idx.size()));
  }
  if (!(N > static_cast<double>(K))) return false;
  W /= (N - static_cast<double>(K));
  const double Kd = static_cast<double>(K);
  Vec6 b = Vec6::Zero();
  for (std::size_t k = 0; k < K; ++k) b += (m[k].cwiseAbs2() - W.diagonal() / n[k]) / Kd;
  b *= Kd / (Kd - 1);
  int clipped = 0;
  for (int j = 0; j < 6; ++j)
    if (b[j] < 0) {
      b[j] = 0;  // no spread between packings beyond the rows' own in this modulus
      ++clipped;
    }
  Mat6 B = Mat6::Zero();
  for (int j = 0; j < 6; ++j)
    for (int q = 0; q < 6; ++q)
      if (W(j, j) > 0 && W(q, q) > 0) B(j, q) = std::sqrt(b[j] * b[q]) * W(j, q) / std::sqrt(W(j, j) * W(q, q));
  R = W + (1 + 1 / Kd) * B;
  R = 0.5 * (R + R.transpose());
  char buf[200];
  std::snprintf(buf, sizeof buf,
                "within-packing covariance W plus (1 + 1/K) B, K = %zu packings, B's variances from the packing "
                "means and its correlations from W%s",
                K, clipped ? " (a negative variance estimate of B set to 0)" : "");
  note = buf;
  return true;
}

// In-sample estimate (fit.hpp, "Model error"): R_jk = sum e_j e_k / sqrt((N - H_j)(N - H_k)),
// from the rows whitened by their growth (whitened_by_growth).
Mat6 residual_model_error(const FitData& data, const std::vector<Vec6>& e, const std::array<double, 6>& lev) {
  Mat6 S = Mat6::Zero();
  const std::size_t N = data.rows();
  for (std::size_t i = 0; i < N; ++i) S.noalias() += e[i] * e[i].transpose();
  Mat6 R = Mat6::Zero();
  for (int j = 0; j < 6; ++j)
    for (int k = 0; k < 6; ++k) {
      if (!data.use[j] || !data.use[k]) continue;
      const double dj = static_cast<double>(N) - lev[j], dk = static_cast<double>(N) - lev[k];
      if (!(dj > 0 && dk > 0)) throw NumericalError("too few rows to estimate the model-error covariance");
      R(j, k) = S(j, k) / std::sqrt(dj * dk);
    }
  return 0.5 * (R + R.transpose());
}

bool positive_semidefinite(const Mat6& R) {
  Mat6 C = Mat6::Zero();
  for (int i = 0; i < 6; ++i)
    for (int k = 0; k < 6; ++k)
      if (R(i, i) > 0 && R(k, k) > 0) C(i, k) = R(i, k) / std::sqrt(R(i, i) * R(k, k));
  Eigen::SelfAdjointEigenSolver<Mat6> es(C);
  return es.eigenvalues()[0] >= -1e-9;
}

}  // namespace

// Which packing a trajectory was simulated from: the snapshot its run started
// from ("source"), else its seed; "" when it says neither.
std::string packing_key(const Trajectory& t) {
  if (const auto s = t.meta("source"); s && !s->empty() && *s != "resumed") return "source:" + *s;
  if (const auto s = t.meta("seed"); s && !s->empty()) return "seed:" + *s;
  return "";
}

Calibration fit_calibration(const std::vector<Trajectory>& trajectories, const FitOptions& o,
                            FitSummary* summary_out) {
  o.validate();
  if (trajectories.empty()) throw InputError("", 0, "no trajectory to fit");
  if (o.zc_count != ZcCount::NonRattlers) {
    // The same fit on the rows' other count (and so its jackknife and model
    // error too), recorded in the calibration.
    std::vector<Trajectory> counted;
    counted.reserve(trajectories.size());
    for (const auto& t : trajectories) counted.push_back(with_zc_count(t, o.zc_count));
    FitOptions plain = o;
    plain.zc_count = ZcCount::NonRattlers;
    Calibration c = fit_calibration(counted, plain, summary_out);
    c.zc_count = o.zc_count;
    return c;
  }

  FitSummary sum;
  sum.method = o.method;
  FitData data;
  data.use = o.use_modulus;
  std::set<std::string> shapes;
  std::set<double> alphas, frictions;
  const auto& w = bulk_weights();
  for (const auto& t : trajectories) {
    if (const auto s = t.meta("shape"); s && !s->empty()) shapes.insert(*s);
    if (const auto a = t.meta_number("alpha_t")) {
      if (o.alpha_t && std::abs(*a - *o.alpha_t) > 1e-9)
        throw InputError(t.path, 0, "metadata alpha_t = " + *t.meta("alpha_t") +
                                        " differs from the requested alpha_t = " + std::to_string(*o.alpha_t));
      alphas.insert(*a);
    }
    const double friction = t.friction();
    if (std::isfinite(friction)) frictions.insert(friction);
    if (o.friction_slope && !std::isfinite(friction))
      throw InputError(t.path, 0, "no 'mu' metadata: the friction slope (--friction-slope) needs every "
                                  "trajectory's interparticle friction");

    FileSelection sel = select_rows(t, o);
    for (std::size_t i = 0; i < t.rows.size(); ++i) {
      if (!sel.used[i]) continue;
      const TrajectoryRow& r = t.rows[i];
      const auto y = r.moduli();
      for (std::size_t j = 0; j < 6; ++j)
        if (data.use[j] && !(y[j] > 0))
          throw InputError(t.path, i < t.row_line.size() ? t.row_line[i] : 0,
                           std::string(kModulusNames[j]) + " = " + std::to_string(y[j]) +
                               " is not positive: the relative-error noise model needs positive moduli "
                               "(exclude the row with --max-strain, or leave the modulus out)");
      double keq = 0;
      for (std::size_t j = 0; j < 6; ++j) keq += w[j] * y[j];
      sum.k_column_max_rel_dev = std::max(sum.k_column_max_rel_dev, std::abs(r.K - keq) / std::abs(keq));
      data.x.push_back(r.phi_zc());
      data.a.push_back(r.ac);
      data.friction.push_back(row_friction(t));
      data.y.push_back(y);
      data.where.push_back(t.where(i));
      data.packing.push_back(packing_key(t));
    }
    sum.files.push_back(std::move(sel));
  }
  if (shapes.size() > 1)
    throw InputError(trajectories.front().path, 0,
                     "trajectories of different shapes ('" + *shapes.begin() + "', '" + *shapes.rbegin() +
                         "') cannot be fitted together: Eq. 29's parameters depend on the shape");
  if (alphas.size() > 1)
    throw InputError(trajectories.front().path, 0,
                     "trajectories with different alpha_t cannot be fitted together");
  double alpha_t;
  if (o.alpha_t) alpha_t = *o.alpha_t;
  else if (!alphas.empty()) alpha_t = *alphas.begin();
  else
    throw InputError(trajectories.front().path, 0,
                     "alpha_t is unknown: no 'alpha_t' metadata in the files and none given (--alpha-t)");

  if (o.friction_slope) {
    std::set<double> used_frictions(data.friction.begin(), data.friction.end());
    const std::size_t need = o.model_error == ModelErrorMethod::LeaveOneFrictionOut ? 3 : 2;
    if (used_frictions.size() < need)
      throw InputError(trajectories.front().path, 0,
                       "the friction slope (--friction-slope) needs rows of at least " + std::to_string(need) +
                           " frictions" +
                           (need == 3 ? " with --model-error lofo (each fold fits it to the others)" : "") +
                           "; the selected rows have " + std::to_string(used_frictions.size()));
  }

  Eigen::MatrixXd Crel;
  Eigen::VectorXd drel;
  fit_detail::relations(o, &Crel, &drel);
  const int n_free = kNumModelParameters - static_cast<int>(Crel.rows());
  if (data.rows() < 3 || data.points() <= n_free)
    throw InputError(trajectories.front().path, 0,
                     "too few rows selected (" + std::to_string(data.rows()) + " rows, " +
                         std::to_string(data.points()) + " moduli) for " + std::to_string(n_free) +
                         " free parameters");

  // Correlated weights estimate the covariance of the misfit (21 entries for
  // six moduli) together with the parameters: too few rows give a degenerate
  // maximum likelihood (fit.hpp, "Weights").
  if (o.method == FitMethod::Joint && o.weights == FitWeights::Correlated) {
    int k_used = 0;
    for (bool u : data.use) k_used += u ? 1 : 0;
    const std::size_t need = static_cast<std::size_t>(kMinRowsPerModulusCorrelated * k_used);
    if (data.rows() < need)
      throw InputError(trajectories.front().path, 0,
                       std::to_string(data.rows()) + " rows selected from " +
                           std::to_string(trajectories.size()) + " trajectories: correlated weights need at least " +
                           std::to_string(need) + " (" + std::to_string(kMinRowsPerModulusCorrelated) +
                           " per modulus; on 25 rows of one packing the fit went degenerate); use independent "
                           "weights");
  }

  FitResult res;
  if (o.method == FitMethod::TwoStage) {
    res = fit_detail::fit_two_stage(data, o);
  } else {
    // The two-stage result is linear, needs no start, and lies in the gauge:
    // a start close to the joint optimum.
    FitOptions lin;
    lin.sigma_rel = o.sigma_rel;
    ParameterVector start = fit_detail::fit_two_stage(data, lin).p;
    // A modulus left out has no data: its two-stage (r, s) are meaningless.
    // validate() allows that for C44 with constraints only, where Eq. 6 gives them.
    if (!data.use[static_cast<std::size_t>(Modulus::C44)]) {
      start[r_index(Modulus::C44)] = (start[r_index(Modulus::C22)] - start[r_index(Modulus::C23)]) / 2;
      start[s_index(Modulus::C44)] = (start[s_index(Modulus::C22)] - start[s_index(Modulus::C23)]) / 2;
    }
    res = fit_detail::fit_joint(data, o, start);
  }

  // Diagnostics.
  const ModelParameters mp = ModelParameters::from_vector(res.p);
  double ss = 0;
  std::array<double, 6> ssj{};
  for (std::size_t i = 0; i < data.rows(); ++i)
    for (std::size_t j = 0; j < 6; ++j) {
      if (!data.use[j]) continue;
      const double mu = mp.modulus(static_cast<Modulus>(j), data.x[i], data.a[i], data.friction[i]);
      const double e = (data.y[i][j] - mu) / mu;
      ss += e * e;
      ssj[j] += e * e;
    }
  sum.status = res.converged ? FitStatus::Converged : FitStatus::NotConverged;
  sum.message = res.message;
  sum.n_instances = static_cast<int>(data.rows());
  sum.n_points = data.points();
  sum.n_free = res.n_free;
  sum.chi2 = res.chi2;
  sum.dof = sum.n_points - sum.n_free;
  sum.rms = std::sqrt(ss / sum.n_points);
  for (std::size_t j = 0; j < 6; ++j)
    sum.rms_rel[j] = data.use[j] ? std::sqrt(ssj[j] / static_cast<double>(data.rows())) : 0.0;
  sum.iterations = res.iterations;
  sum.reweightings = res.reweightings;
  sum.sigma_rel = res.sigma_rel;
  sum.weights = o.method == FitMethod::Joint ? o.weights : FitWeights::Independent;
  sum.weight_covariance = res.correlation;
  sum.sigma_estimated = !o.sigma_rel.has_value();
  ParameterVector c = ParameterVector::Zero();
  for (std::size_t j = 0; j < 6; ++j) c[s_index(static_cast<Modulus>(j))] = w[j];
  sum.s_K = c.dot(res.p);
  sum.s_K_sigma = linear_sigma(res.cov, c);
  c.setZero();
  c[r_index(Modulus::C22)] = 1;
  c[r_index(Modulus::C23)] = -1;
  c[r_index(Modulus::C44)] = -2;
  sum.ti_r = c.dot(res.p);
  sum.ti_r_sigma = linear_sigma(res.cov, c);
  c.setZero();
  c[s_index(Modulus::C22)] = 1;
  c[s_index(Modulus::C23)] = -1;
  c[s_index(Modulus::C44)] = -2;
  sum.ti_s = c.dot(res.p);
  sum.ti_s_sigma = linear_sigma(res.cov, c);

  // Model-error covariance (fit.hpp, "Model error").
  std::string model_error_note;
  const auto record_growth = [&sum](const Growth& g, ModelErrorCovariance& me) {
    me.ac_beta = g.beta;
    me.ac_beta_common = g.beta_c;
    me.k_gamma = g.gamma;
    me.k_ref = g.k_ref;
    me.k_min = g.k_min;
    me.k_max = g.k_max;
    sum.model_error_ac_beta_se = g.se;
    sum.model_error_ac_lr = g.lr;
    sum.model_error_ac_p = g.p;
    sum.model_error_common = g.common;
    sum.model_error_common_used = g.common_used;
    sum.model_error_scalar_beta = g.beta_scalar;
    sum.model_error_common_lr = g.lr_common;
    sum.model_error_common_p = g.p_common;
  };
  if (o.model_error == ModelErrorMethod::TrainingResiduals) {
    ModelErrorCovariance me;
    me.method = "training-residuals";
    me.n_rows = static_cast<int>(data.rows());
    const std::vector<Vec6> e = training_residuals(data, mp);
    if (o.model_error_ac) record_growth(fit_growth(e, data.a, data.x, mp, data.use, o.model_error_common), me);
    me.matrix = residual_model_error(data, whitened_by_growth(e, data.a, data.x, mp, me, data.use), res.leverage);
    sum.model_error = me;
  } else if (o.model_error == ModelErrorMethod::NewPacking) {
    ModelErrorCovariance me;
    me.method = "new-packing";
    me.n_rows = static_cast<int>(data.rows());
    const std::vector<Vec6> e = training_residuals(data, mp);
    if (o.model_error_ac) record_growth(fit_growth(e, data.a, data.x, mp, data.use, o.model_error_common), me);
    if (!new_packing_model_error(data, whitened_by_growth(e, data.a, data.x, mp, me, data.use), me.matrix,
                                 model_error_note))
      throw InputError(trajectories.front().path, 0,
                       "the new-packing model error needs trajectories of at least 2 known packings "
                       "('source' or 'seed' metadata)");
    sum.model_error = me;
  } else if (o.model_error == ModelErrorMethod::LeaveOneFrictionOut ||
             o.model_error == ModelErrorMethod::LeaveOnePackingOut) {
    // Folds: one friction (lofo) or one packing (lopo) left out at a time.
    const bool by_friction = o.model_error == ModelErrorMethod::LeaveOneFrictionOut;
    const char* what = by_friction ? "leave-one-friction-out" : "leave-one-packing-out";
    std::vector<std::string> fold_of(trajectories.size());
    std::vector<double> mus(trajectories.size(), 0.0);
    std::vector<std::string> folds;  // frictions in increasing order; packings in first-seen order
    if (by_friction)
      for (std::size_t q = 0; q < frictions.size(); ++q) folds.push_back(std::to_string(q));
    for (std::size_t f = 0; f < trajectories.size(); ++f) {
      const Trajectory& t = trajectories[f];
      if (by_friction) {
        const auto mu = t.meta_number("mu");
        if (!mu)
          throw InputError(t.path, 0, "leave-one-friction-out needs the friction of every trajectory ('mu' metadata)");
        mus[f] = *mu;
        std::size_t q = 0;  // its place among the frictions of the fit (which hold every mu, so it is found)
        for (double m : frictions) {
          if (std::abs(*mu - m) <= 1e-12 * std::max(1.0, m)) fold_of[f] = std::to_string(q);
          ++q;
        }
      } else {
        fold_of[f] = packing_key(t);
        if (fold_of[f].empty())
          throw InputError(t.path, 0, "leave-one-packing-out needs the packing of every trajectory "
                                      "('source' or 'seed' metadata)");
      }
      if (!by_friction && std::find(folds.begin(), folds.end(), fold_of[f]) == folds.end()) folds.push_back(fold_of[f]);
    }
    if (by_friction && frictions.size() < 3)
      throw InputError(trajectories.front().path, 0,
                       "leave-one-friction-out needs at least 3 frictions in the fit (found " +
                           std::to_string(frictions.size()) + "): each fold must still span the model");
    if (!by_friction && folds.size() < 2)
      throw InputError(trajectories.front().path, 0,
                       "leave-one-packing-out needs trajectories of at least 2 packings (found 1)");
    FitOptions fo = o;
    fo.model_error = ModelErrorMethod::None;
    fo.packing_jackknife = false;
    fo.command_line.clear();
    // Per out-of-fold row: its relative error, a_c and parameter part G Sigma_fold G^T.
    std::vector<Vec6> errs;
    std::vector<double> acs, xs;  // a_c and Phi Z_c of each out-of-fold row
    std::vector<Mat6> parts;
    int n_pred = 0;
    for (const std::string& fold : folds) {
      std::vector<Trajectory> train;
      std::vector<const Trajectory*> test;
      double mu_out = 0;
      for (std::size_t f = 0; f < trajectories.size(); ++f) {
        if (fold_of[f] == fold) {
          test.push_back(&trajectories[f]);
          mu_out = mus[f];
        } else {
          train.push_back(trajectories[f]);
        }
      }
      Calibration cf;
      try {
        cf = fit_calibration(train, fo);
      } catch (const Error& e) {
        char mu_text[32];
        std::snprintf(mu_text, sizeof mu_text, "mu = %g", mu_out);
        throw NumericalError(std::string(what) + ": the fit without " +
                             (by_friction ? std::string(mu_text) : "packing " + fold) + " failed (" + e.what() + ")");
      }
      std::array<double, 6> mean{};
      int n_fold = 0;
      for (const Trajectory* t : test) {
        const FileSelection sel = select_rows(*t, o);
        const double mu_t = row_friction(*t);
        for (std::size_t i = 0; i < t->rows.size(); ++i) {
          if (!sel.used[i]) continue;
          const TrajectoryRow& r = t->rows[i];
          const auto y = r.moduli();
          Eigen::Matrix<double, 6, 1> e = Eigen::Matrix<double, 6, 1>::Zero();
          Eigen::Matrix<double, 6, kNumModelParameters> G = Eigen::Matrix<double, 6, kNumModelParameters>::Zero();
          for (int j = 0; j < 6; ++j) {
            if (!data.use[static_cast<std::size_t>(j)]) continue;
            const double muj = cf.params.modulus(static_cast<Modulus>(j), r.phi_zc(), r.ac, mu_t);
            e[j] = (y[static_cast<std::size_t>(j)] - muj) / muj;
            G.row(j) = relative_gradient(cf.params, j, r.phi_zc(), r.ac, mu_t).transpose();
            mean[static_cast<std::size_t>(j)] += e[j];
          }
          errs.push_back(e);
          acs.push_back(r.ac);
          xs.push_back(r.phi_zc());
          parts.push_back(cf.covariance ? Mat6(G * (*cf.covariance) * G.transpose()) : Mat6(Mat6::Zero()));
          ++n_fold;
        }
      }
      for (auto& v : mean) v /= std::max(n_fold, 1);
      if (by_friction)
        sum.lofo_frictions.push_back(mu_out);
      else
        sum.lopo_packings.push_back(fold);
      sum.fold_mean_error.push_back(mean);
      n_pred += n_fold;
    }
    if (n_pred < 7) throw InputError(trajectories.front().path, 0, std::string("too few rows for ") + what);
    ModelErrorCovariance me;
    me.method = what;
    me.n_rows = n_pred;
    // From the raw errors: the parameter part is small beside them and has the same a_c trend.
    if (o.model_error_ac) record_growth(fit_growth(errs, acs, xs, mp, data.use, o.model_error_common), me);
    Mat6 S = Mat6::Zero(), Sp = Mat6::Zero();
    for (std::size_t i = 0; i < errs.size(); ++i) {
      const Mat6 Si = inverse_growth(me, acs[i], xs[i], mp, data.use);
      const Vec6 wi = Si * errs[i];
      S.noalias() += wi * wi.transpose();
      Sp.noalias() += Si * parts[i] * Si;
    }
    const Mat6 raw = S / n_pred, corrected = (S - Sp) / n_pred;
    if (positive_semidefinite(corrected)) {
      me.matrix = 0.5 * (corrected + corrected.transpose());
      model_error_note = "second moment of the out-of-fold relative prediction errors less the fold fits' "
                         "parameter part G Sigma_fold G^T";
    } else {
      me.matrix = 0.5 * (raw + raw.transpose());
      model_error_note = "second moment of the out-of-fold relative prediction errors (the fold fits' "
                         "parameter part was not subtracted: the difference is not positive semi-definite)";
    }
    sum.model_error = me;
  }

  // Spread between packings: leave-one-packing-out jackknife,
  // se^2 = (K - 1)/K sum_k (theta_(k) - mean)^2 over the K refits.
  {
    std::map<std::string, std::vector<std::size_t>> groups;
    bool keyed = true;
    for (std::size_t f = 0; f < trajectories.size(); ++f) {
      const std::string key = packing_key(trajectories[f]);
      keyed = keyed && !key.empty();
      groups[key].push_back(f);
    }
    sum.n_packings = keyed ? static_cast<int>(groups.size()) : 0;
    if (!keyed)
      sum.packing_note = "packings unknown (a trajectory has neither 'source' nor 'seed' metadata)";
    else if (groups.size() < 2)
      sum.packing_note = "one packing: the spread between packings is not known, and sigma does not include it";
    else if (!o.packing_jackknife)
      sum.packing_note = "jackknife over packings not asked for";
    else {
      FitOptions fo = o;
      fo.packing_jackknife = false;
      fo.model_error = ModelErrorMethod::None;
      fo.command_line.clear();
      std::vector<ParameterVector> theta;
      try {
        for (const auto& [key, members] : groups) {
          std::vector<Trajectory> train;
          for (std::size_t f = 0; f < trajectories.size(); ++f)
            if (std::find(members.begin(), members.end(), f) == members.end()) train.push_back(trajectories[f]);
          theta.push_back(fit_calibration(train, fo).params.to_vector());
        }
        ParameterVector mean = ParameterVector::Zero();
        for (const auto& t : theta) mean += t;
        mean /= static_cast<double>(theta.size());
        ParameterVector dev2 = ParameterVector::Zero();
        for (const auto& t : theta) dev2 += (t - mean).cwiseAbs2();
        const double k = static_cast<double>(theta.size());
        sum.packing_se = ((k - 1) / k * dev2).cwiseSqrt();
      } catch (const Error& e) {
        sum.packing_note = std::string("jackknife over packings not computed: a refit failed (") + e.what() + ")";
      }
    }
  }

  Calibration cal;
  cal.zc_count = ZcCount::NonRattlers;
  cal.model_error = sum.model_error;
  cal.shape = shapes.empty() ? "unknown" : *shapes.begin();
  cal.alpha_t = alpha_t;
  cal.params = mp;
  cal.covariance = res.cov;
  cal.published = false;
  cal.fit.method = o.method == FitMethod::Joint ? "ceres-joint" : "two-stage";
  cal.fit.chi2 = sum.chi2;
  cal.fit.dof = sum.dof;
  cal.fit.rms = sum.rms;
  cal.fit.n_points = sum.n_points;
  cal.fit.n_instances = sum.n_instances;
  cal.fit.phi_zc_min = *std::min_element(data.x.begin(), data.x.end());
  cal.fit.phi_zc_max = *std::max_element(data.x.begin(), data.x.end());
  cal.fit.ac_min = *std::min_element(data.a.begin(), data.a.end());
  cal.fit.ac_max = *std::max_element(data.a.begin(), data.a.end());
  cal.fit.frictions.assign(frictions.begin(), frictions.end());
  cal.fit.constraints = o.constraints;
  cal.fit.s_K_zero = fit_detail::s_K_imposed(o);
  cal.fit.loss = to_string(o.loss);

  nlohmann::json prov;
  prov["generator"] = "polyelastic fit";
  prov["date"] = utc_now();
  if (!o.command_line.empty()) prov["command"] = o.command_line;
  nlohmann::json inputs = nlohmann::json::array();
  for (std::size_t f = 0; f < sum.files.size(); ++f) {
    const auto& s = sum.files[f];
    nlohmann::json in;
    in["path"] = s.path;
    in["rows"] = s.n_rows;
    in["rows_used"] = s.n_used;
    in["selection"] = to_string(o.selection);
    if (o.selection == RowSelection::PrePeak) in["peak_tolerance"] = o.peak_tolerance;
    in["selection_detail"] = s.reason;
    for (const char* key : {"seed", "mu", "version", "p_over_estar"})
      if (const auto v = trajectories[f].meta(key)) in[key] = *v;
    // The packing size: the model error estimated from these rows is the
    // scatter of packings of this size (validate compares it with its rows').
    if (!trajectories[f].rows.empty()) in["particles"] = trajectories[f].rows.front().n_particles;
    inputs.push_back(in);
  }
  prov["inputs"] = inputs;
  prov["gauge"] = "sum_w r = 1 with the Eq. 23 weights (1, 2, 4, 2, 0, 0)/9 of C11 C22 C12 C23 C44 C55";
  if (o.method == FitMethod::Joint) prov["weights"] = to_string(o.weights);
  prov["relations_imposed"] = o.constraints ? "gauge, sum_w s = 0, r22 - r23 = 2 r44, s22 - s23 = 2 s44"
                              : cal.fit.s_K_zero ? (o.method == FitMethod::TwoStage
                                                        ? "gauge, sum_w s = 0 (by construction of the two-stage fit)"
                                                        : "gauge, sum_w s = 0 (Eq. 27)")
                                                 : "gauge only (s_K free)";
  prov["noise_model"] = std::string("relative error per modulus, ") +
                        (sum.sigma_estimated ? (o.loss == FitLoss::None ? "estimated from the residuals"
                                                                        : "estimated robustly (MAD)")
                                             : "given");
  nlohmann::json sig;
  for (std::size_t j = 0; j < 6; ++j)
    if (data.use[j]) sig[kModulusNames[j]] = sum.sigma_rel[j];
  prov["sigma_rel"] = sig;
  if (o.loss != FitLoss::None)
    prov["loss_scale"] = o.loss_scale > 0 ? o.loss_scale : (o.loss == FitLoss::Huber ? 1.345 : 2.385);
  prov["model_error"] = to_string(o.model_error);
  if (!model_error_note.empty()) prov["model_error_detail"] = model_error_note;
  if (sum.model_error) {
    nlohmann::json ac;
    ac["form"] = sum.model_error_common_used
                     ? "covariance of a state S R S, S = s_c P + s_d (I - P), P the common mode of the moduli, "
                       "s_d^2 = 1 + ac_beta a_c^2, s_c^2 = (1 + ac_beta_common a_c^2)(k_ref/K)^(2 k_gamma), "
                       "K = n + m Phi Z_c"
                     : "covariance of a state (1 + ac_beta a_c^2) R";
    ac["estimated"] = o.model_error_ac;
    if (o.model_error_ac) {
      ac["ac_beta"] = sum.model_error->ac_beta;
      if (std::isfinite(sum.model_error_ac_beta_se)) ac["ac_beta_se"] = sum.model_error_ac_beta_se;
      ac["likelihood_ratio"] = sum.model_error_ac_lr;
      ac["p_value"] = sum.model_error_ac_p;
      if (sum.model_error_common) {
        ac["ac_beta_common"] = sum.model_error->beta_common();
        ac["k_gamma"] = sum.model_error->k_gamma;
        ac["k_ref"] = sum.model_error->k_ref;
        ac["common_likelihood_ratio"] = sum.model_error_common_lr;
        ac["common_p_value"] = sum.model_error_common_p;
        ac["common_used"] = sum.model_error_common_used;  // LR > 4 (Akaike)
      }
    }
    prov["model_error_ac"] = ac;
  }
  if (!sum.fold_mean_error.empty()) {
    nlohmann::json folds = nlohmann::json::array();
    for (std::size_t f = 0; f < sum.fold_mean_error.size(); ++f) {
      nlohmann::json me;
      for (std::size_t j = 0; j < 6; ++j)
        if (data.use[j]) me[kModulusNames[j]] = sum.fold_mean_error[f][j];
      if (!sum.lofo_frictions.empty())
        folds.push_back({{"mu", sum.lofo_frictions[f]}, {"mean_relative_error", me}});
      else
        folds.push_back({{"packing", sum.lopo_packings[f]}, {"mean_relative_error", me}});
    }
    prov[sum.lofo_frictions.empty() ? "lopo_folds" : "lofo_folds"] = folds;
  }
  nlohmann::json bp;
  bp["packings"] = sum.n_packings;
  if (sum.packing_se) {
    bp["method"] = "leave-one-packing-out jackknife";
    nlohmann::json se;
    for (int k = 0; k < kNumModelParameters; ++k) se[parameter_names()[k]] = (*sum.packing_se)[k];
    bp["se"] = se;
  } else {
    bp["note"] = sum.packing_note;
  }
  prov["between_packings"] = bp;
  prov["s_K"] = {{"value", sum.s_K}, {"sigma", sum.s_K_sigma}};
  prov["eq6_residual_r"] = {{"value", sum.ti_r}, {"sigma", sum.ti_r_sigma}};
  prov["eq6_residual_s"] = {{"value", sum.ti_s}, {"sigma", sum.ti_s_sigma}};
  prov["status"] = res.converged ? "converged" : "not converged";
  prov["message"] = res.message;
  cal.provenance_json = prov.dump();

  if (summary_out) *summary_out = std::move(sum);
  return cal;
}

}  // namespace polyelastic
