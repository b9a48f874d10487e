// `polyelastic validate`: a calibration against trajectories. Forward errors
// of Eq. 29 per modulus and inversion errors with the coverage of the 95 %
// intervals of Z_c and a_c, pre-peak and post-peak (docs/validate.md).
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "commands.hpp"
#include "polyelastic/campaign/validate.hpp"
#include "polyelastic/common/csv.hpp"
#include "polyelastic/model/calibration.hpp"
#include "polyelastic/model/trajectory.hpp"

namespace polyelastic::app {

namespace {

struct ValidateArgs {
  std::string calibration;
  std::vector<std::string> trajectories;
  std::string out;
  double sigma_rel = 0;
  bool json = false;
  bool no_calibration_covariance = false;
  bool no_model_error = false;
  double alpha_t = -1;
  double peak_tolerance = -1;  ///< < 0: the calibration's own
};

void run_validate(const ValidateArgs& a) {
  const Calibration cal = read_calibration(a.calibration);
  std::vector<Trajectory> trajs;
  for (const auto& p : a.trajectories) trajs.push_back(read_trajectory(p));
  ValidateOptions o;
  if (a.sigma_rel > 0) o.sigma_rel = a.sigma_rel;
  if (a.alpha_t >= 0) o.alpha_t = a.alpha_t;
  o.propagate_calibration = !a.no_calibration_covariance;
  o.model_error = !a.no_model_error;
  if (a.peak_tolerance >= 0) o.peak_tolerance = a.peak_tolerance;
  const ValidateSummary s = validate(cal, trajs, o);
  // The per-row table is written before anything is printed, atomically: a
  // failed run leaves neither a partial file nor a misleading summary.
  if (!a.out.empty()) write_file_atomic(a.out, validate_rows_to_csv(s));
  if (a.json) {
    std::fputs(validate_summary_json(s).c_str(), stdout);
  } else {
    std::printf("calibration: %s (%s, alpha_t = %g%s)\n", a.calibration.c_str(), cal.shape.c_str(), cal.alpha_t,
                cal.zc_count && *cal.zc_count == ZcCount::AllParticles ? "; Z_c over all particles (zc_all)" : "");
    std::fputs(validate_summary_table(s).c_str(), stdout);
    if (!a.out.empty()) std::printf("wrote %s (%zu rows)\n", a.out.c_str(), s.rows.size());
  }
}

}  // namespace

void add_validate(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "validate",
      "Validate a calibration on trajectory CSVs: predict C11 C22 C12 C23 C44 C55 (Eq. 29) and K (Eq. 23 of them; Eq. 27 alone is reported too when the calibration's s_K is not 0)\n"
      "of every row from its Phi, Z_c, a_c and report the relative errors (pre-peak and post-peak rows\n"
      "separately; the peak is the maximum of q/p, as in `fit`); invert each row's C11..C55 with its Phi\n"
      "back to Z_c and a_c and report the errors and the coverage of the 95 % intervals.\n"
      "Moduli are over E* (trajectory convention); the K column is not inverted (it is Eq. 23 of C11..C23).");
  auto a = std::make_shared<ValidateArgs>();
  cmd->add_option("--calibration", a->calibration, "Calibration JSON (docs/formats.md)")->required();
  cmd->add_option("--trajectory", a->trajectories,
                  "Trajectory CSV file(s) with the true Phi, Z_c, a_c and the measured moduli "
                  "(docs/formats.md, 'Trajectory CSV')")
      ->required()
      ->expected(1, -1);
  cmd->add_option("--out", a->out,
                  "Per-row CSV to write (atomically; docs/formats.md, 'Validation CSV'); default: none");
  cmd->add_option("--sigma-rel", a->sigma_rel,
                  "Relative standard error of every measured modulus for the inversion (e.g. 0.01 = 1 %). "
                  "With a model-error covariance in the calibration: measurement noise added to it (default 0). "
                  "Otherwise default: the per-modulus sigma the calibration's fit recorded, else estimated "
                  "from the pre-peak prediction residuals")
      ->check(CLI::Range(1e-12, 0.999999));
  cmd->add_flag("--no-calibration-covariance", a->no_calibration_covariance,
                "Do not add the calibration covariance to the inversion's data covariance "
                "(default: added when the calibration has one)");
  cmd->add_flag("--no-model-error", a->no_model_error,
                "Ignore the calibration's model-error covariance and invert with independent per-modulus "
                "sigmas (default: when the calibration has one, it is the rows' error, correlated across "
                "moduli, and --sigma-rel is measurement noise on top of it)");
  cmd->add_option("--alpha-t", a->alpha_t,
                  "Require the calibration to hold for this stiffness ratio k_t/k_n (default: not checked "
                  "beyond agreement with the trajectories' alpha_t metadata)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--peak-tolerance", a->peak_tolerance,
                  std::string(kPeakToleranceHelp) +
                      " (default: the calibration's own, recorded by fit in its provenance, inputs[].peak_tolerance; 0 if none)")
      ->check(CLI::Range(0.0, 0.4999));
  cmd->add_flag("--json", a->json, "Print the summary as JSON (schema polyelastic.validation/1) instead of tables");
  cmd->callback([a]() { run_validate(*a); });
}

}  // namespace polyelastic::app
