// `polyelastic invert`: Phi Z_c, Z_c and a_c with uncertainty from measured
// moduli, by inverting Eq. 29 with a calibration.
#include <cstdio>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/inverse/run.hpp"

namespace polyelastic::app {

namespace {
struct InvertArgs {
  std::string calibration, measurements, out, id = "cli";
  std::array<double, kNumModuli> value = Measurement::filled(kNotGiven);
  std::array<double, kNumModuli> sigma = Measurement::filled(kNotGiven);
  double phi = kNotGiven, sigma_phi = kNotGiven;
  double alpha_t = kNotGiven;
  double sigma_rel = 0.01, sigma_abs = 0.0, estar = 1.0;
  std::array<double, 4> velocity = {kNotGiven, kNotGiven, kNotGiven, kNotGiven};
  std::array<double, 4> sigma_velocity = {kNotGiven, kNotGiven, kNotGiven, kNotGiven};
  double rho = kNotGiven, sigma_rho = kNotGiven, void_ratio = kNotGiven, sigma_void_ratio = kNotGiven;
  double p = kNotGiven, sigma_p = kNotGiven;
  double friction = kNotGiven;
  std::string unit;
  double kn = kNotGiven, d = kNotGiven, sigma_estar_rel = 0.0;
  bool hertz = false;
  double E = kNotGiven, sigma_E = 0.0, nu = kNotGiven, sigma_nu = 0.0, hertz_prefactor = 1.0;
  int samples = 0;
  std::uint64_t seed = 1;
  bool no_cal_cov = false, json = false, no_model_error = false;
};
}  // namespace

void add_invert(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "invert",
      "Estimate Phi Z_c, Z_c and a_c with standard errors and 95 % intervals from measured elastic\n"
      "moduli by inverting C_ij = E* (n + m Phi Z_c)(r_ij + s_ij a_c) (Eq. 29) with a calibration.\n"
      "Moduli are over E* unless --estar is given. Output: a table on stdout (or --json), and\n"
      "--out FILE.csv with the columns of docs/formats.md.");
  auto a = std::make_shared<InvertArgs>();
  cmd->add_option("--calibration", a->calibration, "Calibration JSON (docs/formats.md), e.g. "
                  "data/calibrations/paper-table1-dodecahedra.json")
      ->required()->check(CLI::ExistingFile);
  cmd->add_option("--measurements", a->measurements,
                               "Measured moduli CSV: id, any of C11 C22 C12 C23 C44 C55 K, optional "
                               "sigma_<modulus>, phi, sigma_phi, mu (docs/formats.md)");
  std::vector<CLI::Option*> single;
  for (std::size_t i = 0; i < kNumModuli; ++i) {
    const std::string nm = kModulusNames[i];
    single.push_back(cmd->add_option("--" + nm, a->value[i],
                                     "One measurement: " + nm + " (over E*, or in the unit of --estar)"));
    single.push_back(cmd->add_option("--sigma-" + nm, a->sigma[i],
                                     "Standard error of --" + nm + " (same unit; default: --sigma-rel)"));
  }
  single.push_back(cmd->add_option("--phi", a->phi, "One measurement: packing fraction Phi (gives Z_c)"));
  single.push_back(cmd->add_option("--sigma-phi", a->sigma_phi, "Standard error of --phi (default 0)"));
  single.push_back(cmd->add_option("--id", a->id, "One measurement: its id in the output")->capture_default_str());
  const std::array<const char*, 4> vflag = {"--vp-z", "--vp-x", "--vs-zx", "--vs-xy"};
  const std::array<const char*, 4> vwhat = {
      "P-wave speed along the symmetry axis z (m/s): C11 = rho vp_z^2",
      "P-wave speed across the axis (m/s): C22 = rho vp_x^2",
      "S-wave speed, z-x plane (m/s): C55 = rho vs_zx^2",
      "S-wave speed, transverse x-y plane (m/s): C44 = rho vs_xy^2"};
  for (std::size_t j = 0; j < 4; ++j) {
    single.push_back(cmd->add_option(vflag[j], a->velocity[j], std::string("One measurement: ") + vwhat[j]));
    single.push_back(cmd->add_option(std::string("--sigma-") + (vflag[j] + 2), a->sigma_velocity[j],
                                     std::string("Standard error of ") + vflag[j] + " (m/s)"));
  }
  single.push_back(cmd->add_option("--rho", a->rho, "One measurement: bulk density (kg/m^3), needed by wave speeds"));
  single.push_back(cmd->add_option("--sigma-rho", a->sigma_rho, "Standard error of --rho (kg/m^3)"));
  single.push_back(cmd->add_option("--void-ratio", a->void_ratio, "One measurement: void ratio e > 0, Phi = 1/(1 + e)"));
  single.push_back(cmd->add_option("--sigma-void-ratio", a->sigma_void_ratio, "Standard error of --void-ratio"));
  cmd->add_option("--unit", a->unit,
                  "Unit of the moduli, sigmas, pressures, E and --estar: Pa, kPa, MPa or GPa (default: moduli "
                  "over E*). Required with wave speeds, --hertz or --kn/--d");
  cmd->add_option("--kn", a->kn, "Linear contacts: normal stiffness k_n (N/m); with --d gives E* = k_n/d");
  cmd->add_option("--d", a->d, "Linear contacts: particle size d (m) of the calibration's E* definition");
  cmd->add_option("--sigma-estar-rel", a->sigma_estar_rel,
                  "Relative standard error of E* (--estar or --kn/--d), common to all moduli of a row")
      ->capture_default_str();
  cmd->add_flag("--hertz", a->hertz,
                "Hertz-Mindlin contacts: E* = Etilde (p/(Etilde Phi Z_c))^(1/3), Etilde = E/(1 - nu^2), "
                "solved with Phi Z_c (needs --unit, --E, --nu and p per row or --p)");
  cmd->add_option("--E", a->E, "Hertz: Young's modulus of the grain material (in --unit)");
  cmd->add_option("--sigma-E", a->sigma_E, "Hertz: standard error of --E (in --unit)")->capture_default_str();
  cmd->add_option("--nu", a->nu, "Hertz: Poisson's ratio of the grain material");
  cmd->add_option("--sigma-nu", a->sigma_nu, "Hertz: standard error of --nu")->capture_default_str();
  cmd->add_option("--hertz-prefactor", a->hertz_prefactor,
                  "Hertz: constant multiplying E* (the paper gives E* up to a constant)")
      ->capture_default_str();
  cmd->add_option("--p", a->p, "Confining pressure (in --unit) for rows without a p column value");
  cmd->add_option("--sigma-p", a->sigma_p, "Standard error of --p (in --unit; default 0)");
  cmd->add_option("--friction", a->friction,
                  "Interparticle friction mu for rows without a mu column value. Needed only by a "
                  "calibration with a friction slope (fit --friction-slope: s_ij + t_ij mu, Eq. 29')")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--estar", a->estar,
                  "E* in the unit of the moduli: moduli, their sigmas and --sigma-abs are divided by it "
                  "(default 1: moduli already over E*)");
  auto* rel = cmd->add_option("--sigma-rel", a->sigma_rel,
                              "Relative standard error (fraction: 0.01 = 1 %) of a modulus without its own sigma")
                  ->capture_default_str()->check(CLI::PositiveNumber);
  auto* abs = cmd->add_option("--sigma-abs", a->sigma_abs,
                              "Absolute standard error (unit of the moduli) of a modulus without its own "
                              "sigma, instead of --sigma-rel")
                  ->check(CLI::PositiveNumber);
  rel->excludes(abs);
  cmd->add_option("--alpha-t", a->alpha_t,
                  "Require the calibration to hold for this stiffness ratio k_t/k_n (error otherwise)");
  auto* smp = cmd->add_option("--samples", a->samples,
                              "Monte-Carlo resamples per measurement (GSL mt19937) instead of linearized "
                              "uncertainty; 0 = linearized (default), else >= 20")
                  ->check(CLI::NonNegativeNumber);
  cmd->add_option("--seed", a->seed, "Seed of the Monte-Carlo generator")->capture_default_str()->needs(smp);
  cmd->add_flag("--no-calibration-covariance", a->no_cal_cov,
                "Do not propagate the calibration's parameter covariance (default: propagated when the "
                "calibration has one; published calibrations have none)");
  cmd->add_flag("--no-model-error", a->no_model_error,
                "Do not add the calibration's model-error covariance (the correlated misfit of Eq. 29 its fit "
                "estimated; docs/inverse.md) to the data covariance (default: added when the calibration has one)");
  cmd->add_option("--out", a->out, "Write the results CSV here (atomically, only if every row succeeded)");
  cmd->add_flag("--json", a->json, "Print one JSON document on stdout instead of the table");

  cmd->callback([a, single]() {
    bool any_single = false;
    for (const auto* o : single) any_single = any_single || o->count() > 0;
    if (!a->measurements.empty() && any_single)
      throw ConfigError("--measurements and the one-measurement options (--C11 ... --K, --phi, --id) "
                        "exclude each other");
    InvertRequest req;
    req.calibration_path = a->calibration;
    req.measurements_path = a->measurements;
    if (a->measurements.empty()) {
      Measurement m;
      m.id = a->id;
      m.value = a->value;
      m.sigma = a->sigma;
      m.phi = a->phi;
      m.sigma_phi = a->sigma_phi;
      m.velocity = a->velocity;
      m.sigma_velocity = a->sigma_velocity;
      m.rho = a->rho;
      m.sigma_rho = a->sigma_rho;
      m.void_ratio = a->void_ratio;
      m.sigma_void_ratio = a->sigma_void_ratio;
      req.single = m;
    }
    req.unit = a->unit;
    if (a->kn == a->kn) req.kn = a->kn;
    if (a->d == a->d) req.d = a->d;
    req.default_pressure = a->p;
    req.default_sigma_pressure = a->sigma_p;
    req.default_friction = a->friction;
    req.options.sigma_estar_rel = a->sigma_estar_rel;
    req.options.hertz.enabled = a->hertz;
    req.options.hertz.E = a->E;
    req.options.hertz.sigma_E = a->sigma_E;
    req.options.hertz.nu = a->nu;
    req.options.hertz.sigma_nu = a->sigma_nu;
    req.options.hertz.prefactor = a->hertz_prefactor;
    if (a->alpha_t == a->alpha_t) req.alpha_t = a->alpha_t;
    req.options.sigma_rel = a->sigma_rel;
    req.options.sigma_abs = a->sigma_abs;
    req.options.estar = a->estar;
    req.options.monte_carlo_samples = a->samples;
    req.options.seed = a->seed;
    req.options.propagate_calibration = !a->no_cal_cov;
    req.options.model_error = !a->no_model_error;

    const InvertRun run = run_invert(req);
    if (!a->out.empty()) write_file_atomic(a->out, results_to_csv(run.results));
    std::cout << (a->json ? results_to_json(run.inverter, run.context, run.results, run.trends)
                          : results_to_table(run.inverter, run.context, run.results, run.trends));
    if (!a->out.empty() && !a->json) std::cout << "wrote " << a->out << "\n";
  });
}

}  // namespace polyelastic::app
