// `polyelastic report`: the error-against-run-time table of calibration
// campaigns (campaign/report.hpp), as markdown on stdout and in --out.
#include <cstdio>
#include <memory>
#include <sstream>

#include "commands.hpp"
#include "polyelastic/campaign/report.hpp"
#include "polyelastic/common/csv.hpp"

namespace polyelastic::app {

namespace {

struct ReportArgs {
  std::vector<std::string> campaigns, trajectories;
  std::string reference, out;
};

void run_report(const ReportArgs& a) {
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
      "from a common held-out trajectory. Markdown table on stdout (and in --out).");
  auto a = std::make_shared<ReportArgs>();
  cmd->add_option("--campaign", a->campaigns, "Campaign folders (calibrate --out), one per fidelity level")
      ->required()
      ->expected(1, -1);
  cmd->add_option("--reference", a->reference,
                  "The highest-fidelity campaign (one of --campaign; default: largest N x seeds x "
                  "instances / I bound)");
  cmd->add_option("--trajectory", a->trajectories,
                  "Common trajectories to invert (default: the reference campaign's held-out runs)")
      ->expected(1, -1);
  cmd->add_option("--out", a->out, "Markdown file to write (atomically), e.g. docs/error-vs-runtime-sphere.md");
  cmd->callback([a]() { run_report(*a); });
}

}  // namespace polyelastic::app
