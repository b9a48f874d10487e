#include "polyelastic/inverse/output.hpp"

#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

namespace polyelastic {

namespace {

std::string num(double v) {
  if (!std::isfinite(v)) return {};
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string fixed(double v, int prec, int width) {
  char buf[64];
  if (!std::isfinite(v)) {
    std::snprintf(buf, sizeof buf, "%*s", width, "-");
  } else {
    std::snprintf(buf, sizeof buf, "%*.*f", width, prec, v);
  }
  return buf;
}

nlohmann::json jnum(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json jest(const Estimate& e) {
  if (!e.available) return nullptr;
  return {{"value", jnum(e.value)}, {"sigma", jnum(e.sigma)}, {"lower", jnum(e.lower)}, {"upper", jnum(e.upper)}};
}

std::string uncertainty_note(const Inverter& inv) {
  const auto& o = inv.options();
  std::string s = o.monte_carlo_samples > 0
                      ? "Monte-Carlo (" + std::to_string(o.monte_carlo_samples) +
                            " resamples, gsl_rng_mt19937, seed " + std::to_string(o.seed) + ")"
                      : std::string("linearized");
  if (inv.propagates_calibration())
    s += "; calibration covariance propagated";
  else if (!inv.calibration().covariance)
    s += "; the calibration has no covariance (" +
         std::string(inv.calibration().published ? "published values" : "none stored") +
         "): intervals reflect measurement errors only";
  else
    s += "; calibration covariance NOT propagated (asked)";
  if (inv.uses_model_error())
    s += "; model-error covariance of Eq. 29 (" + inv.calibration().model_error->method +
         ", correlated across moduli" + inv.calibration().model_error->growth_text() + ") added";
  else if (inv.calibration().model_error)
    s += "; model-error covariance NOT added (asked)";
  if (inv.calibration().params.friction_dependent())
    s += "; friction slope of the anisotropy (Eq. 29': s_ij + t_ij mu) at each row's mu";
  return s;
}

// Which particles the calibration's Phi Z_c, and so the Z_c inverted with it,
// counts (Calibration::zc_count; docs/calibrate.md, "Which particles Z_c counts").
std::string zc_count_note(const Calibration& c) {
  if (c.zc_count)
    return *c.zc_count == ZcCount::AllParticles ? "over all particles (rattlers included), as the calibration's fit"
                                                : "over non-rattlers, as the calibration's fit";
  return c.published ? "not stated by the calibration (published rows; the paper's fit of Table 1 is reproduced "
                       "with Z_c over non-rattlers, docs/calibrate.md)"
                     : "not stated by the calibration (fits before 2026-12-14 counted non-rattlers)";
}

// How many packings the calibration was fitted to, from the provenance `fit`
// writes (between_packings); "" for calibrations without it (published rows,
// older files). With one packing the parameters' sigma misses the spread
// between packings, which for small polyhedral packings is several sigma
// (docs/calibrate.md, "Spread between packings").
std::string packings_note(const Calibration& c, int* packings) {
  *packings = 0;
  nlohmann::json prov;
  try {
    prov = nlohmann::json::parse(c.provenance_json);
  } catch (const nlohmann::json::exception&) {
    return "";
  }
  if (!prov.is_object() || !prov.contains("between_packings") || !prov["between_packings"].is_object()) return "";
  const auto& bp = prov["between_packings"];
  if (!bp.contains("packings") || !bp["packings"].is_number_integer()) return "";
  *packings = bp["packings"].get<int>();
  if (*packings == 1)
    return "fitted to 1 packing: the calibration's sigma does not include the spread between packings, "
           "which can be several sigma (docs/calibrate.md, \"Spread between packings\")";
  if (*packings >= 2 && bp.contains("se") && bp["se"].is_object() && bp["se"].contains("n") &&
      bp["se"]["n"].is_number()) {
    char b[200];
    std::snprintf(b, sizeof b, "fitted to %d packings; spread between them (jackknife se) of n %.3g", *packings,
                  bp["se"]["n"].get<double>());
    std::string r = b;
    if (c.covariance) {
      std::snprintf(b, sizeof b, " against sigma %.3g", std::sqrt((*c.covariance)(kIndexN, kIndexN)));
      r += b;
    }
    return r;
  }
  return *packings >= 2 ? "fitted to " + std::to_string(*packings) + " packings" : "";
}

std::string default_sigma_note(const InverseOptions& o) {
  char buf[120];
  if (o.sigma_abs > 0)
    std::snprintf(buf, sizeof buf, "%g (input unit) absolute", o.sigma_abs);
  else
    std::snprintf(buf, sizeof buf, "%g %% of the measured value", 100.0 * o.sigma_rel);
  return buf;
}

}  // namespace

const std::vector<std::string>& result_columns() {
  static const std::vector<std::string> c = {
      "id",          "phi_zc",      "phi_zc_sigma", "zc",      "zc_sigma", "ac",
      "ac_sigma",    "corr_phi_zc_ac", "phi_zc_lo95", "phi_zc_hi95", "zc_lo95", "zc_hi95",
      "ac_lo95",     "ac_hi95",     "chi2",         "dof",     "p_value",  "flags"};
  return c;
}

std::string results_to_csv(const std::vector<InverseResult>& results) {
  std::string out;
  for (std::size_t i = 0; i < result_columns().size(); ++i) out += (i ? "," : "") + result_columns()[i];
  out += "\n";
  for (const auto& r : results) {
    const bool fitted = r.status == InverseStatus::kConverged;
    auto val = [&](const Estimate& e, double Estimate::*field) {
      return (fitted && e.available) ? num(e.*field) : std::string();
    };
    const std::vector<std::string> cells = {
        r.id,
        val(r.phi_zc, &Estimate::value),
        val(r.phi_zc, &Estimate::sigma),
        val(r.zc, &Estimate::value),
        val(r.zc, &Estimate::sigma),
        val(r.ac, &Estimate::value),
        val(r.ac, &Estimate::sigma),
        fitted ? num(r.corr_phi_zc_ac) : "",
        val(r.phi_zc, &Estimate::lower),
        val(r.phi_zc, &Estimate::upper),
        val(r.zc, &Estimate::lower),
        val(r.zc, &Estimate::upper),
        val(r.ac, &Estimate::lower),
        val(r.ac, &Estimate::upper),
        fitted ? num(r.chi2) : "",
        fitted ? std::to_string(r.dof) : "",
        fitted ? num(r.p_value) : "",
        r.flags_string()};
    for (std::size_t i = 0; i < cells.size(); ++i) out += (i ? "," : "") + cells[i];
    out += "\n";
  }
  return out;
}

std::string results_to_json(const Inverter& inv, const InversionContext& ctx,
                            const std::vector<InverseResult>& results, const std::vector<TrendSummary>& trends) {
  using nlohmann::json;
  const auto& c = inv.calibration();
  const auto& o = inv.options();
  json j;
  j["schema"] = "polyelastic.inversion/1";
  j["calibration"] = {{"path", ctx.calibration_path},   {"shape", c.shape},
                      {"alpha_t", c.alpha_t},           {"published", c.published},
                      {"has_covariance", c.covariance.has_value()},
                      {"zc_count", c.zc_count ? json(to_string(*c.zc_count)) : json(nullptr)},
                      {"zc_count_note", zc_count_note(c)}};
  int packings = 0;
  if (const std::string pn = packings_note(c, &packings); !pn.empty())
    j["calibration"]["packings"] = {{"count", packings}, {"note", pn}};
  j["measurements"] = ctx.measurements_source;
  j["options"] = {{"sigma_rel", o.sigma_rel},
                  {"sigma_abs", o.sigma_abs},
                  {"estar", o.estar},
                  {"calibration_covariance_propagated", inv.propagates_calibration()},
                  {"model_error_used", inv.uses_model_error()},
                  {"monte_carlo_samples", o.monte_carlo_samples},
                  {"seed", o.seed},
                  {"confidence", o.confidence},
                  {"sigma_estar_rel", o.sigma_estar_rel},
                  {"hertz", o.hertz.enabled ? json{{"E", o.hertz.E}, {"sigma_E", o.hertz.sigma_E},
                                                   {"nu", o.hertz.nu}, {"sigma_nu", o.hertz.sigma_nu},
                                                   {"prefactor", o.hertz.prefactor}}
                                            : json(nullptr)},
                  {"ac_bounds", {o.ac_lower, o.ac_upper}},
                  {"phi_zc_lower_bound", inv.phi_zc_lower_bound()}};
  j["uncertainty"] = uncertainty_note(inv);
  json arr = json::array();
  for (const auto& r : results) {
    json f = json::array();
    for (int b = 0; b < kNumInverseFlags; ++b)
      if (r.has(static_cast<InverseFlag>(1u << b))) f.push_back(flag_name(static_cast<InverseFlag>(1u << b)));
    const bool fitted = r.status == InverseStatus::kConverged;
    arr.push_back({{"id", r.id},
                   {"status", status_name(r.status)},
                   {"message", r.message},
                   {"n_moduli", r.n_moduli},
                   {"phi_zc", fitted ? jest(r.phi_zc) : json(nullptr)},
                   {"zc", fitted ? jest(r.zc) : json(nullptr)},
                   {"ac", fitted ? jest(r.ac) : json(nullptr)},
                   {"corr_phi_zc_ac", fitted ? jnum(r.corr_phi_zc_ac) : json(nullptr)},
                   {"chi2", fitted ? jnum(r.chi2) : json(nullptr)},
                   {"dof", r.dof},
                   {"p_value", fitted ? jnum(r.p_value) : json(nullptr)},
                   {"iterations", r.iterations},
                   {"monte_carlo_samples_used", r.mc_samples_used},
                   {"estar", fitted ? jnum(r.estar) : json(nullptr)},
                   {"flags", f}});
  }
  j["results"] = arr;
  json tr = json::array();
  for (const auto& t : trends)
    tr.push_back({{"specimen", t.specimen}, {"quantity", t.quantity}, {"variable", t.variable}, {"n", t.n},
                  {"first", jnum(t.first)}, {"last", jnum(t.last)}, {"mean", jnum(t.mean)},
                  {"mean_sigma", jnum(t.mean_sigma)}, {"chi2_constant", jnum(t.chi2_constant)}, {"dof", t.dof},
                  {"p_constant", jnum(t.p_constant)}, {"slope", jnum(t.slope)},
                  {"slope_sigma", jnum(t.slope_sigma)}});
  j["trends"] = tr;
  return j.dump(2) + "\n";
}

std::string results_to_table(const Inverter& inv, const InversionContext& ctx,
                             const std::vector<InverseResult>& results, const std::vector<TrendSummary>& trends) {
  const auto& c = inv.calibration();
  const auto& o = inv.options();
  std::string out;
  char line[512];
  std::snprintf(line, sizeof line, "calibration  %s (shape %s, alpha_t %g%s)\n", ctx.calibration_path.c_str(),
                c.shape.c_str(), c.alpha_t, c.published ? ", published values" : "");
  out += line;
  out += "Z_c count    " + zc_count_note(c) + "\n";
  int packings = 0;
  if (const std::string pn = packings_note(c, &packings); !pn.empty()) out += "packings     " + pn + "\n";
  out += "measurements " + ctx.measurements_source + "\n";
  out += "uncertainty  " + uncertainty_note(inv) + "\n";
  out += "sigma        " + default_sigma_note(o) + " for moduli without their own sigma";
  if (o.hertz.enabled) {
    out += "; Hertz-Mindlin E* = " + num(o.hertz.prefactor) + " Etilde (p/(Etilde Phi Z_c))^(1/3), E = " +
           num(o.hertz.E) + " +- " + num(o.hertz.sigma_E) + ", nu = " + num(o.hertz.nu) + " +- " +
           num(o.hertz.sigma_nu);
  } else if (o.estar != 1.0) {
    out += "; moduli divided by E* = " + num(o.estar);
    if (o.sigma_estar_rel > 0) out += " (+- " + num(100 * o.sigma_estar_rel) + " %)";
  }
  out += "\n";
  const bool show_estar = o.hertz.enabled || o.estar != 1.0;
  const int pct = static_cast<int>(std::lround(100 * o.confidence));
  std::snprintf(line, sizeof line, "%-12s %17s %17s %17s %17s %17s %17s %6s %8s %3s %7s %s %s\n", "id",
                "PhiZc +- sigma", ("PhiZc " + std::to_string(pct) + "%").c_str(), "Zc +- sigma",
                ("Zc " + std::to_string(pct) + "%").c_str(), "ac +- sigma",
                ("ac " + std::to_string(pct) + "%").c_str(), "corr", "chi2", "dof", "p",
                show_estar ? "               E*" : "", " flags");
  out += line;
  for (const auto& r : results) {
    auto pm = [](const Estimate& e, int prec) {
      if (!e.available) return std::string("                -");
      return fixed(e.value, prec, 8) + " " + fixed(e.sigma, prec, 8);
    };
    auto ci = [](const Estimate& e, int prec) {
      if (!e.available) return std::string("                -");
      return fixed(e.lower, prec, 8) + " " + fixed(e.upper, prec, 8);
    };
    std::string flags = r.flags_string();
    if (r.status != InverseStatus::kConverged) {
      std::snprintf(line, sizeof line, "%-12s %s: %s%s%s\n", r.id.c_str(), status_name(r.status), r.message.c_str(),
                    flags.empty() ? "" : "  flags: ", flags.c_str());
      out += line;
      continue;
    }
    char es[32] = "";
    if (show_estar) std::snprintf(es, sizeof es, " %16.5g", r.estar);
    std::snprintf(line, sizeof line, "%-12s %s %s %s %s %s %s %6s %8s %3d %7s%s  %s\n", r.id.c_str(),
                  pm(r.phi_zc, 3).c_str(), ci(r.phi_zc, 3).c_str(), pm(r.zc, 3).c_str(), ci(r.zc, 3).c_str(),
                  pm(r.ac, 4).c_str(), ci(r.ac, 4).c_str(), fixed(r.corr_phi_zc_ac, 2, 6).c_str(),
                  fixed(r.chi2, 2, 8).c_str(), r.dof, fixed(r.p_value, 3, 7).c_str(), es, flags.c_str());
    out += line;
  }
  if (!trends.empty()) {
    out += "\ntrend per specimen (rows treated as independent; slope per Pa of p when --unit is given, else per unit of p or per row)\n";
    std::snprintf(line, sizeof line, "%-12s %-7s %-4s %3s %10s %10s %10s %10s %8s %7s %12s %12s\n", "specimen",
                  "qty", "var", "n", "first", "last", "mean", "+- sigma", "chi2", "p_const", "slope",
                  "+- sigma");
    out += line;
    for (const auto& t : trends) {
      std::snprintf(line, sizeof line, "%-12s %-7s %-4s %3d %10.4f %10.4f %10.4f %10.4f %8.2f %7.3f %12.4g %12.4g\n",
                    t.specimen.c_str(), t.quantity.c_str(), t.variable.c_str(), t.n, t.first, t.last, t.mean,
                    t.mean_sigma, t.chi2_constant, t.p_constant, t.slope, t.slope_sigma);
      out += line;
    }
  }
  return out;
}

}  // namespace polyelastic
