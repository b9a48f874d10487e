#include "json_file.hpp"
#include "polyelastic/campaign/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "polyelastic/campaign/calibrate.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/fit/fit.hpp"
#include "polyelastic/model/trajectory.hpp"

namespace polyelastic {

namespace fs = std::filesystem;

void ReportOptions::validate() const {
  if (campaigns.empty()) throw ConfigError("--campaign: give at least one campaign folder");
  if (!reference.empty() && std::find(campaigns.begin(), campaigns.end(), reference) == campaigns.end())
    throw ConfigError("--reference " + reference + " is not one of the --campaign folders");
}

namespace {


double fidelity(const ReportRow& r) {
  return static_cast<double>(r.particles) * r.seeds * r.instances / r.inertial_number;
}

}  // namespace

ReportSummary error_vs_runtime(const ReportOptions& opt) {
  opt.validate();
  ReportSummary sum;
  std::vector<std::vector<std::string>> heldout(opt.campaigns.size());
  for (std::size_t k = 0; k < opt.campaigns.size(); ++k) {
    const std::string& dir = opt.campaigns[k];
    const std::string mpath = dir + "/campaign.json";
    const nlohmann::json m = campaign_detail::read_json_file(mpath, "not a campaign folder of `polyelastic calibrate`?");
    if (m.value("status", "") != "completed")
      throw InputError(mpath, 0, "campaign is not completed (status '" + m.value("status", "") +
                                     "'): rerun its calibrate command to finish it");
    ReportRow r;
    r.folder = dir;
    try {
      const auto& sc = m.at("scene");
      r.shape = sc.at("shape").get<std::string>();
      r.particles = sc.at("particles").get<int>();
      r.pressure = sc.at("p_over_estar").get<double>();
      r.inertial_number = sc.at("inertial_number_bound").get<double>();
      r.instances = sc.at("instances").get<int>();
      r.max_strain = sc.at("max_strain").get<double>();
      const std::string mod = sc.at("moduli").get<std::string>();
      r.moduli = mod == "probe" ? "probe" : "linear";
      r.preset = m.value("preset", "");
      r.seeds = static_cast<int>(m.at("seeds").size());
      r.runs = static_cast<int>(m.at("runs").size());
      const auto& t = m.at("timing");
      r.wall_seconds = t.contains("cumulative_seconds") ? t.at("cumulative_seconds").get<double>()
                                                        : t.at("total").get<double>();
      r.jobs = t.value("jobs", 0);
      if (t.contains("cumulative_cpu_seconds")) r.cpu_seconds = t.at("cumulative_cpu_seconds").get<double>();
      for (const auto& run : m.at("runs"))
        if (run.at("held_out").get<bool>())
          heldout[k].push_back(dir + "/" + run.at("trajectory").get<std::string>());
    } catch (const nlohmann::json::exception& e) {
      throw InputError(mpath, 0, std::string("missing or malformed key: ") + e.what());
    }
    r.calibration = read_calibration(dir + "/calibration.json");
    if (!sum.rows.empty() && r.shape != sum.rows.front().shape)
      throw InputError(mpath, 0, "shape '" + r.shape + "' differs from '" + sum.rows.front().shape +
                                     "' of " + sum.rows.front().folder + ": one shape per report");
    sum.rows.push_back(std::move(r));
  }
  std::size_t ref = 0;
  if (!opt.reference.empty()) {
    ref = static_cast<std::size_t>(std::find(opt.campaigns.begin(), opt.campaigns.end(), opt.reference) -
                                   opt.campaigns.begin());
  } else {
    for (std::size_t k = 1; k < sum.rows.size(); ++k)
      if (fidelity(sum.rows[k]) >= fidelity(sum.rows[ref])) ref = k;
  }
  sum.reference = sum.rows[ref].folder;
  sum.trajectories = opt.trajectories.empty() ? heldout[ref] : opt.trajectories;
  if (sum.trajectories.empty())
    throw InputError(sum.reference + "/campaign.json", 0,
                     "the reference campaign has no held-out run (calibrate --holdout) and no "
                     "--trajectory was given: nothing to test the calibrations on");
  // n, m and Phi Z_c mean different things under the two counts of Eq. 12
  // (docs/calibrate.md, "Which particles Z_c counts"): a parameter error
  // between a non-rattler and an all-particle calibration would be the
  // convention, not the fidelity. One count per report, and the common rows
  // are read in it.
  sum.zc_count = sum.rows[ref].calibration.zc_count.value_or(ZcCount::NonRattlers);
  for (const auto& r : sum.rows) {
    const ZcCount c = r.calibration.zc_count.value_or(ZcCount::NonRattlers);
    if (c != sum.zc_count)
      throw InputError(r.folder + "/calibration.json", 0,
                       std::string("counts Z_c over ") + to_string(c) + " but the reference " + sum.reference +
                           " counts it over " + to_string(sum.zc_count) +
                           ": their n, m and moduli at one row are not comparable; refit one of them with "
                           "`polyelastic fit --zc-count` (docs/calibrate.md, \"Which particles Z_c counts\")");
  }
  // As read (validate converts them to each calibration's count itself), and
  // in the common count for the comparison of the predicted moduli below.
  std::vector<Trajectory> read, common;
  for (const auto& p : sum.trajectories) {
    read.push_back(read_trajectory(p));
    common.push_back(with_zc_count(read.back(), sum.zc_count));
  }

  const ModelParameters& pr = sum.rows[ref].calibration.params;
  FitOptions sel;  // the pre-peak rule of the fit and of validate
  for (auto& r : sum.rows) {
    r.is_reference = r.folder == sum.reference;
    const ModelParameters& p = r.calibration.params;
    r.n_rel = std::abs(p.n - pr.n) / std::abs(pr.n);
    r.m_rel = std::abs(p.m - pr.m) / std::abs(pr.m);
    const ParameterVector v = p.to_vector(), v0 = pr.to_vector();
    for (int j = 0; j < static_cast<int>(kNumTIModuli); ++j) {
      const Modulus id = static_cast<Modulus>(j);
      r.r_max_abs = std::max(r.r_max_abs, std::abs(v[r_index(id)] - v0[r_index(id)]));
      r.s_max_abs = std::max(r.s_max_abs, std::abs(v[s_index(id)] - v0[s_index(id)]));
    }
    double ss = 0;
    std::size_t n = 0;
    for (const auto& t : common) {
      const FileSelection fsel = select_rows(t, sel);
      const double mu = t.friction();  // Eq. 29' of a friction-slope calibration needs it
      for (std::size_t i = 0; i < t.rows.size(); ++i) {
        if (!fsel.used[i]) continue;
        const TrajectoryRow& row = t.rows[i];
        for (std::size_t j = 0; j < kNumTIModuli; ++j) {
          const Modulus id = static_cast<Modulus>(j);
          const double c = p.modulus(id, row.phi_zc(), row.ac, mu), c0 = pr.modulus(id, row.phi_zc(), row.ac, mu);
          ss += (c - c0) * (c - c0) / (c0 * c0);
          ++n;
        }
      }
    }
    r.moduli_rms_vs_reference = n > 0 ? std::sqrt(ss / static_cast<double>(n)) : 0;
    const ValidateSummary val = validate(r.calibration, read, ValidateOptions{});
    r.inversion = val.pre_peak;
    r.forward = val.pre_peak_error;
    r.inversion_own_size =
        pre_peak_stats(val, [&](std::size_t f) { return val.file_particles[f] >= r.particles; });
  }
  std::stable_sort(sum.rows.begin(), sum.rows.end(),
                   [](const ReportRow& a, const ReportRow& b) { return fidelity(a) < fidelity(b); });
  return sum;
}

std::string report_markdown(const ReportSummary& s, const std::string& command) {
  std::ostringstream o;
  char b[512];
  const std::time_t now = std::time(nullptr);
  char date[64];
  std::strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  o << "# Error against run time: calibration campaigns of "
    << (s.rows.empty() ? std::string() : shape_plural(s.rows.front().shape)) << "\n\n";
  o << "Made by `polyelastic report` on " << date << ":\n\n    " << command << "\n\n";
  o << "Each row is one campaign (`polyelastic calibrate`, its folder in the first column). *wall* is the\n"
       "wall time of all calls that worked on the folder (campaign.json), on the machine and load it ran\n"
       "on; *CPU* their process CPU time (all threads; – when the campaign did not record it). Parameter errors are against the reference campaign (marked **ref**), all in the gauge\n"
       "sum_w r = 1: |Δn|/|n|, |Δm|/m, the largest |Δr_ij| and |Δs_ij|, and the RMS relative\n"
       "difference of the C11..C55 the two calibrations predict on the common rows. Z_c and a_c: each\n"
       "calibration inverts the pre-peak rows of the common held-out trajectories (below; `validate`,\n"
       "Φ given, σ from the calibration's fit, calibration covariance propagated); RMS error against the\n"
       "rows' true values and coverage of the 95 % intervals. *cov., N ≥ own*: the coverage over the\n"
       "common trajectories from packings at least as large as the campaign's, the rows its error model is\n"
       "for (smaller packings scatter more: docs/validate.md, \"Packing size\").\n\n";
  o << "| campaign | preset | N | seeds | I bound | instances | moduli | wall (s) | CPU (s) | n | m | Δn/n | Δm/m | "
       "max Δr | max Δs | ΔC rms | Z_c rms err | a_c rms err | Z_c cov. | a_c cov. | Z_c cov., N ≥ own | "
       "a_c cov., N ≥ own |\n";
  o << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : s.rows) {
    const auto& in = r.inversion;
    char cpu[32] = "–";
    if (r.cpu_seconds >= 0) std::snprintf(cpu, sizeof cpu, "%.0f", r.cpu_seconds);
    std::snprintf(b, sizeof b,
                  "| %s%s | %s | %d | %d | %.0e | %d to %.2g | %s | %.0f | %s | %.4f | %.4f | %.1f %% | %.1f %% | "
                  "%.3f | %.3f | %.1f %% | %.4f | %.4f | %.0f %% (%zu/%zu) | %.0f %% (%zu/%zu) |",
                  fs::path(r.folder).filename().string().c_str(), r.is_reference ? " **ref**" : "",
                  r.preset.c_str(), r.particles, r.seeds, r.inertial_number, r.instances, r.max_strain,
                  r.moduli.c_str(), r.wall_seconds, cpu, r.calibration.params.n, r.calibration.params.m,
                  100 * r.n_rel, 100 * r.m_rel, r.r_max_abs, r.s_max_abs, 100 * r.moduli_rms_vs_reference,
                  in.zc.rms, in.ac.rms, 100 * in.zc_coverage, in.zc_covered, in.n_inverted,
                  100 * in.ac_coverage, in.ac_covered, in.n_inverted);
    o << b;
    const auto& own = r.inversion_own_size;
    if (own.n_inverted > 0)
      std::snprintf(b, sizeof b, " %.0f %% (%zu/%zu) | %.0f %% (%zu/%zu) |\n", 100 * own.zc_coverage,
                    own.zc_covered, own.n_inverted, 100 * own.ac_coverage, own.ac_covered, own.n_inverted);
    else
      std::snprintf(b, sizeof b, " – | – |\n");
    o << b;
  }
  o << "\nZ_c counted over " << (s.zc_count == ZcCount::AllParticles ? "all particles (zc_all)" : "non-rattlers (zc)")
    << ", as every calibration of the table counts it.\n";
  o << "\nCommon held-out trajectories:";
  for (const auto& t : s.trajectories) o << " `" << t << "`";
  o << "\n\nForward error of Eq. 29 on the same rows (RMS of (predicted − measured)/measured, pre-peak):\n\n";
  o << "| campaign |";
  for (const char* n : kModulusNames) o << " " << n << " |";
  o << "\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : s.rows) {
    o << "| " << fs::path(r.folder).filename().string() << " |";
    for (std::size_t j = 0; j < kNumModuli; ++j) {
      std::snprintf(b, sizeof b, " %.1f %% |", 100 * r.forward[j].rms);
      o << b;
    }
    o << "\n";
  }
  return o.str();
}

}  // namespace polyelastic
