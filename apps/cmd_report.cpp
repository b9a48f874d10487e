// `polyelastic report`: the error-against-run-time table of calibration
// campaigns (campaign/report.hpp), as markdown on stdout and in --out.
#include <cstdio>
#include <memory>
#include <sstream>

#include "commands.hpp"
#include "polyelastic/campaign/report.hpp"
#include "polyelastic/campaign/stability.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/common/csv.hpp"

namespace polyelastic::app {

namespace {

struct ReportArgs {
  std::vector<std::string> campaigns, trajectories;
  std::string reference, out;
  bool stability = false;
  int particles = 250, jobs = 0;
  std::string work = "stability-work";
};

void run_stability(const ReportArgs& a) {
  std::ostringstream cmd;
  cmd << "polyelastic report --stability --particles " << a.particles << " --work " << a.work;
  if (!a.out.empty()) cmd << " --out " << a.out;
  const auto cases = stability_cases(a.particles);
  std::fprintf(stderr, "running %zu stability cases of %d particles in %s ...\n", cases.size(), a.particles,
               a.work.c_str());
  const auto results = run_stability_cases(cases, a.work, a.jobs);
  const std::string md = stability_markdown(results, cmd.str());
  if (!a.out.empty()) write_file_atomic(a.out, md);
  std::fputs(md.c_str(), stdout);
  if (!a.out.empty()) std::printf("\nwrote %s\n", a.out.c_str());
  for (const auto& r : results)
    if (!r.all_finite) throw NumericalError("stability case '" + r.c.label + "' reported a non-finite number");
}

void run_report(const ReportArgs& a) {
  if (a.stability) {
    run_stability(a);
    return;
  }
  if (a.campaigns.empty()) throw ConfigError("--campaign: give campaign folders (or --stability)");
  ReportOptions o;
  o.campaigns = a.campaigns;
  o.reference = a.reference;
  o.trajectories = a.trajectories;
  std::ostringstream cmd;
  cmd << "polyelastic report --campaign";
  for (const auto& c : a.campaigns) cmd << ' ' << c;
  if (!a.reference.empty()) cmd << " --reference " << a.reference;
  if (!a.trajectories.empty()) {
    cmd << " --trajectory";
    for (const auto& t : a.trajectories) cmd << ' ' << t;
  }
  if (!a.out.empty()) cmd << " --out " << a.out;
  const ReportSummary s = error_vs_runtime(o);
  const std::string md = report_markdown(s, cmd.str());
  if (!a.out.empty()) write_file_atomic(a.out, md);
  std::fputs(md.c_str(), stdout);
  if (!a.out.empty()) std::printf("\nwrote %s\n", a.out.c_str());
}

}  // namespace

void add_report(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "report",
      "Error against run time of calibration campaigns of one shape (folders of `polyelastic calibrate`):\n"
      "per campaign its wall time and the error of its calibration against the highest-fidelity one\n"
      "(n, m, r_ij, s_ij, predicted moduli) and the errors and 95 % coverage of Z_c and a_c inverted\n"
      "from a common held-out trajectory. Markdown table on stdout (and in --out).\n"
      "With --stability: the DEM stability suite instead (see --stability).");
  auto a = std::make_shared<ReportArgs>();
  cmd->add_option("--campaign", a->campaigns, "Campaign folders (calibrate --out), one per fidelity level; their calibrations must count Z_c over the same particles (--zc-count), which the table states")
      ->expected(1, -1);
  cmd->add_option("--reference", a->reference,
                  "The highest-fidelity campaign (one of --campaign; default: largest N x seeds x "
                  "instances / I bound)");
  cmd->add_option("--trajectory", a->trajectories,
                  "Common trajectories to invert (default: the reference campaign's held-out runs)")
      ->expected(1, -1);
  cmd->add_option("--out", a->out, "Markdown file to write (atomically), e.g. docs/error-vs-runtime-sphere.md");
  cmd->add_flag("--stability", a->stability,
                "Instead: the DEM stability suite (p/E* 1e-7..1e-2, alpha_t 0/0.8/1, mu 0/1, w 0.02/0.8; one "
                "factor at a time around p/E* 1e-4, alpha_t 0.8, mu 0.3, w 0): compaction and a short triaxial "
                "run per case; a table of results or errors (docs/stability-dem.md)");
  cmd->add_option("--particles", a->particles, "--stability: particles per case")->capture_default_str();
  cmd->add_option("--work", a->work, "--stability: folder for the cases' files (created)")->capture_default_str();
  cmd->add_option("--jobs", a->jobs, "--stability: cases in parallel (0 = hardware threads)")->capture_default_str();
  cmd->callback([a]() { run_report(*a); });
}

}  // namespace polyelastic::app
