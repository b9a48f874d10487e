// `polyelastic fit`: trajectories -> calibration JSON (Eq. 29 parameters with
// their covariance). Parses options, calls fit_calibration(), prints.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>

#include "commands.hpp"
#include "paper_table1.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/fit/fit.hpp"
#include "polyelastic/model/calibration.hpp"
#include "polyelastic/model/trajectory.hpp"

namespace polyelastic::app {

namespace {

struct FitArgs {
  std::vector<std::string> trajectories;
  std::string out;
  std::string method = "joint";
  bool constraints = false;
  bool friction_slope = false;
  std::string s_K = "free";
  std::string weights = "independent";
  std::string loss = "none";
  double loss_scale = 0;
  double max_strain = 0;
  double peak_tolerance = 0;
  bool all_rows = false;
  double alpha_t = -1;
  double sigma_rel = 0;
  std::string moduli = "C11,C22,C12,C23,C44,C55";
  std::string model_error = "residuals";
  bool uniform_model_error = false;
  bool scalar_growth = false;
  std::string zc_count = to_string(FitOptions{}.zc_count);
};

std::string command_line(const FitArgs& a) {
  std::ostringstream s;
  s << "polyelastic fit --trajectory";
  for (const auto& t : a.trajectories) s << ' ' << t;
  s << " --out " << a.out << " --method " << a.method;
  if (a.constraints) s << " --constraints";
  if (a.friction_slope) s << " --friction-slope";
  if (a.s_K != "free") s << " --s-K " << a.s_K;
  if (a.weights != "independent") s << " --weights " << a.weights;
  if (a.loss != "none") s << " --loss " << a.loss;
  if (a.loss_scale > 0) s << " --loss-scale " << a.loss_scale;
  if (a.max_strain > 0) s << " --max-strain " << a.max_strain;
  if (a.all_rows) s << " --all-rows";
  if (a.peak_tolerance > 0) s << " --peak-tolerance " << a.peak_tolerance;
  if (a.alpha_t >= 0) s << " --alpha-t " << a.alpha_t;
  if (a.sigma_rel > 0) s << " --sigma-rel " << a.sigma_rel;
  if (a.moduli != FitArgs{}.moduli) s << " --moduli " << a.moduli;
  if (a.model_error != FitArgs{}.model_error) s << " --model-error " << a.model_error;
  if (a.uniform_model_error) s << " --uniform-model-error";
  if (a.scalar_growth) s << " --scalar-growth";
  if (a.zc_count != FitArgs{}.zc_count) s << " --zc-count " << a.zc_count;
  return s.str();
}

void run_fit(const FitArgs& a) {
  FitOptions o;
  o.method = fit_method_from_string(a.method);
  o.constraints = a.constraints;
  o.friction_slope = a.friction_slope;
  o.s_K_zero = a.s_K == "zero";
  o.weights = fit_weights_from_string(a.weights);
  o.loss = fit_loss_from_string(a.loss);
  o.loss_scale = a.loss_scale;
  if (a.all_rows && a.max_strain > 0) throw ConfigError("--all-rows and --max-strain exclude each other");
  if (a.peak_tolerance > 0 && (a.all_rows || a.max_strain > 0))
    throw ConfigError("--peak-tolerance applies to the pre-peak rows, not with --all-rows or --max-strain");
  o.peak_tolerance = a.peak_tolerance;
  if (a.all_rows) o.selection = RowSelection::All;
  if (a.max_strain > 0) {
    o.selection = RowSelection::MaxStrain;
    o.max_strain = a.max_strain;
  }
  if (a.alpha_t >= 0) o.alpha_t = a.alpha_t;
  if (a.sigma_rel > 0) {
    std::array<double, 6> s;
    s.fill(a.sigma_rel);
    o.sigma_rel = s;
  }
  o.use_modulus.fill(false);
  {
    std::stringstream ss(a.moduli);
    std::string item;
    while (std::getline(ss, item, ',')) {
      const Modulus m = modulus_from_name(item);
      if (m == Modulus::K)
        throw ConfigError("K is not fitted: it is Eq. 23 of C11..C23 (see 'polyelastic fit --help')");
      o.use_modulus[static_cast<std::size_t>(m)] = true;
    }
  }
  o.model_error = model_error_method_from_string(a.model_error);
  o.model_error_ac = !a.uniform_model_error;
  o.model_error_common = !a.scalar_growth;
  o.zc_count = zc_count_from_string(a.zc_count);
  o.command_line = command_line(a);
  o.validate();

  std::vector<Trajectory> trajs;
  for (const auto& p : a.trajectories) trajs.push_back(read_trajectory(p));

  FitSummary sum;
  const Calibration cal = fit_calibration(trajs, o, &sum);
  if (sum.status != FitStatus::Converged)
    throw NumericalError(sum.message + "; no calibration written");

  std::printf("polyelastic fit: %zu trajectories, shape %s, alpha_t %g\n", trajs.size(), cal.shape.c_str(),
              cal.alpha_t);
  std::printf("method %s, weights %s, s_K %s, Eq. 6 %s, loss %s, friction slope %s\n",
              o.method == FitMethod::Joint ? "joint (Ceres)" : "two-stage (paper Sect. 6.2, linear)",
              o.method == FitMethod::Joint ? to_string(o.weights) : "-", cal.fit.s_K_zero ? "0 (Eq. 27)" : "free",
              o.constraints ? "imposed" : "free", to_string(o.loss),
              o.friction_slope ? "fitted (Eq. 29')" : "none (Eq. 29)");
  const char* rule = o.selection == RowSelection::PrePeak
                         ? pre_peak_rule(o.peak_tolerance)
                         : o.selection == RowSelection::MaxStrain ? "rows with eps_q <= --max-strain"
                                                                   : "all rows";
  std::printf("\nRow selection (%s):\n", rule);
  std::size_t width = 4;
  for (const auto& f : sum.files) width = std::max(width, f.path.size());
  std::printf("  %-*s %5s %5s  %s\n", static_cast<int>(width), "file", "rows", "used", "detail");
  for (const auto& f : sum.files)
    std::printf("  %-*s %5zu %5zu  %s\n", static_cast<int>(width), f.path.c_str(), f.n_rows, f.n_used,
                f.reason.c_str());

  std::printf("\nFit: %s\n", sum.message.c_str());
  std::printf("  %d rows, %d moduli, %d free parameters, chi2 = %.1f, dof = %d, RMS relative residual %.3f %%\n",
              sum.n_instances, sum.n_points, sum.n_free, sum.chi2, sum.dof, 100 * sum.rms);
  std::printf("  Phi Z_c in [%.3f, %.3f], a_c in [%.3f, %.3f]\n", cal.fit.phi_zc_min, cal.fit.phi_zc_max,
              cal.fit.ac_min, cal.fit.ac_max);
  std::printf("  relative noise per modulus (%s):", sum.sigma_estimated ? "estimated" : "given");
  for (std::size_t j = 0; j < 6; ++j)
    if (o.use_modulus[j]) std::printf("  %s %.3f %%", kModulusNames[j], 100 * sum.sigma_rel[j]);
  std::printf("\n");
  if (sum.weights == FitWeights::Correlated) {
    std::printf("  weights: correlated (--weights correlated); correlation of the rows' relative residuals they use:\n");
    const auto& R = sum.weight_covariance;
    for (int j = 0; j < 6; ++j) {
      if (!o.use_modulus[static_cast<std::size_t>(j)]) continue;
      std::printf("    %-4s", kModulusNames[j]);
      for (int k = 0; k < 6; ++k)
        if (o.use_modulus[static_cast<std::size_t>(k)]) std::printf(" %+.2f", R(j, k) / std::sqrt(R(j, j) * R(k, k)));
      std::printf("\n");
    }
  } else if (sum.sigma_estimated && o.loss == FitLoss::None) {
    std::printf("  (sigma estimated from the residuals: chi2 = dof by construction)\n");
  }
  if (sum.model_error) {
    const auto& R = sum.model_error->matrix;
    std::printf("  model-error covariance (%s, %d rows): sd and correlation\n", sum.model_error->method.c_str(),
                sum.model_error->n_rows);
    for (int j = 0; j < 6; ++j) {
      if (!o.use_modulus[static_cast<std::size_t>(j)]) continue;
      std::printf("    %-4s %6.2f %%  ", kModulusNames[j], 100 * std::sqrt(R(j, j)));
      for (int k = 0; k < 6; ++k)
        if (o.use_modulus[static_cast<std::size_t>(k)]) std::printf(" %+.2f", R(j, k) / std::sqrt(R(j, j) * R(k, k)));
      std::printf("\n");
    }
    if (o.model_error_ac) print_model_error_growth(sum, "    ");
    for (std::size_t f = 0; f < sum.fold_mean_error.size(); ++f) {
      if (!sum.lofo_frictions.empty())
        std::printf("    fold mu = %g, mean relative prediction error:", sum.lofo_frictions[f]);
      else
        std::printf("    fold %s, mean relative prediction error:", sum.lopo_packings[f].c_str());
      for (std::size_t j = 0; j < 6; ++j)
        if (o.use_modulus[j]) std::printf(" %s %+.2f %%", kModulusNames[j], 100 * sum.fold_mean_error[f][j]);
      std::printf("\n");
    }
  }

  print_parameter_table(cal, sum);
  if (o.method == FitMethod::Joint && table1_for(cal.shape))
    std::printf("  Table 1's n and m come from the paper's two-stage fit (K against Phi Z_c, Eq. 27; then C_ij/K\n"
                "  against a_c, Eq. 28); the joint fit weights the moduli %s, and its n, m differ\n"
                "  from that: compare Table 1 with `--method two-stage` (docs/calibrate.md, \"s_K and the\n"
                "  weighting of the joint fit\").\n",
                o.weights == FitWeights::Correlated ? "by their correlated misfit" : "each by its own noise");
  std::printf("\nModel checks (0 if Eq. 27 / Eq. 6 hold exactly):\n");
  std::printf("  s_K = sum_w s           = %+.4f +- %.4f%s\n", sum.s_K, sum.s_K_sigma,
              o.method == FitMethod::TwoStage ? "  (by construction of the two-stage fit)"
                                              : cal.fit.s_K_zero ? "  (imposed, Eq. 27)" : "");
  std::printf("  r22 - r23 - 2 r44       = %+.4f +- %.4f%s\n", sum.ti_r, sum.ti_r_sigma,
              o.constraints ? "  (imposed)" : "");
  std::printf("  s22 - s23 - 2 s44       = %+.4f +- %.4f%s\n", sum.ti_s, sum.ti_s_sigma,
              o.constraints ? "  (imposed)" : "");
  std::printf("  file K vs Eq. 23 of the file's C: max relative deviation %.2e (K is never fitted)\n",
              sum.k_column_max_rel_dev);

  // What invert will read must pass its validation (m > 0, PSD covariance):
  // check before anything is written.
  parse_calibration(calibration_to_json(cal), a.out);
  write_calibration(a.out, cal);
  std::printf("\nwrote %s\n", a.out.c_str());
}

}  // namespace

void add_fit(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "fit",
      "Fit Eq. 29, C_ij/E* = (n + m Phi Z_c)(r_ij + s_ij a_c), to trajectory CSVs and write a calibration JSON.\n"
      "Data: C11 C22 C12 C23 C44 C55 of the selected rows (the K column is Eq. 23 of them and is not fitted).\n"
      "Gauge: sum_w r = 1 with the Eq. 23 weights, i.e. K = E*(n + m Phi Z_c) at a_c = 0 (at every a_c with --s-K zero,\n"
      "Eq. 27).\n"
      "Noise: relative error per modulus, estimated from the residuals unless --sigma-rel is given.");
  auto a = std::make_shared<FitArgs>();
  cmd->add_option("--trajectory", a->trajectories,
                  "Trajectory CSV file(s) of one shape and alpha_t (docs/formats.md, 'Trajectory CSV')")
      ->required()
      ->expected(1, -1);
  cmd->add_option("--out", a->out, "Calibration JSON to write (atomically; nothing is written on error)")
      ->required();
  cmd->add_option("--method", a->method,
                  "joint: all moduli of all rows in one Ceres fit; two-stage: the paper's linear fits "
                  "(K = n + m Phi Z_c, then C_ij/K = r_ij + s_ij a_c)")
      ->check(CLI::IsMember({"joint", "two-stage"}))
      ->capture_default_str();
  cmd->add_flag("--constraints", a->constraints,
                "Impose Eq. 6 (r22 - r23 = 2 r44, s22 - s23 = 2 s44) exactly, with s_K = 0 (joint only)");
  add_joint_fit_choices(cmd, &a->s_K, &a->weights);
  cmd->add_flag("--friction-slope", a->friction_slope, kFrictionSlopeHelp);
  cmd->add_option("--loss", a->loss, "Robust loss on the normalized residuals (joint only)")
      ->check(CLI::IsMember({"none", "huber", "cauchy"}))
      ->capture_default_str();
  cmd->add_option("--loss-scale", a->loss_scale,
                  "Loss scale in units of the residual sigma (default: huber 1.345, cauchy 2.385)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--max-strain", a->max_strain,
                  "Use rows with eps_q <= this strain (dimensionless) instead of the pre-peak rows")
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--all-rows", a->all_rows,
                "Use every row (default: rows up to and including the peak of q/p, per file)");
  cmd->add_option("--peak-tolerance", a->peak_tolerance, kPeakToleranceHelp)
      ->check(CLI::Range(0.0, 0.4999))
      ->capture_default_str();
  cmd->add_option("--alpha-t", a->alpha_t,
                  "Stiffness ratio k_t/k_n of the calibration; must match the files' 'alpha_t' metadata "
                  "(default: taken from it)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--sigma-rel", a->sigma_rel,
                  "Known relative error of every modulus (e.g. 0.01 = 1 %); then chi2 tests the fit "
                  "(default: sigma per modulus estimated from the residuals)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--model-error", a->model_error,
                  "Model-error covariance carried in the calibration (the correlated 6 x 6 misfit of Eq. 29 "
                  "that invert/validate add to the data covariance): residuals = from the fit's residuals, "
                  "dof-corrected; lofo = from leave-one-friction-out predictions (needs >= 3 frictions; "
                  "includes the variation between frictions); lopo = from leave-one-packing-out predictions "
                  "(needs >= 2 packings; the error for a NEW packing of the calibration's size, its finite-size "
                  "offset included); new-packing = within-packing misfit plus the spread between packings "
                  "(needs >= 2 packings; the same question, of full rank); none")
      ->check(CLI::IsMember({"none", "residuals", "lofo", "lopo", "new-packing"}))
      ->capture_default_str();
  cmd->add_flag("--uniform-model-error", a->uniform_model_error, kUniformModelErrorHelp);
  cmd->add_flag("--scalar-growth", a->scalar_growth, kScalarGrowthHelp);
  cmd->add_option("--zc-count", a->zc_count, kZcCountHelp)
      ->check(CLI::IsMember(zc_count_names()))
      ->capture_default_str();
  cmd->add_option("--moduli", a->moduli,
                  "Comma-separated moduli to fit; only C44 may be left out, with --constraints")
      ->capture_default_str();
  cmd->callback([a]() { run_fit(*a); });
}

}  // namespace polyelastic::app
