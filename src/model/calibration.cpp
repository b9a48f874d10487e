#include "polyelastic/model/calibration.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <nlohmann/json.hpp>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"

namespace polyelastic {

using nlohmann::json;

namespace {

// Validation helpers: every failure names the file and the JSON key path.
struct Reader {
  const std::string& path;

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw InputError(path, 0, "key '" + key + "': " + what);
  }
  const json& member(const json& obj, const std::string& key, const std::string& where) const {
    const std::string full = where.empty() ? key : where + "." + key;
    if (!obj.is_object()) fail(where, "expected an object");
    auto it = obj.find(key);
    if (it == obj.end()) fail(full, "missing");
    return *it;
  }
  double number(const json& obj, const std::string& key, const std::string& where = "") const {
    const std::string full = where.empty() ? key : where + "." + key;
    const json& v = member(obj, key, where);
    if (!v.is_number()) fail(full, "expected a number, found " + std::string(v.type_name()));
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail(full, "not a finite number");
    return d;
  }
  std::string string(const json& obj, const std::string& key, const std::string& where = "") const {
    const std::string full = where.empty() ? key : where + "." + key;
    const json& v = member(obj, key, where);
    if (!v.is_string()) fail(full, "expected a string, found " + std::string(v.type_name()));
    return v.get<std::string>();
  }
  TIModuli moduli(const json& obj, const std::string& key) const {
    const json& v = member(obj, key, "");
    if (!v.is_object()) fail(key, "expected an object keyed C11 C22 C12 C23 C44 C55");
    TIModuli t;
    for (std::size_t i = 0; i < kNumTIModuli; ++i)
      t.set(static_cast<Modulus>(i), number(v, kModulusNames[i], key));
    for (auto it = v.begin(); it != v.end(); ++it) {
      try {
        if (modulus_from_name(it.key()) == Modulus::K) fail(key + ".K", "K has r = 1, s = 0 by definition");
      } catch (const ConfigError&) {
        fail(key + "." + it.key(), "unknown modulus");
      }
    }
    return t;
  }
};

}  // namespace

Calibration parse_calibration(const std::string& text, const std::string& path) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(path, 0, std::string("invalid JSON: ") + e.what());
  }
  Reader rd{path};
  if (!j.is_object()) rd.fail("(top level)", "expected a JSON object");
  if (j.contains("schema")) {
    const std::string schema = rd.string(j, "schema");
    if (schema != kCalibrationSchema)
      rd.fail("schema", "'" + schema + "' is not " + kCalibrationSchema);
  }
  Calibration c;
  c.shape = rd.string(j, "shape");
  c.alpha_t = rd.number(j, "alpha_t");
  if (c.alpha_t < 0 || c.alpha_t > 1) rd.fail("alpha_t", "must lie in [0, 1]");
  if (j.contains("estar_definition")) c.estar_definition = rd.string(j, "estar_definition");
  c.params.n = rd.number(j, "n");
  c.params.m = rd.number(j, "m");
  if (!(c.params.m > 0)) rd.fail("m", "must be positive (K grows with Phi Z_c)");
  c.params.r = rd.moduli(j, "r");
  c.params.s = rd.moduli(j, "s");

  const json& cov = rd.member(j, "covariance", "");
  if (!cov.is_null()) {
    // {"order": [names...], "matrix": [[...], ...]}; the order may be any
    // permutation of parameter_names(), stored back in canonical order.
    const json& order = rd.member(cov, "order", "covariance");
    const json& mat = rd.member(cov, "matrix", "covariance");
    if (!order.is_array() || order.size() != kNumModelParameters)
      rd.fail("covariance.order", "expected an array of the " +
                                      std::to_string(kNumModelParameters) + " parameter names");
    std::array<int, kNumModelParameters> idx{};
    const auto& names = parameter_names();
    for (int i = 0; i < kNumModelParameters; ++i) {
      if (!order[i].is_string()) rd.fail("covariance.order", "entries must be strings");
      const std::string nm = order[i].get<std::string>();
      int k = -1;
      for (int q = 0; q < kNumModelParameters; ++q)
        if (names[q] == nm) k = q;
      if (k < 0) rd.fail("covariance.order", "unknown parameter '" + nm + "'");
      for (int q = 0; q < i; ++q)
        if (idx[q] == k) rd.fail("covariance.order", "parameter '" + nm + "' twice");
      idx[i] = k;
    }
    if (!mat.is_array() || mat.size() != kNumModelParameters)
      rd.fail("covariance.matrix", "expected a 14 x 14 array");
    Eigen::Matrix<double, kNumModelParameters, kNumModelParameters> M;
    for (int i = 0; i < kNumModelParameters; ++i) {
      if (!mat[i].is_array() || mat[i].size() != kNumModelParameters)
        rd.fail("covariance.matrix", "row " + std::to_string(i) + " is not an array of 14 numbers");
      for (int k = 0; k < kNumModelParameters; ++k) {
        const json& v = mat[i][k];
        if (!v.is_number() || !std::isfinite(v.get<double>()))
          rd.fail("covariance.matrix", "entry [" + std::to_string(i) + "][" + std::to_string(k) +
                                           "] is not a finite number");
        M(idx[i], idx[k]) = v.get<double>();
      }
    }
    const double scale = M.cwiseAbs().maxCoeff();
    if ((M - M.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
      rd.fail("covariance.matrix", "not symmetric");
    // Positive semi-definite is required; exact zeros are allowed for
    // parameters that were held fixed (e.g. r by the consistency constraints).
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>> es(M);
    if (es.eigenvalues().minCoeff() < -1e-10 * std::max(scale, 1e-300))
      rd.fail("covariance.matrix", "not positive semi-definite (smallest eigenvalue " +
                                       std::to_string(es.eigenvalues().minCoeff()) + ")");
    c.covariance = M;
  }

  if (j.contains("fit")) {
    const json& f = j["fit"];
    if (!f.is_object()) rd.fail("fit", "expected an object");
    auto num = [&](const char* k, double& out) {
      if (f.contains(k)) out = rd.number(f, k, "fit");
    };
    auto integer = [&](const char* k, int& out) {
      if (f.contains(k)) {
        const double v = rd.number(f, k, "fit");
        if (v != std::floor(v) || v < 0) rd.fail(std::string("fit.") + k, "expected a non-negative integer");
        out = static_cast<int>(v);
      }
    };
    if (f.contains("method")) c.fit.method = rd.string(f, "method", "fit");
    num("chi2", c.fit.chi2);
    integer("dof", c.fit.dof);
    num("rms", c.fit.rms);
    integer("n_points", c.fit.n_points);
    integer("n_instances", c.fit.n_instances);
    if (f.contains("phi_zc_range")) {
      const json& r = f["phi_zc_range"];
      if (!r.is_array() || r.size() != 2 || !r[0].is_number() || !r[1].is_number())
        rd.fail("fit.phi_zc_range", "expected [min, max]");
      c.fit.phi_zc_min = r[0].get<double>();
      c.fit.phi_zc_max = r[1].get<double>();
    }
    if (f.contains("ac_range")) {
      const json& r = f["ac_range"];
      if (!r.is_array() || r.size() != 2 || !r[0].is_number() || !r[1].is_number())
        rd.fail("fit.ac_range", "expected [min, max]");
      c.fit.ac_min = r[0].get<double>();
      c.fit.ac_max = r[1].get<double>();
    }
    if (f.contains("frictions")) {
      const json& r = f["frictions"];
      if (!r.is_array()) rd.fail("fit.frictions", "expected an array of numbers");
      for (const auto& v : r) {
        if (!v.is_number()) rd.fail("fit.frictions", "expected an array of numbers");
        c.fit.frictions.push_back(v.get<double>());
      }
    }
    if (f.contains("constraints")) {
      if (!f["constraints"].is_boolean()) rd.fail("fit.constraints", "expected true or false");
      c.fit.constraints = f["constraints"].get<bool>();
    }
    if (f.contains("loss")) c.fit.loss = rd.string(f, "loss", "fit");
  }
  if (j.contains("published")) {
    if (!j["published"].is_boolean()) rd.fail("published", "expected true or false");
    c.published = j["published"].get<bool>();
  }
  if (j.contains("provenance")) {
    if (!j["provenance"].is_object()) rd.fail("provenance", "expected an object");
    c.provenance_json = j["provenance"].dump();
  }
  return c;
}

Calibration read_calibration(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open calibration file");
  std::ostringstream ss;
  ss << f.rdbuf();
  return parse_calibration(ss.str(), path);
}

std::string calibration_to_json(const Calibration& c) {
  json j;
  j["schema"] = kCalibrationSchema;
  j["shape"] = c.shape;
  j["alpha_t"] = c.alpha_t;
  j["estar_definition"] = c.estar_definition;
  j["n"] = c.params.n;
  j["m"] = c.params.m;
  json r = json::object(), s = json::object();
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    r[kModulusNames[i]] = c.params.r.get(static_cast<Modulus>(i));
    s[kModulusNames[i]] = c.params.s.get(static_cast<Modulus>(i));
  }
  j["r"] = r;
  j["s"] = s;
  if (c.covariance) {
    json cov;
    cov["order"] = parameter_names();
    json mat = json::array();
    for (int i = 0; i < kNumModelParameters; ++i) {
      json row = json::array();
      for (int k = 0; k < kNumModelParameters; ++k) row.push_back((*c.covariance)(i, k));
      mat.push_back(row);
    }
    cov["matrix"] = mat;
    j["covariance"] = cov;
  } else {
    j["covariance"] = nullptr;
  }
  json f;
  f["method"] = c.fit.method;
  f["chi2"] = c.fit.chi2;
  f["dof"] = c.fit.dof;
  f["rms"] = c.fit.rms;
  f["n_points"] = c.fit.n_points;
  f["n_instances"] = c.fit.n_instances;
  f["phi_zc_range"] = {c.fit.phi_zc_min, c.fit.phi_zc_max};
  f["ac_range"] = {c.fit.ac_min, c.fit.ac_max};
  f["frictions"] = c.fit.frictions;
  f["constraints"] = c.fit.constraints;
  f["loss"] = c.fit.loss;
  j["fit"] = f;
  j["published"] = c.published;
  j["provenance"] = json::parse(c.provenance_json.empty() ? "{}" : c.provenance_json);
  return j.dump(2) + "\n";
}

void write_calibration(const std::string& path, const Calibration& c) {
  write_file_atomic(path, calibration_to_json(c));
}

}  // namespace polyelastic
