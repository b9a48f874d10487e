#include "polyelastic/model/calibration.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <utility>

#include <Eigen/Eigenvalues>
#include <nlohmann/json.hpp>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"

namespace polyelastic {

using nlohmann::json;

namespace {

using CovMatrix = Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>;

// Relative tolerances of the covariance checks. Both are far above the
// rounding of a 17-digit JSON round trip and of Ceres' covariance (a few
// 1e-16 relative), and far below any genuine asymmetry or negative variance.
constexpr double kSymmetryTol = 1e-9;    // |C_ik - C_ki| / sqrt(C_ii C_kk)
constexpr double kEigenvalueTol = 1e-9;  // smallest eigenvalue of the correlation matrix

// Line (1-based) of byte offset `byte` in `text` (nlohmann reports bytes read).
std::size_t line_of(const std::string& text, std::size_t byte) {
  const std::size_t end = std::min(byte, text.size());
  return 1 + static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(end), '\n'));
}

// Validation helpers: every failure names the file and the JSON key path.
struct Reader {
  const std::string& path;

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw InputError(path, 0, "key '" + key + "': " + what);
  }
  static std::string join(const std::string& where, const std::string& key) {
    return where.empty() ? key : where + "." + key;
  }
  const json& member(const json& obj, const std::string& key, const std::string& where) const {
    if (!obj.is_object()) fail(where, "expected an object");
    auto it = obj.find(key);
    if (it == obj.end()) fail(join(where, key), "missing");
    return *it;
  }
  // Rejects keys that the schema does not define, so that a misspelt optional
  // key (say "phi_zc_rang") is an error rather than silently a default.
  void only_keys(const json& obj, const std::string& where, std::initializer_list<const char*> allowed) const {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      bool ok = false;
      for (const char* a : allowed) ok = ok || it.key() == a;
      if (!ok) {
        std::string list;
        for (const char* a : allowed) list += std::string(list.empty() ? "" : " ") + a;
        fail(join(where, it.key()), "unknown key (" + std::string(kCalibrationSchema) + " allows: " + list + ")");
      }
    }
  }
  double as_number(const json& v, const std::string& full) const {
    if (!v.is_number()) fail(full, "expected a number, found " + std::string(v.type_name()));
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail(full, "not a finite number");
    return d;
  }
  double number(const json& obj, const std::string& key, const std::string& where = "") const {
    return as_number(member(obj, key, where), join(where, key));
  }
  std::string string(const json& obj, const std::string& key, const std::string& where = "") const {
    const std::string full = join(where, key);
    const json& v = member(obj, key, where);
    if (!v.is_string()) fail(full, "expected a string, found " + std::string(v.type_name()));
    return v.get<std::string>();
  }
  bool boolean(const json& obj, const std::string& key, const std::string& where = "") const {
    const json& v = member(obj, key, where);
    if (!v.is_boolean()) fail(join(where, key), "expected true or false, found " + std::string(v.type_name()));
    return v.get<bool>();
  }
  // A non-negative integer, or null (meaning "not known", e.g. published values).
  int count_or_null(const json& obj, const std::string& key, const std::string& where) const {
    const json& v = member(obj, key, where);
    if (v.is_null()) return 0;
    const double d = as_number(v, join(where, key));
    if (d != std::floor(d) || d < 0 || d > INT_MAX)
      fail(join(where, key), "expected a non-negative integer or null");
    return static_cast<int>(d);
  }
  double nonneg_or_null(const json& obj, const std::string& key, const std::string& where) const {
    const json& v = member(obj, key, where);
    if (v.is_null()) return 0;
    const double d = as_number(v, join(where, key));
    if (d < 0) fail(join(where, key), "must be >= 0 (or null)");
    return d;
  }
  std::pair<double, double> range(const json& obj, const std::string& key, const std::string& where,
                                  double lo, double hi) const {
    const std::string full = join(where, key);
    const json& v = member(obj, key, where);
    if (!v.is_array() || v.size() != 2) fail(full, "expected [min, max]");
    const double a = as_number(v[0], full + "[0]"), b = as_number(v[1], full + "[1]");
    if (a > b) fail(full, "min > max");
    if (a < lo || b > hi)
      fail(full, "outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return {a, b};
  }
  TIModuli moduli(const json& obj, const std::string& key) const {
    const json& v = member(obj, key, "");
    if (!v.is_object()) fail(key, "expected an object keyed C11 C22 C12 C23 C44 C55");
    for (auto it = v.begin(); it != v.end(); ++it) {
      if (it.key() == "K") fail(key + ".K", "K has r = 1, s = 0 by definition (the gauge) and is not stored");
      bool known = false;
      for (std::size_t i = 0; i < kNumTIModuli; ++i) known = known || it.key() == kModulusNames[i];
      if (!known) fail(key + "." + it.key(), "unknown modulus (expected C11 C22 C12 C23 C44 C55)");
    }
    TIModuli t;
    for (std::size_t i = 0; i < kNumTIModuli; ++i)
      t.set(static_cast<Modulus>(i), number(v, kModulusNames[i], key));
    return t;
  }
};

// JSON allows duplicate keys and nlohmann keeps the last one; a calibration
// with two "m" is ambiguous, so the parse callback refuses it.
struct DuplicateKeyGuard {
  std::vector<std::set<std::string>> objects;  // keys seen, per open object/array (arrays: empty)
  std::vector<std::string> path;               // current key at each level
  std::string duplicate;                       // dotted path of the first duplicate

  bool operator()(int /*depth*/, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        objects.emplace_back();
        path.emplace_back();
        break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        if (!objects.empty()) objects.pop_back();
        if (!path.empty()) path.pop_back();
        break;
      case json::parse_event_t::key: {
        const std::string k = parsed.get<std::string>();
        if (!objects.empty()) {
          path.back() = k;
          if (!objects.back().insert(k).second && duplicate.empty()) {
            for (const auto& p : path)
              if (!p.empty()) duplicate += (duplicate.empty() ? "" : ".") + p;
          }
        }
        break;
      }
      case json::parse_event_t::value:
        break;
    }
    return true;
  }
};

void check_covariance(const Reader& rd, const CovMatrix& M) {
  const auto& names = parameter_names();
  // Variances first: they name the culprit parameter directly.
  for (int i = 0; i < kNumModelParameters; ++i)
    if (M(i, i) < 0) rd.fail("covariance.matrix", "negative variance of " + names[i]);
  if (M.diagonal().maxCoeff() == 0)
    rd.fail("covariance.matrix", "all variances are zero; write null when the covariance is unknown");
  // Work with the correlation matrix so that the checks do not depend on the
  // very different scales of n, m, r and s. A zero variance (a parameter held
  // fixed) must have a zero row and column.
  Eigen::Matrix<double, kNumModelParameters, 1> sd = M.diagonal().cwiseSqrt();
  CovMatrix R = CovMatrix::Zero();
  for (int i = 0; i < kNumModelParameters; ++i)
    for (int k = 0; k < kNumModelParameters; ++k) {
      if (sd[i] == 0 || sd[k] == 0) {
        if (M(i, k) != 0)
          rd.fail("covariance.matrix", "entry (" + names[i] + ", " + names[k] +
                                           ") is non-zero although one of the two variances is zero");
        continue;
      }
      R(i, k) = M(i, k) / (sd[i] * sd[k]);
    }
  for (int i = 0; i < kNumModelParameters; ++i)
    for (int k = i + 1; k < kNumModelParameters; ++k)
      if (std::abs(R(i, k) - R(k, i)) > kSymmetryTol)
        rd.fail("covariance.matrix", "not symmetric: entries (" + names[i] + ", " + names[k] +
                                         ") and (" + names[k] + ", " + names[i] + ") differ");
  // Positive SEMI-definite, not definite: a fit with the consistency
  // constraints (sum_w r = 1, sum_w s = 0, Eq. 6 for r and s) moves the
  // parameters only within a subspace, and a parameter held fixed has zero
  // variance; both give an exactly singular covariance that is valid. What is
  // never valid is a negative variance along some direction.
  const CovMatrix Rs = 0.5 * (R + R.transpose());
  Eigen::SelfAdjointEigenSolver<CovMatrix> es(Rs);
  const double lmin = es.eigenvalues()[0];
  if (lmin < -kEigenvalueTol) {
    // Name the parameters that dominate the offending direction.
    const auto v = es.eigenvectors().col(0);
    std::vector<std::pair<double, int>> w;
    for (int i = 0; i < kNumModelParameters; ++i) w.emplace_back(std::abs(v[i]), i);
    std::sort(w.rbegin(), w.rend());
    std::ostringstream msg;
    msg << "not positive semi-definite: the correlation matrix has eigenvalue " << lmin
        << " (direction mostly along " << names[w[0].second] << ", " << names[w[1].second] << ")";
    rd.fail("covariance.matrix", msg.str());
  }
}


}  // namespace

double ModelErrorCovariance::common_factor(double ac, double k) const {
  const double f = 1.0 + beta_common() * ac * ac;
  if (k_gamma == 0) return f;
  const double kc = std::max(std::clamp(k, k_min, std::max(k_min, k_max)), 1e-12 * k_ref);
  return f * std::pow(k_ref / kc, 2 * k_gamma);
}

Eigen::Matrix<double, 6, 6> ModelErrorCovariance::growth_matrix(double s_c2, double s_d2,
                                                                const std::array<bool, 6>& use) {
  Eigen::Matrix<double, 6, 1> u = Eigen::Matrix<double, 6, 1>::Zero();
  for (int j = 0; j < 6; ++j) u[j] = use[static_cast<std::size_t>(j)] ? 1.0 : 0.0;
  const double k = u.sum();
  Eigen::Matrix<double, 6, 6> S = Eigen::Matrix<double, 6, 6>::Zero();
  if (k == 0) return S;
  const Eigen::Matrix<double, 6, 6> P = u * u.transpose() / k;
  const Eigen::Matrix<double, 6, 6> I = u.asDiagonal();  // the identity on the used moduli
  return std::sqrt(s_c2) * P + std::sqrt(s_d2) * (I - P);
}

Eigen::Matrix<double, 6, 6> ModelErrorCovariance::growth(double ac, double k) const {
  std::array<bool, 6> use{};
  for (int j = 0; j < 6; ++j) use[static_cast<std::size_t>(j)] = matrix(j, j) > 0;
  return growth_matrix(common_factor(ac, k), shape_factor(ac), use);
}

Eigen::Matrix<double, 6, 6> ModelErrorCovariance::covariance_at(double ac, double k) const {
  const Eigen::Matrix<double, 6, 6> S = growth(ac, k);
  const Eigen::Matrix<double, 6, 6> V = S * matrix * S;
  return 0.5 * (V + V.transpose());
}

std::string ModelErrorCovariance::growth_text() const {
  char b[200];
  if (scalar_growth()) {
    if (!(ac_beta > 0)) return "";
    std::snprintf(b, sizeof b, ", variance x (1 + %.3g a_c^2)", ac_beta);
  } else {
    std::snprintf(b, sizeof b,
                  ", shape variance x (1 + %.3g a_c^2), common-mode variance x (1 + %.3g a_c^2)(%.3g/K)^%.3g",
                  ac_beta, beta_common(), k_ref, 2 * k_gamma);
  }
  return b;
}

namespace {

// "model_error": {"order": [C11 ...], "matrix": 6 x 6, "method": ..., "rows": N, "ac_beta": b,
//                 "ac_beta_common": bc, "k_gamma": g, "k_ref": k, "k_min": k0, "k_max": k1}.
ModelErrorCovariance parse_model_error(const Reader& rd, const json& v) {
  if (!v.is_object())
    rd.fail("model_error",
            "expected null or an object {order, matrix, method, rows, ac_beta, ac_beta_common, k_gamma, k_ref}");
  rd.only_keys(v, "model_error",
               {"order", "matrix", "method", "rows", "ac_beta", "ac_beta_common", "k_gamma", "k_ref", "k_min", "k_max"});
  ModelErrorCovariance me;
  if (v.contains("ac_beta")) {
    me.ac_beta = rd.as_number(v["ac_beta"], "model_error.ac_beta");
    if (!(me.ac_beta >= 0))
      rd.fail("model_error.ac_beta", "must be >= 0 (the variance factor 1 + ac_beta a_c^2 cannot fall below 1)");
  }
  if (v.contains("ac_beta_common")) {  // files before 2026-12-15: absent, the scalar law
    me.ac_beta_common = rd.as_number(v["ac_beta_common"], "model_error.ac_beta_common");
    if (!(*me.ac_beta_common >= 0))
      rd.fail("model_error.ac_beta_common",
              "must be >= 0 (the variance factor 1 + ac_beta_common a_c^2 cannot fall below 1)");
  }
  if (v.contains("k_gamma")) {
    me.k_gamma = rd.as_number(v["k_gamma"], "model_error.k_gamma");
    if (!(me.k_gamma >= 0 && me.k_gamma <= ModelErrorCovariance::kMaxKGamma))
      rd.fail("model_error.k_gamma", "must be in [0, 1] (beyond 1 the variance of the moduli grows without bound "
                                     "as K -> 0)");
  }
  if (v.contains("k_ref")) {
    me.k_ref = rd.as_number(v["k_ref"], "model_error.k_ref");
    if (!(me.k_ref > 0)) rd.fail("model_error.k_ref", "must be > 0 (a bulk modulus K/E*)");
  } else if (me.k_gamma > 0) {
    rd.fail("model_error.k_ref", "missing: k_gamma > 0 needs the K/E* at which the matrix holds");
  }
  if (v.contains("k_min")) {
    me.k_min = rd.as_number(v["k_min"], "model_error.k_min");
    if (!(me.k_min >= 0)) rd.fail("model_error.k_min", "must be >= 0 (a bulk modulus K/E*)");
  }
  if (v.contains("k_max")) {
    me.k_max = rd.as_number(v["k_max"], "model_error.k_max");
    if (!(me.k_max >= me.k_min)) rd.fail("model_error.k_max", "must be >= k_min");
  }
  me.method = rd.string(v, "method", "model_error");
  if (me.method != "training-residuals" && me.method != "leave-one-friction-out" &&
      me.method != "leave-one-packing-out" && me.method != "new-packing")
    rd.fail("model_error.method", "'" + me.method +
                                      "' is not training-residuals, leave-one-friction-out, leave-one-packing-out "
                                      "or new-packing");
  if (v.contains("rows")) me.n_rows = rd.count_or_null(v, "rows", "model_error");
  const json& order = rd.member(v, "order", "model_error");
  if (!order.is_array() || order.size() != kNumTIModuli)
    rd.fail("model_error.order", "expected an array of the 6 moduli C11 C22 C12 C23 C44 C55");
  std::array<int, kNumTIModuli> idx{};
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    if (!order[i].is_string()) rd.fail("model_error.order", "entries must be strings");
    const std::string nm = order[i].get<std::string>();
    int k = -1;
    for (std::size_t q = 0; q < kNumTIModuli; ++q)
      if (nm == kModulusNames[q]) k = static_cast<int>(q);
    if (k < 0) rd.fail("model_error.order", "unknown modulus '" + nm + "' (K is not stored: it follows from Eq. 23)");
    for (std::size_t q = 0; q < i; ++q)
      if (idx[q] == k) rd.fail("model_error.order", "modulus '" + nm + "' twice");
    idx[i] = k;
  }
  const json& mat = rd.member(v, "matrix", "model_error");
  if (!mat.is_array() || mat.size() != kNumTIModuli) rd.fail("model_error.matrix", "expected a 6 x 6 array");
  Eigen::Matrix<double, 6, 6> M;
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    if (!mat[i].is_array() || mat[i].size() != kNumTIModuli)
      rd.fail("model_error.matrix", "row " + std::to_string(i) + " is not an array of 6 numbers");
    for (std::size_t k = 0; k < kNumTIModuli; ++k)
      M(idx[i], idx[k]) = rd.as_number(mat[i][k], "model_error.matrix[" + std::to_string(i) + "][" +
                                                       std::to_string(k) + "]");
  }
  for (int i = 0; i < 6; ++i) {
    if (M(i, i) < 0) rd.fail("model_error.matrix", std::string("negative variance of ") + kModulusNames[i]);
    for (int k = 0; k < 6; ++k) {
      const double sc = std::sqrt(std::abs(M(i, i) * M(k, k)));
      if (std::abs(M(i, k) - M(k, i)) > kSymmetryTol * std::max(sc, 1e-300))
        rd.fail("model_error.matrix", std::string("not symmetric: entries (") + kModulusNames[i] + ", " +
                                          kModulusNames[k] + ") and (" + kModulusNames[k] + ", " +
                                          kModulusNames[i] + ") differ");
      if (sc == 0 && M(i, k) != 0)
        rd.fail("model_error.matrix", std::string("entry (") + kModulusNames[i] + ", " + kModulusNames[k] +
                                          ") is non-zero although a variance is zero");
    }
  }
  // Positive semi-definite on the correlation scale (a modulus left out of the
  // fit has a zero row and column).
  Eigen::Matrix<double, 6, 6> R = Eigen::Matrix<double, 6, 6>::Zero();
  for (int i = 0; i < 6; ++i)
    for (int k = 0; k < 6; ++k)
      if (M(i, i) > 0 && M(k, k) > 0) R(i, k) = 0.5 * (M(i, k) + M(k, i)) / std::sqrt(M(i, i) * M(k, k));
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(R);
  if (es.eigenvalues()[0] < -kEigenvalueTol)
    rd.fail("model_error.matrix", "not positive semi-definite: the correlation matrix has eigenvalue " +
                                      std::to_string(es.eigenvalues()[0]));
  me.matrix = 0.5 * (M + M.transpose());
  return me;
}

}  // namespace

Calibration parse_calibration(const std::string& text, const std::string& path) {
  json j;
  DuplicateKeyGuard guard;
  try {
    j = json::parse(text, std::ref(guard));
  } catch (const json::parse_error& e) {
    throw InputError(path, line_of(text, e.byte), std::string("invalid JSON: ") + e.what());
  } catch (const json::exception& e) {
    // e.g. out_of_range 406 for a number such as 1e999 that overflows a double
    throw InputError(path, 0, std::string("invalid JSON: ") + e.what());
  }
  Reader rd{path};
  if (!guard.duplicate.empty()) rd.fail(guard.duplicate, "appears twice");
  if (!j.is_object()) rd.fail("(top level)", "expected a JSON object");
  rd.only_keys(j, "", {"schema", "shape", "alpha_t", "estar_definition", "n", "m", "r", "s", "t",
                       "covariance", "model_error", "fit", "published", "provenance", "zc_count"});
  const std::string schema = rd.string(j, "schema");
  if (schema != kCalibrationSchema)
    rd.fail("schema", "'" + schema + "' is not " + kCalibrationSchema + " (unknown schema)");
  Calibration c;
  c.shape = rd.string(j, "shape");
  if (c.shape.empty()) rd.fail("shape", "empty");
  c.alpha_t = rd.number(j, "alpha_t");
  if (c.alpha_t < 0 || c.alpha_t > 1) rd.fail("alpha_t", "must lie in [0, 1]");
  if (j.contains("estar_definition")) c.estar_definition = rd.string(j, "estar_definition");
  c.params.n = rd.number(j, "n");
  c.params.m = rd.number(j, "m");
  if (!(c.params.m > 0)) rd.fail("m", "must be positive (K grows with Phi Z_c)");
  c.params.r = rd.moduli(j, "r");
  c.params.s = rd.moduli(j, "s");

  // "t" (optional): the friction slope of Eq. 29' (model/model.hpp). Absent = t = 0,
  // Eq. 29 proper, and then the covariance holds the 14 parameters of Eq. 29 only.
  const bool has_t = j.contains("t");
  if (has_t) c.params.t = rd.moduli(j, "t");
  const int n_par = has_t ? kNumModelParameters : kNumEq29Parameters;

  const json& cov = rd.member(j, "covariance", "");
  if (!cov.is_null()) {
    // {"order": [names...], "matrix": [[...], ...]}; the order may be any
    // permutation of the parameter names (the first 14 of parameter_names(),
    // all 20 with "t"), stored back in canonical order; without "t" the
    // friction-slope rows and columns are zero.
    if (!cov.is_object()) rd.fail("covariance", "expected null or an object {order, matrix}");
    rd.only_keys(cov, "covariance", {"order", "matrix"});
    const json& order = rd.member(cov, "order", "covariance");
    const json& mat = rd.member(cov, "matrix", "covariance");
    const std::string n14 = std::to_string(n_par);
    if (!order.is_array() || static_cast<int>(order.size()) != n_par)
      rd.fail("covariance.order", "expected an array of the " + n14 + " parameter names" +
                                      (has_t ? " (with t_C11..t_C55: the file has \"t\")"
                                             : " (n, m, r_*, s_*: the file has no \"t\")"));
    std::array<int, kNumModelParameters> idx{};
    const auto& names = parameter_names();
    for (int i = 0; i < n_par; ++i) {
      if (!order[i].is_string()) rd.fail("covariance.order", "entries must be strings");
      const std::string nm = order[i].get<std::string>();
      int k = -1;
      for (int q = 0; q < kNumModelParameters; ++q)
        if (names[q] == nm) k = q;
      if (k < 0) rd.fail("covariance.order", "unknown parameter '" + nm + "'");
      if (k >= n_par)
        rd.fail("covariance.order", "parameter '" + nm + "' without \"t\" in the file (a friction slope)");
      for (int q = 0; q < i; ++q)
        if (idx[q] == k) rd.fail("covariance.order", "parameter '" + nm + "' twice");
      idx[i] = k;
    }
    if (!mat.is_array() || static_cast<int>(mat.size()) != n_par)
      rd.fail("covariance.matrix", "expected a " + n14 + " x " + n14 + " array, found " +
                                       (mat.is_array() ? std::to_string(mat.size()) + " rows" : std::string(mat.type_name())));
    CovMatrix M = CovMatrix::Zero();
    for (int i = 0; i < n_par; ++i) {
      if (!mat[i].is_array() || static_cast<int>(mat[i].size()) != n_par)
        rd.fail("covariance.matrix", "row " + std::to_string(i) + " is not an array of " + n14 + " numbers");
      for (int k = 0; k < n_par; ++k)
        M(idx[i], idx[k]) = rd.as_number(mat[i][k], "covariance.matrix[" + std::to_string(i) + "][" +
                                                        std::to_string(k) + "]");
    }
    check_covariance(rd, M);
    c.covariance = 0.5 * (M + M.transpose());  // exactly symmetric for downstream Cholesky/LDLT
  }

  if (j.contains("model_error") && !j["model_error"].is_null()) c.model_error = parse_model_error(rd, j["model_error"]);

  const json& f = rd.member(j, "fit", "");
  if (!f.is_object()) rd.fail("fit", "expected an object");
  rd.only_keys(f, "fit", {"method", "chi2", "dof", "rms", "n_points", "n_instances", "phi_zc_range",
                          "ac_range", "frictions", "constraints", "s_K_zero", "loss"});
  c.fit.method = rd.string(f, "method", "fit");
  if (c.fit.method.empty()) rd.fail("fit.method", "empty");
  if (f.contains("chi2")) c.fit.chi2 = rd.nonneg_or_null(f, "chi2", "fit");
  if (f.contains("dof")) c.fit.dof = rd.count_or_null(f, "dof", "fit");
  if (f.contains("rms")) c.fit.rms = rd.nonneg_or_null(f, "rms", "fit");
  if (f.contains("n_points")) c.fit.n_points = rd.count_or_null(f, "n_points", "fit");
  if (f.contains("n_instances")) c.fit.n_instances = rd.count_or_null(f, "n_instances", "fit");
  // The calibrated ranges are what `invert` flags against, so they are required.
  std::tie(c.fit.phi_zc_min, c.fit.phi_zc_max) = rd.range(f, "phi_zc_range", "fit", 0.0, 1e6);
  // The hard limits are those of a_c = 5 (F1 - F2)/2 for ANY fabric (trace 1,
  // F1 in [0, 1]): [-5/4, 5/2]. The narrower [-1/2, 1] where the Eq. 10 P(Omega)
  // is non-negative is where Eq. 29 is meant to hold, but a fit to measured
  // fabrics may legitimately report data beyond it, so it is not enforced here.
  std::tie(c.fit.ac_min, c.fit.ac_max) = rd.range(f, "ac_range", "fit", -1.25, 2.5);
  if (f.contains("frictions")) {
    const json& r = f["frictions"];
    if (!r.is_array()) rd.fail("fit.frictions", "expected an array of numbers");
    for (std::size_t i = 0; i < r.size(); ++i) {
      const double mu = rd.as_number(r[i], "fit.frictions[" + std::to_string(i) + "]");
      if (mu < 0) rd.fail("fit.frictions[" + std::to_string(i) + "]", "friction must be >= 0");
      c.fit.frictions.push_back(mu);
    }
  }
  if (f.contains("constraints")) c.fit.constraints = rd.boolean(f, "constraints", "fit");
  c.fit.s_K_zero = f.contains("s_K_zero") ? rd.boolean(f, "s_K_zero", "fit")
                                          : c.fit.constraints || c.fit.method == "two-stage";
  if (f.contains("loss")) c.fit.loss = rd.string(f, "loss", "fit");

  if (j.contains("zc_count")) {
    const std::string v = rd.string(j, "zc_count");
    try {
      c.zc_count = zc_count_from_string(v);
    } catch (const ConfigError& e) {
      rd.fail("zc_count", e.what());
    }
  }
  if (j.contains("published")) c.published = rd.boolean(j, "published");
  const json& prov = rd.member(j, "provenance", "");
  if (!prov.is_object()) rd.fail("provenance", "expected an object");
  c.provenance_json = prov.dump();
  return c;
}

Calibration read_calibration(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open calibration file");
  std::ostringstream ss;
  ss << f.rdbuf();
  if (f.bad()) throw InputError(path, 0, "error while reading calibration file");
  return parse_calibration(ss.str(), path);
}

bool has_friction_slope(const Calibration& c) {
  if (c.params.friction_dependent()) return true;
  // A zero variance has a zero row and column (check_covariance), so the
  // diagonal tells whether t has any.
  if (c.covariance)
    for (int i = kNumEq29Parameters; i < kNumModelParameters; ++i)
      if ((*c.covariance)(i, i) != 0) return true;
  return false;
}

std::string calibration_to_json(const Calibration& c) {
  json j;
  j["schema"] = kCalibrationSchema;
  j["shape"] = c.shape;
  j["alpha_t"] = c.alpha_t;
  j["estar_definition"] = c.estar_definition;
  j["n"] = c.params.n;
  j["m"] = c.params.m;
  json r = json::object(), s = json::object(), t = json::object();
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    r[kModulusNames[i]] = c.params.r.get(static_cast<Modulus>(i));
    s[kModulusNames[i]] = c.params.s.get(static_cast<Modulus>(i));
    t[kModulusNames[i]] = c.params.t.get(static_cast<Modulus>(i));
  }
  j["r"] = r;
  j["s"] = s;
  // A calibration without a friction slope is written as Eq. 29's 14
  // parameters, as before the slope existed; with one (t != 0, or a fitted t
  // whose covariance is non-zero) "t" and the 20 x 20 covariance.
  const bool has_t = has_friction_slope(c);
  if (has_t) j["t"] = t;
  const int n_par = has_t ? kNumModelParameters : kNumEq29Parameters;
  if (c.covariance) {
    json cov;
    const auto& names = parameter_names();
    cov["order"] = std::vector<std::string>(names.begin(), names.begin() + n_par);
    json mat = json::array();
    for (int i = 0; i < n_par; ++i) {
      json row = json::array();
      for (int k = 0; k < n_par; ++k) row.push_back((*c.covariance)(i, k));
      mat.push_back(row);
    }
    cov["matrix"] = mat;
    j["covariance"] = cov;
  } else {
    j["covariance"] = nullptr;
  }
  if (c.model_error) {
    json me;
    std::vector<std::string> order;
    for (std::size_t i = 0; i < kNumTIModuli; ++i) order.emplace_back(kModulusNames[i]);
    me["order"] = order;
    json mat = json::array();
    for (int i = 0; i < 6; ++i) {
      json row = json::array();
      for (int k = 0; k < 6; ++k) row.push_back(c.model_error->matrix(i, k));
      mat.push_back(row);
    }
    me["matrix"] = mat;
    me["method"] = c.model_error->method;
    me["rows"] = c.model_error->n_rows;
    me["ac_beta"] = c.model_error->ac_beta;
    if (!c.model_error->scalar_growth()) {  // else the file reads as before 2026-12-15
      me["ac_beta_common"] = c.model_error->beta_common();
      me["k_gamma"] = c.model_error->k_gamma;
      me["k_ref"] = c.model_error->k_ref;
      me["k_min"] = c.model_error->k_min;
      if (std::isfinite(c.model_error->k_max)) me["k_max"] = c.model_error->k_max;
    }
    j["model_error"] = me;
  }
  json f;
  f["method"] = c.fit.method;
  // Without data points (published values, EMT) the goodness-of-fit figures
  // do not exist: write null rather than a misleading 0.
  const bool fitted = c.fit.n_points > 0;
  f["chi2"] = fitted ? json(c.fit.chi2) : json(nullptr);
  f["dof"] = fitted ? json(c.fit.dof) : json(nullptr);
  f["rms"] = fitted ? json(c.fit.rms) : json(nullptr);
  f["n_points"] = fitted ? json(c.fit.n_points) : json(nullptr);
  f["n_instances"] = fitted ? json(c.fit.n_instances) : json(nullptr);
  f["phi_zc_range"] = {c.fit.phi_zc_min, c.fit.phi_zc_max};
  f["ac_range"] = {c.fit.ac_min, c.fit.ac_max};
  f["frictions"] = c.fit.frictions;
  f["constraints"] = c.fit.constraints;
  f["s_K_zero"] = c.fit.s_K_zero;
  f["loss"] = c.fit.loss;
  j["fit"] = f;
  if (c.zc_count) j["zc_count"] = to_string(*c.zc_count);
  j["published"] = c.published;
  json prov;
  try {
    prov = json::parse(c.provenance_json.empty() ? "{}" : c.provenance_json);
  } catch (const json::exception& e) {
    throw ConfigError(std::string("calibration provenance is not valid JSON: ") + e.what());
  }
  if (!prov.is_object()) throw ConfigError("calibration provenance must be a JSON object");
  j["provenance"] = prov;
  std::string text = j.dump(2) + "\n";
  // What is written must read back: the same validation as on input (a NaN
  // would be dumped as null, a bad covariance would be refused next time).
  try {
    (void)parse_calibration(text, "(calibration being written)");
  } catch (const InputError& e) {
    throw NumericalError(std::string("refusing to write an invalid calibration: ") + e.what());
  }
  return text;
}

void write_calibration(const std::string& path, const Calibration& c) {
  write_file_atomic(path, calibration_to_json(c));
}

}  // namespace polyelastic
