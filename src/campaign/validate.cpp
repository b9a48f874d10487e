#include "polyelastic/campaign/validate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "polyelastic/common/error.hpp"
#include "polyelastic/fit/fit.hpp"

namespace polyelastic {

const char* to_string(SigmaSource s) {
  switch (s) {
    case SigmaSource::kGiven: return "given";
    case SigmaSource::kCalibration: return "calibration";
    case SigmaSource::kResiduals: return "pre-peak residuals";
    case SigmaSource::kModelError: return "calibration model-error covariance";
  }
  return "unknown";
}

void ValidateOptions::validate() const {
  if (sigma_rel && !(std::isfinite(*sigma_rel) && *sigma_rel > 0 && *sigma_rel < 1))
    throw ConfigError("sigma_rel must lie in (0, 1) (a relative standard error)");
  if (!(confidence > 0 && confidence < 1)) throw ConfigError("confidence must lie in (0, 1)");
  if (alpha_t && !(std::isfinite(*alpha_t) && *alpha_t >= 0 && *alpha_t <= 1))
    throw ConfigError("alpha_t must lie in [0, 1]");
  if (peak_tolerance && !(*peak_tolerance >= 0 && *peak_tolerance < 0.5))
    throw ConfigError("--peak-tolerance must lie in [0, 0.5)");
}

namespace {

// Accumulates mean, max |.| and RMS.
struct Acc {
  std::size_t n = 0;
  double sum = 0, sum2 = 0, max_abs = 0;
  void add(double e) {
    ++n;
    sum += e;
    sum2 += e * e;
    max_abs = std::max(max_abs, std::abs(e));
  }
  ErrorStats stats() const {
    ErrorStats s;
    s.n = n;
    if (n > 0) {
      s.mean = sum / static_cast<double>(n);
      s.rms = std::sqrt(sum2 / static_cast<double>(n));
      s.max_abs = max_abs;
    }
    return s;
  }
};

// The calibration's provenance as JSON; an empty object when it has none or
// it does not parse (published and EMT rows, hand-written files).
nlohmann::json provenance_of(const Calibration& c) {
  try {
    nlohmann::json prov = nlohmann::json::parse(c.provenance_json);
    if (prov.is_object()) return prov;
  } catch (const nlohmann::json::exception&) {
  }
  return nlohmann::json::object();
}

// Per-modulus relative sigma recorded by `polyelastic fit` in the provenance
// ("sigma_rel": {"C11": ..., ...}); nullopt unless all six are there.
std::optional<std::array<double, kNumTIModuli>> recorded_sigma(const nlohmann::json& prov) {
  if (!prov.contains("sigma_rel") || !prov["sigma_rel"].is_object()) return std::nullopt;
  std::array<double, kNumTIModuli> s{};
  for (std::size_t j = 0; j < kNumTIModuli; ++j) {
    const auto it = prov["sigma_rel"].find(kModulusNames[j]);
    if (it == prov["sigma_rel"].end() || !it->is_number()) return std::nullopt;
    s[j] = it->get<double>();
    if (!(std::isfinite(s[j]) && s[j] > 0)) return std::nullopt;
  }
  return s;
}

// The pre-peak tolerance `polyelastic fit` recorded (inputs[].peak_tolerance,
// the same for every input); 0 when there is none (older files, published rows).
double recorded_peak_tolerance(const nlohmann::json& prov) {
  if (!prov.contains("inputs") || !prov["inputs"].is_array()) return 0;
  for (const auto& in : prov["inputs"])
    if (in.is_object() && in.contains("peak_tolerance") && in["peak_tolerance"].is_number()) {
      const double t = in["peak_tolerance"].get<double>();
      return t >= 0 && t < 0.5 ? t : 0;
    }
  return 0;
}

// The smallest packing the calibration was fitted to (inputs[].particles,
// recorded by `polyelastic fit` since 2026-12-14); nullopt when not recorded.
std::optional<long> recorded_min_particles(const nlohmann::json& prov) {
  if (!prov.contains("inputs") || !prov["inputs"].is_array()) return std::nullopt;
  std::optional<long> n;
  for (const auto& in : prov["inputs"])
    if (in.is_object() && in.contains("particles") && in["particles"].is_number_integer()) {
      const long v = in["particles"].get<long>();
      if (v > 0 && (!n || v < *n)) n = v;
    }
  return n;
}

// Over the pre- or post-peak rows of the files keep(file) accepts (all when empty).
// A row whose inversion gave both Z_c and a_c: the rows coverages count.
bool inverted(const ValidateRow& r) {
  const InverseResult& inv = r.inversion;
  return inv.status == InverseStatus::kConverged && inv.zc.available && inv.ac.available;
}

InversionStats inversion_stats(const std::vector<ValidateRow>& rows, bool pre,
                               const std::function<bool(std::size_t)>& keep = {}) {
  InversionStats st;
  Acc zc, ac;
  double chi = 0;
  std::size_t nchi = 0;
  for (const ValidateRow& r : rows) {
    if (r.pre_peak != pre || (keep && !keep(r.file))) continue;
    ++st.n_rows;
    const InverseResult& inv = r.inversion;
    if (!inverted(r)) continue;
    ++st.n_inverted;
    if (inv.flags != 0) ++st.n_flagged;
    zc.add(inv.zc.value - r.zc);
    ac.add(inv.ac.value - r.ac);
    st.zc_covered += r.zc_covered ? 1 : 0;
    st.ac_covered += r.ac_covered ? 1 : 0;
    if (inv.dof > 0) {
      chi += inv.chi2 / inv.dof;
      ++nchi;
    }
  }
  st.zc = zc.stats();
  st.ac = ac.stats();
  if (st.n_inverted > 0) {
    st.zc_coverage = static_cast<double>(st.zc_covered) / static_cast<double>(st.n_inverted);
    st.ac_coverage = static_cast<double>(st.ac_covered) / static_cast<double>(st.n_inverted);
  }
  if (nchi > 0) st.mean_chi2_over_dof = chi / static_cast<double>(nchi);
  return st;
}

// Leave-one-packing-out jackknife of the coverages of the rows in `st`
// (pre- or post-peak): se^2 = (G - 1)/G sum_g (c_(g) - mean)^2, c_(g) the
// coverage without packing g's rows. The rows of one packing are correlated
// (its offset from Eq. 29 is common to them), so this, not the binomial
// sqrt(c (1 - c) / n), is the uncertainty of a coverage from few packings.
void coverage_jackknife(const std::vector<ValidateRow>& rows, bool pre, const std::vector<std::string>& group_of,
                        InversionStats& st) {
  struct Count { double n = 0, zc = 0, ac = 0; };
  std::map<std::string, Count> by;
  Count all;
  for (const ValidateRow& r : rows) {
    if (r.pre_peak != pre || !inverted(r)) continue;
    Count& c = by[group_of[r.file]];
    c.n += 1;
    c.zc += r.zc_covered ? 1 : 0;
    c.ac += r.ac_covered ? 1 : 0;
    all.n += 1;
    all.zc += r.zc_covered ? 1 : 0;
    all.ac += r.ac_covered ? 1 : 0;
  }
  st.coverage_groups = static_cast<int>(by.size());
  if (by.size() < 2) return;
  std::vector<double> zc, ac;
  for (const auto& [key, c] : by) {
    if (!(all.n - c.n > 0)) return;
    zc.push_back((all.zc - c.zc) / (all.n - c.n));
    ac.push_back((all.ac - c.ac) / (all.n - c.n));
  }
  auto se = [](const std::vector<double>& v) {
    const double G = static_cast<double>(v.size());
    double mean = 0, ss = 0;
    for (double x : v) mean += x / G;
    for (double x : v) ss += (x - mean) * (x - mean);
    return std::sqrt((G - 1) / G * ss);
  };
  st.zc_coverage_se = se(zc);
  st.ac_coverage_se = se(ac);
}

}  // namespace

ValidateSummary validate(const Calibration& cal, const std::vector<Trajectory>& trajs_in,
                         const ValidateOptions& o) {
  o.validate();
  // Phi Z_c and the true Z_c of every row in the count of the calibration.
  const ZcCount count = cal.zc_count.value_or(ZcCount::NonRattlers);
  std::vector<Trajectory> counted;
  if (count != ZcCount::NonRattlers)
    for (const auto& t : trajs_in) counted.push_back(with_zc_count(t, count));
  const std::vector<Trajectory>& trajs = count != ZcCount::NonRattlers ? counted : trajs_in;
  if (o.alpha_t && std::abs(*o.alpha_t - cal.alpha_t) > 1e-9)
    throw InputError("calibration", 0,
                     "calibration is for alpha_t = " + std::to_string(cal.alpha_t) + ", but alpha_t = " +
                         std::to_string(*o.alpha_t) + " was asked");
  if (trajs.empty()) throw InputError("trajectories", 0, "no trajectory given");
  ValidateSummary S;
  S.confidence = o.confidence;
  const nlohmann::json prov = provenance_of(cal);
  S.calibration_particles = recorded_min_particles(prov);

  FitOptions sel_opt;  // the fit's own pre-peak rule, so both sides agree on "pre-peak"
  sel_opt.selection = RowSelection::PrePeak;
  sel_opt.peak_tolerance = o.peak_tolerance ? *o.peak_tolerance : recorded_peak_tolerance(prov);
  std::vector<double> file_mu;  // interparticle friction of each file (NaN = not recorded)
  for (std::size_t f = 0; f < trajs.size(); ++f) {
    const Trajectory& t = trajs[f];
    S.files.push_back(t.path);
    S.file_particles.push_back(t.rows.empty() ? 0 : t.rows.front().n_particles);
    const auto shape = t.meta("shape");
    if (shape && !cal.shape.empty() && cal.shape != "any" && *shape != cal.shape)
      throw InputError(t.path, 0,
                       "trajectory is for shape '" + *shape + "', the calibration for '" + cal.shape + "'");
    const auto at = t.meta_number("alpha_t");
    if (at && std::abs(*at - cal.alpha_t) > 1e-9)
      throw InputError(t.path, 0,
                       "trajectory has alpha_t = " + std::to_string(*at) + ", the calibration is for " +
                           std::to_string(cal.alpha_t));
    // The friction of the run: Eq. 29' of a friction-slope calibration needs it.
    const double mu = t.friction();
    if (cal.params.friction_dependent() && !(mu == mu))
      throw InputError(t.path, 0, "no 'mu' metadata: the calibration has a friction slope (t_ij, Eq. 29'), "
                                  "whose moduli depend on the run's interparticle friction");
    file_mu.push_back(mu);
    const FileSelection sel = select_rows(t, sel_opt);
    S.peak_rows.push_back(sel.peak_row);
    for (std::size_t i = 0; i < t.rows.size(); ++i) {
      const TrajectoryRow& tr = t.rows[i];
      ValidateRow r;
      r.file = f;
      r.row = i;
      r.line = i < t.row_line.size() ? t.row_line[i] : 0;
      r.pre_peak = sel.used[i];
      r.eps_q = tr.eps_q;
      r.q_over_p = tr.q_over_p;
      r.phi = tr.phi;
      r.zc = tr.zc;
      r.ac = tr.ac;
      const auto y = tr.moduli();
      for (std::size_t j = 0; j < kNumTIModuli; ++j)
        if (!(y[j] > 0))
          throw InputError(t.path, r.line,
                           std::string(kModulusNames[j]) + " = " + std::to_string(y[j]) +
                               " is not positive: relative errors and the inversion need positive moduli");
      if (!(tr.K > 0)) throw InputError(t.path, r.line, "K = " + std::to_string(tr.K) + " is not positive");
      // Eq. 29 for C11..C55, and K as the rows measure it: Eq. 23 of those
      // predictions, (n + m Phi Z_c)(1 + s_K a_c). That is Eq. 27 only when
      // s_K = sum_w s = 0 (the paper's two-stage fit, --constraints); a joint
      // fit's s_K is free, and Eq. 27 alone then misses K by s_K a_c, which is
      // kept apart (eq27_*) as a check of Eq. 27.
      const TIModuli pred = cal.params.moduli(tr.phi_zc(), tr.ac, mu);
      for (std::size_t j = 0; j < kNumModuli; ++j) {
        const auto id = static_cast<Modulus>(j);
        r.predicted[j] = j < kNumTIModuli ? pred.get(id) : pred.K();
        const double meas = j < kNumTIModuli ? y[j] : tr.K;
        r.rel_error[j] = (r.predicted[j] - meas) / meas;
      }
      r.eq27_rel_error = (cal.params.bulk(tr.phi_zc()) - tr.K) / tr.K;
      S.rows.push_back(std::move(r));
    }
  }
  if (S.rows.empty()) {
    S.status = ValidateStatus::kNoRows;
    S.message = "the trajectories have no rows";
    return S;
  }

  // Forward errors.
  std::array<Acc, kNumModuli> pre{}, post{};
  Acc pre27, post27;
  for (const ValidateRow& r : S.rows) {
    for (std::size_t j = 0; j < kNumModuli; ++j) (r.pre_peak ? pre : post)[j].add(r.rel_error[j]);
    (r.pre_peak ? pre27 : post27).add(r.eq27_rel_error);
  }
  for (std::size_t j = 0; j < kNumModuli; ++j) {
    S.pre_peak_error[j] = pre[j].stats();
    S.post_peak_error[j] = post[j].stats();
  }
  S.s_K = cal.params.s.K();
  S.eq27_pre_peak_error = pre27.stats();
  S.eq27_post_peak_error = post27.stats();

  // Sigma of each modulus for the inversion (docs/validate.md, "Which sigma").
  const bool use_model_error = o.model_error && cal.model_error.has_value();
  if (use_model_error) {
    // The simulated moduli have no measurement error beyond what the fit's
    // model-error covariance already describes (it was estimated from the
    // same kind of rows): D_meas = 0, or --sigma-rel on top when given.
    S.sigma_rel.fill(o.sigma_rel ? *o.sigma_rel : 0.0);
    S.sigma_source = SigmaSource::kModelError;
    for (std::size_t j = 0; j < kNumTIModuli; ++j)
      S.model_error_sd[j] = std::sqrt(cal.model_error->matrix(static_cast<int>(j), static_cast<int>(j)));
  } else if (o.sigma_rel) {
    S.sigma_rel.fill(*o.sigma_rel);
    S.sigma_source = SigmaSource::kGiven;
  } else if (const auto rec = recorded_sigma(prov)) {
    S.sigma_rel = *rec;
    S.sigma_source = SigmaSource::kCalibration;
  } else {
    // Noise model C_obs = C (1 + sigma e): sigma^2 = mean ((C_obs - C)/C)^2
    // over the pre-peak rows, with C predicted from the true state.
    std::array<double, kNumTIModuli> ss{};
    std::size_t n = 0;
    for (const ValidateRow& r : S.rows) {
      if (!r.pre_peak) continue;
      ++n;
      const auto y = trajs[r.file].rows[r.row].moduli();
      for (std::size_t j = 0; j < kNumTIModuli; ++j) {
        const double e = (y[j] - r.predicted[j]) / r.predicted[j];
        ss[j] += e * e;
      }
    }
    if (n < 2)
      throw InputError(S.files.front(), 0,
                       "fewer than 2 pre-peak rows: cannot estimate the moduli's sigma from the residuals; "
                       "give --sigma-rel");
    for (std::size_t j = 0; j < kNumTIModuli; ++j) {
      S.sigma_rel[j] = std::sqrt(ss[j] / static_cast<double>(n));
      if (!(S.sigma_rel[j] > 0 && std::isfinite(S.sigma_rel[j])))
        throw NumericalError(std::string("the pre-peak residuals of ") + kModulusNames[j] +
                             " are all zero or not finite: give --sigma-rel");
    }
    S.sigma_source = SigmaSource::kResiduals;
  }

  // Inversion of each row's C11..C55 with Phi given (exact: sigma_Phi = 0).
  InverseOptions io;
  io.confidence = o.confidence;
  io.propagate_calibration = o.propagate_calibration;
  io.model_error = use_model_error;
  const Inverter inv(cal, io);
  S.calibration_propagated = inv.propagates_calibration();
  S.model_error_used = inv.uses_model_error();
  if (S.model_error_used) {
    S.model_error_method = cal.model_error->method;
    S.model_error_ac_beta = cal.model_error->ac_beta;
    S.model_error_ac_beta_common = cal.model_error->beta_common();
    S.model_error_k_gamma = cal.model_error->k_gamma;
    S.model_error_k_ref = cal.model_error->k_ref;
    S.model_error_growth = cal.model_error->growth_text();
  }
  for (std::size_t k = 0; k < S.rows.size(); ++k) {
    ValidateRow& r = S.rows[k];
    const TrajectoryRow& tr = trajs[r.file].rows[r.row];
    Measurement m;
    m.id = trajs[r.file].path + ":" + std::to_string(r.line);
    m.line = r.line;
    m.phi = tr.phi;
    m.friction = file_mu[r.file];
    const auto y = tr.moduli();
    for (std::size_t j = 0; j < kNumTIModuli; ++j)
      m.set(static_cast<Modulus>(j), y[j], S.sigma_rel[j] * y[j]);
    r.inversion = inv.invert(m, k);
    const InverseResult& ir = r.inversion;
    if (ir.status == InverseStatus::kConverged) {
      r.zc_covered = ir.zc.available && ir.zc.lower <= r.zc && r.zc <= ir.zc.upper;
      r.ac_covered = ir.ac.available && ir.ac.lower <= r.ac && r.ac <= ir.ac.upper;
    }
  }
  S.pre_peak = inversion_stats(S.rows, true);
  S.post_peak = inversion_stats(S.rows, false);
  {
    // The coverages' standard error over packings (InversionStats::zc_coverage_se).
    std::vector<std::string> group_of(trajs.size());
    for (std::size_t f = 0; f < trajs.size(); ++f) {
      group_of[f] = packing_key(trajs[f]);
      if (group_of[f].empty()) group_of[f] = "file:" + trajs[f].path;
    }
    coverage_jackknife(S.rows, true, group_of, S.pre_peak);
    coverage_jackknife(S.rows, false, group_of, S.post_peak);
  }
  for (std::size_t f = 0; f < S.files.size(); ++f)
    S.pre_peak_by_file.push_back(inversion_stats(S.rows, true, [f](std::size_t g) { return g == f; }));

  // The calibration's error model (its model-error covariance or recorded
  // sigmas) is the scatter of its own packings about Eq. 29. Smaller packings
  // scatter more (finite-size fluctuations), so its intervals are too narrow
  // for them: docs/validate.md, "Packing size", has the measurement.
  const bool calibration_errors =
      S.sigma_source == SigmaSource::kModelError || S.sigma_source == SigmaSource::kCalibration;
  if (calibration_errors && S.calibration_particles)
    for (std::size_t f = 0; f < S.files.size(); ++f)
      if (S.file_particles[f] > 0 && S.file_particles[f] < *S.calibration_particles)
        S.notes.push_back(S.files[f] + ": a packing of N = " + std::to_string(S.file_particles[f]) +
                          ", the calibration's are N >= " + std::to_string(*S.calibration_particles) +
                          "; its error model is the scatter of those larger packings, so the intervals of "
                          "these rows may cover less than " +
                          std::to_string(static_cast<int>(std::lround(100 * S.confidence))) +
                          " % (docs/validate.md, \"Packing size\")");
  S.status = ValidateStatus::kOk;
  S.message = std::to_string(S.rows.size()) + " rows validated (" + std::to_string(S.pre_peak.n_rows) +
              " pre-peak, " + std::to_string(S.post_peak.n_rows) + " post-peak)";
  return S;
}

namespace {

std::string num(double v) {
  if (!std::isfinite(v)) return "";
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

std::string csv_cell(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) o += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

}  // namespace

InversionStats pre_peak_stats(const ValidateSummary& s, const std::function<bool(std::size_t)>& keep) {
  return inversion_stats(s.rows, true, keep);
}

namespace {

// The group of a trajectory: its packing, or its friction ("" = unknown).
std::string group_of(const Trajectory& t, LeftOut what) {
  if (what == LeftOut::Packing) return packing_key(t);
  const auto mu = t.meta_number("mu");
  if (!mu) return "";
  char b[40];
  std::snprintf(b, sizeof b, "mu=%g", *mu);
  return b;
}

}  // namespace

LeftOutValidation validate_left_out(const std::vector<Trajectory>& training, const std::vector<Trajectory>& targets,
                                    const FitOptions& fit, const ValidateOptions& options, LeftOut what) {
  LeftOutValidation out;
  out.left_out = what;
  const bool packings = what == LeftOut::Packing;
  std::vector<std::string> keys;
  for (const auto& t : training) {
    const std::string k = group_of(t, what);
    if (k.empty()) {
      out.note = packings ? "packings unknown (" + t.path + " has neither 'source' nor 'seed' metadata)"
                          : "frictions unknown (" + t.path + " has no 'mu' metadata)";
      return out;
    }
    if (std::find(keys.begin(), keys.end(), k) == keys.end()) keys.push_back(k);
  }
  if (keys.size() < 2) {
    out.note = packings ? "one packing: no packing to leave out" : "one friction: no friction to leave out";
    return out;
  }
  // Frictions in increasing order (the folds of lofo are too).
  if (!packings)
    std::sort(keys.begin(), keys.end(),
              [](const std::string& a, const std::string& b) { return std::stod(a.substr(3)) < std::stod(b.substr(3)); });
  FitOptions fo = fit;
  fo.packing_jackknife = false;  // one refit per fold is all that is needed
  fo.command_line.clear();
  std::vector<ValidateRow> all;
  for (const std::string& key : keys) {
    std::vector<Trajectory> train, test;
    for (const auto& t : training)
      if (group_of(t, what) != key) train.push_back(t);
    for (const auto& t : targets)
      if (group_of(t, what) == key) test.push_back(t);
    if (test.empty()) continue;
    const Calibration cal = fit_calibration(train, fo);
    const ValidateSummary v = validate(cal, test, options);
    LeftOutFold f;
    f.group = key;
    f.n_files = test.size();
    f.pre_peak = v.pre_peak;
    out.folds.push_back(f);
    all.insert(all.end(), v.rows.begin(), v.rows.end());
  }
  if (out.folds.empty()) out.note = packings ? "no trajectory of the packings to validate"
                                             : "no trajectory of the frictions to validate";
  out.pre_peak = inversion_stats(all, true);
  const auto& st = out.pre_peak;
  if (st.n_inverted > 0) {
    // 3 binomial sd below nominal. The rows of one group are correlated, so
    // the real sampling spread is larger than the binomial one, and the warning
    // can come by chance more often than the 0.1 % of independent rows: it asks
    // for a look (per-group lines, more packings or frictions), it does not
    // prove a defect.
    const double c = options.confidence, n = static_cast<double>(st.n_inverted);
    const double bound = c - 3 * std::sqrt(c * (1 - c) / n);
    if (st.zc_coverage < bound || st.ac_coverage < bound) {
      char b[480];
      if (packings)
        std::snprintf(b, sizeof b,
                      "a packing the fit has not seen is covered at Z_c %.1f %%, a_c %.1f %%, more than 3 binomial sd "
                      "below %.0f %% (%.1f %%): the intervals are too narrow for a new sample of this size; more "
                      "packings (--seeds) narrow the gap (docs/calibrate.md, \"A packing the fit has not seen\")",
                      100 * st.zc_coverage, 100 * st.ac_coverage, 100 * c, 100 * bound);
      else
        std::snprintf(b, sizeof b,
                      "a friction the fit has not seen is covered at Z_c %.1f %%, a_c %.1f %%, more than 3 binomial sd "
                      "below %.0f %% (%.1f %%): the per-friction lines show which; a sample whose friction lies "
                      "outside the calibrated ones is covered less (docs/calibrate.md, \"Eight packings at N = 150\")",
                      100 * st.zc_coverage, 100 * st.ac_coverage, 100 * c, 100 * bound);
      out.warning = b;
    }
  }
  return out;
}

NewPackingValidation validate_new_packings(const std::vector<Trajectory>& training,
                                           const std::vector<Trajectory>& targets, const FitOptions& fit,
                                           const ValidateOptions& options) {
  return validate_left_out(training, targets, fit, options, LeftOut::Packing);
}

std::string left_out_table(const LeftOutValidation& v) {
  std::ostringstream o;
  const bool packings = v.left_out == LeftOut::Packing;
  if (v.folds.empty()) {
    o << (packings ? "new packings" : "frictions left out") << ": not validated (" << v.note << ")\n";
    return o.str();
  }
  char b[320];
  auto line = [&](const InversionStats& s) {
    // The signed mean is each group's offset; pooled over groups the
    // offsets cancel (+0.21 and -0.22 give -0.01), so the RMS goes with it.
    std::snprintf(b, sizeof b,
                  "Z_c %5.1f%% (%zu/%zu), a_c %5.1f%% (%zu/%zu), Z_c error mean %+.4f rms %.4f, chi2/dof %.2f",
                  100 * s.zc_coverage, s.zc_covered, s.n_inverted, 100 * s.ac_coverage, s.ac_covered, s.n_inverted,
                  s.zc.mean, s.zc.rms, s.mean_chi2_over_dof);
    return std::string(b);
  };
  o << (packings ? "new packings (each packing's runs validated with a fit to the other packings)"
                 : "frictions left out (each friction's runs validated with a fit to the other frictions)")
    << ": pre-peak coverage of the 95% intervals " << line(v.pre_peak) << "\n";
  for (const auto& f : v.folds) o << "  " << f.group << " (" << f.n_files << " runs): " << line(f.pre_peak) << "\n";
  if (!v.warning.empty()) o << "note: " << v.warning << "\n";
  return o.str();
}

std::string validate_rows_to_csv(const ValidateSummary& S) {
  std::ostringstream o;
  o << "file,line,row,pre_peak,eps_q,q_over_p,phi,zc,ac";
  for (const char* nm : kModulusNames) o << ",pred_" << nm;
  for (const char* nm : kModulusNames) o << ",relerr_" << nm;
  o << ",status,zc_est,zc_sigma,zc_lower,zc_upper,zc_covered,ac_est,ac_sigma,ac_lower,ac_upper,ac_covered,"
       "chi2,dof,flags\n";
  for (const ValidateRow& r : S.rows) {
    const InverseResult& v = r.inversion;
    o << csv_cell(S.files[r.file]) << ',' << r.line << ',' << r.row << ',' << (r.pre_peak ? 1 : 0) << ','
      << num(r.eps_q) << ',' << num(r.q_over_p) << ',' << num(r.phi) << ',' << num(r.zc) << ',' << num(r.ac);
    for (double p : r.predicted) o << ',' << num(p);
    for (double e : r.rel_error) o << ',' << num(e);
    const bool ok = v.status == InverseStatus::kConverged;
    auto est = [&](const Estimate& e, bool covered) {
      if (ok && e.available)
        o << ',' << num(e.value) << ',' << num(e.sigma) << ',' << num(e.lower) << ',' << num(e.upper) << ','
          << (covered ? 1 : 0);
      else
        o << ",,,,,";
    };
    o << ',' << status_name(v.status);
    est(v.zc, r.zc_covered);
    est(v.ac, r.ac_covered);
    o << ',' << (ok ? num(v.chi2) : "") << ',' << (ok ? std::to_string(v.dof) : "") << ','
      << csv_cell(v.flags_string()) << '\n';
  }
  return o.str();
}

std::string validate_summary_table(const ValidateSummary& S) {
  std::ostringstream o;
  char b[512];
  o << "validation of " << S.rows.size() << " rows from " << S.files.size() << " trajector"
    << (S.files.size() == 1 ? "y" : "ies") << " (pre-peak: " << S.pre_peak.n_rows
    << ", post-peak: " << S.post_peak.n_rows << ")\n\n";
  o << "forward: relative error (predicted - measured)/measured, Eq. 29 (K: Eq. 23 of the predicted C_ij)\n";
  std::snprintf(b, sizeof b, "%-8s %10s %10s %10s   %10s %10s %10s\n", "modulus", "pre mean", "pre max",
                "pre rms", "post mean", "post max", "post rms");
  o << b;
  for (std::size_t j = 0; j < kNumModuli; ++j) {
    const ErrorStats &a = S.pre_peak_error[j], &p = S.post_peak_error[j];
    auto pct = [](const ErrorStats& e, double v, bool sign) -> std::string {
      if (e.n == 0) return "-";
      char c[32];
      std::snprintf(c, sizeof c, sign ? "%+.2f%%" : "%.2f%%", 100 * v);
      return c;
    };
    std::snprintf(b, sizeof b, "%-8s %10s %10s %10s   %10s %10s %10s\n", kModulusNames[j],
                  pct(a, a.mean, true).c_str(), pct(a, a.max_abs, false).c_str(), pct(a, a.rms, false).c_str(),
                  pct(p, p.mean, true).c_str(), pct(p, p.max_abs, false).c_str(), pct(p, p.rms, false).c_str());
    o << b;
  }
  // A joint fit's n, m are not Eq. 27's line when its s_K is not 0: say how
  // far Eq. 27 alone is from the measured K (docs/validate.md).
  if (std::abs(S.s_K) > 1e-9 && S.eq27_pre_peak_error.n > 0) {
    std::snprintf(b, sizeof b,
                  "Eq. 27 alone (K = n + m Phi Z_c) misses K by %+.2f%% pre-peak (rms %.2f%%): the calibration's\n"
                  "s_K = sum_w s = %+.3f makes its K depend on a_c too, so its n, m are not exactly Eq. 27's line of K\n"
                  "against Phi Z_c (Table 1's n, m are that line: fit --method two-stage)\n",
                  100 * S.eq27_pre_peak_error.mean, 100 * S.eq27_pre_peak_error.rms, S.s_K);
    o << b;
  }
  if (S.model_error_used) {
    o << "\ninversion of C11..C55 with Phi given; model-error covariance of the calibration ("
      << S.model_error_method << "), sd:";
    for (std::size_t j = 0; j < kNumTIModuli; ++j) {
      std::snprintf(b, sizeof b, " %s %.3g%%", kModulusNames[j], 100 * S.model_error_sd[j]);
      o << b;
    }
    if (!S.model_error_growth.empty()) o << (S.model_error_k_gamma > 0 ? " at a_c = 0, K = k_ref" : " at a_c = 0")
                                          << S.model_error_growth;
    std::snprintf(b, sizeof b, ", correlated; measurement sigma_rel %.3g%%", 100 * S.sigma_rel[0]);
    o << b;
  } else {
    o << "\ninversion of C11..C55 with Phi given; sigma_rel (" << to_string(S.sigma_source) << "):";
    for (std::size_t j = 0; j < kNumTIModuli; ++j) {
      std::snprintf(b, sizeof b, " %s %.3g%%", kModulusNames[j], 100 * S.sigma_rel[j]);
      o << b;
    }
  }
  o << "; calibration covariance " << (S.calibration_propagated ? "propagated" : "not propagated") << "\n";
  std::snprintf(b, sizeof b, "%-10s %6s %8s %10s %10s %10s %10s %10s %10s %9s\n", "rows", "n", "inverted",
                "Zc mean", "Zc max", "Zc rms", "ac mean", "ac max", "ac rms", "chi2/dof");
  o << b;
  auto line = [&](const char* label, const InversionStats& s) {
    std::snprintf(b, sizeof b, "%-10s %6zu %8zu %+10.4f %10.4f %10.4f %+10.4f %10.4f %10.4f %9.3f\n", label,
                  s.n_rows, s.n_inverted, s.zc.mean, s.zc.max_abs, s.zc.rms, s.ac.mean, s.ac.max_abs,
                  s.ac.rms, s.mean_chi2_over_dof);
    o << b;
  };
  line("pre-peak", S.pre_peak);
  line("post-peak", S.post_peak);
  o << "\n";
  auto cov = [&](const char* label, const InversionStats& s) {
    std::snprintf(b, sizeof b,
                  "%s coverage of the %.0f%% intervals: Z_c %.1f%% (%zu/%zu), a_c %.1f%% (%zu/%zu)\n", label,
                  100 * S.confidence, 100 * s.zc_coverage, s.zc_covered, s.n_inverted, 100 * s.ac_coverage,
                  s.ac_covered, s.n_inverted);
    o << b;
  };
  cov("pre-peak", S.pre_peak);
  if (std::isfinite(S.pre_peak.zc_coverage_se)) {
    std::snprintf(b, sizeof b,
                  "  their standard error over the %d packings of these rows (leave-one-packing-out jackknife; the "
                  "rows of one packing are correlated): Z_c %.1f%%, a_c %.1f%%\n",
                  S.pre_peak.coverage_groups, 100 * S.pre_peak.zc_coverage_se, 100 * S.pre_peak.ac_coverage_se);
    o << b;
  }
  if (S.post_peak.n_rows > 0) cov("post-peak", S.post_peak);
  if (S.files.size() > 1) {
    o << "pre-peak coverage per trajectory:\n";
    for (std::size_t f = 0; f < S.files.size(); ++f) {
      const InversionStats& s = S.pre_peak_by_file[f];
      std::snprintf(b, sizeof b, "  N %6ld  Z_c %5.1f%% (%zu/%zu)  a_c %5.1f%% (%zu/%zu)  ", S.file_particles[f],
                    100 * s.zc_coverage, s.zc_covered, s.n_inverted, 100 * s.ac_coverage, s.ac_covered,
                    s.n_inverted);
      o << b << S.files[f] << "\n";
    }
  }
  for (const std::string& n : S.notes) o << "note: " << n << "\n";
  return o.str();
}

std::string validate_summary_json(const ValidateSummary& S) {
  using nlohmann::json;
  auto err = [](const ErrorStats& e) {
    return json{{"n", e.n}, {"mean", e.mean}, {"max_abs", e.max_abs}, {"rms", e.rms}};
  };
  auto invs = [&](const InversionStats& s) {
    return json{{"n_rows", s.n_rows},
                {"n_inverted", s.n_inverted},
                {"n_flagged", s.n_flagged},
                {"zc_error", err(s.zc)},
                {"ac_error", err(s.ac)},
                {"zc_coverage", s.zc_coverage},
                {"ac_coverage", s.ac_coverage},
                {"coverage_groups", s.coverage_groups},
                {"zc_coverage_se", std::isfinite(s.zc_coverage_se) ? json(s.zc_coverage_se) : json(nullptr)},
                {"ac_coverage_se", std::isfinite(s.ac_coverage_se) ? json(s.ac_coverage_se) : json(nullptr)},
                {"mean_chi2_over_dof", s.mean_chi2_over_dof}};
  };
  json j;
  j["schema"] = "polyelastic.validation/1";
  j["files"] = S.files;
  j["peak_rows"] = S.peak_rows;
  j["confidence"] = S.confidence;
  j["sigma_source"] = to_string(S.sigma_source);
  json sig = json::object();
  for (std::size_t k = 0; k < kNumTIModuli; ++k) sig[kModulusNames[k]] = S.sigma_rel[k];
  j["sigma_rel"] = sig;
  j["calibration_propagated"] = S.calibration_propagated;
  j["model_error_used"] = S.model_error_used;
  if (S.model_error_used) {
    j["model_error_method"] = S.model_error_method;
    j["model_error_ac_beta"] = S.model_error_ac_beta;
    j["model_error_ac_beta_common"] = S.model_error_ac_beta_common;
    j["model_error_k_gamma"] = S.model_error_k_gamma;
    j["model_error_k_ref"] = S.model_error_k_ref;
  }
  json fw = json::object();
  for (std::size_t k = 0; k < kNumModuli; ++k)
    fw[kModulusNames[k]] = json{{"pre_peak", err(S.pre_peak_error[k])}, {"post_peak", err(S.post_peak_error[k])}};
  j["forward_relative_error"] = fw;
  j["s_K"] = S.s_K;
  j["eq27_relative_error"] = json{{"pre_peak", err(S.eq27_pre_peak_error)}, {"post_peak", err(S.eq27_post_peak_error)}};
  j["inversion"] = json{{"pre_peak", invs(S.pre_peak)}, {"post_peak", invs(S.post_peak)}};
  json per = json::array();
  for (std::size_t f = 0; f < S.files.size(); ++f)
    per.push_back(json{{"path", S.files[f]}, {"particles", S.file_particles[f]},
                       {"pre_peak", invs(S.pre_peak_by_file[f])}});
  j["per_file"] = per;
  if (S.calibration_particles) j["calibration_particles"] = *S.calibration_particles;
  j["notes"] = S.notes;
  return j.dump(2) + "\n";
}

}  // namespace polyelastic
