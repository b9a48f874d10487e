// `polyelastic calibrate`: the whole campaign for one shape (packings,
// triaxial runs, fit), resumable. Parses options, calls calibrate(), prints;
// progress goes to stderr. SIGINT / SIGTERM stop the campaign at the runs'
// last checkpoints (a second signal kills at once); the same command resumes.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>
#include <sstream>
#include <thread>

#include "commands.hpp"
#include "interrupt.hpp"
#include "paper_table1.hpp"
#include "polyelastic/campaign/calibrate.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/farm/farm.hpp"
#include "polyelastic/fit/fit.hpp"

namespace polyelastic::app {

namespace {

constexpr char kStopMessage[] =
    "\npolyelastic calibrate: stopping at the runs' last checkpoints (signal again, 2 s or more later, to kill now)\n";

struct CalibrateArgs {
  std::string shape = "sphere";
  std::vector<double> frictions = {0.1, 0.2, 0.3, 0.4};
  std::vector<double> holdout;
  std::string preset = "quick";
  int particles = 0, seeds = 0, instances = 0, jobs = 0;
  long first_seed = 1;
  double pressure = 0, inertial_number = 0, max_strain = 0, alpha_t = -1, relax_max_time = 0;
  double polydispersity = -1, probe_relax_time = 0, merge_length = -1;  // < 0: not given
  std::string moduli = "linear";
  bool all_rows = false, quiet = false, skip_failed = false, uniform_model_error = false, scalar_growth = false;
  double peak_tolerance = 0;
  std::string zc_count = to_string(FitOptions{}.zc_count);
  std::string s_K = "free";
  std::string weights = "independent";
  bool friction_slope = false;
  long long packing_max_steps = 0;
  std::string out;
  std::vector<std::string> from_packings;
};

std::string command_line(const CalibrateArgs& a) {
  std::ostringstream s;
  s << "polyelastic calibrate --shape " << a.shape << " --preset " << a.preset << " --frictions ";
  for (std::size_t i = 0; i < a.frictions.size(); ++i) s << (i ? "," : "") << a.frictions[i];
  if (!a.holdout.empty()) {
    s << " --holdout ";
    for (std::size_t i = 0; i < a.holdout.size(); ++i) s << (i ? "," : "") << a.holdout[i];
  }
  if (a.particles > 0) s << " --particles " << a.particles;
  if (a.seeds > 0) s << " --seeds " << a.seeds;
  if (a.first_seed != 1) s << " --first-seed " << a.first_seed;
  if (a.pressure > 0) s << " --pressure " << a.pressure;
  if (a.inertial_number > 0) s << " --inertial-number " << a.inertial_number;
  if (a.instances > 0) s << " --instances " << a.instances;
  if (a.max_strain > 0) s << " --max-strain " << a.max_strain;
  if (a.alpha_t >= 0) s << " --alpha-t " << a.alpha_t;
  if (a.polydispersity >= 0) s << " --polydispersity " << a.polydispersity;
  if (a.merge_length >= 0) s << " --merge-length " << a.merge_length;
  if (a.relax_max_time > 0) s << " --relax-max-time " << a.relax_max_time;
  if (a.moduli != "linear") s << " --moduli " << a.moduli;
  if (a.probe_relax_time > 0) s << " --probe-relax-time " << a.probe_relax_time;
  if (a.all_rows) s << " --all-rows";
  if (a.peak_tolerance > 0) s << " --peak-tolerance " << a.peak_tolerance;
  if (a.skip_failed) s << " --skip-failed";
  if (a.packing_max_steps > 0) s << " --packing-max-steps " << a.packing_max_steps;
  if (a.uniform_model_error) s << " --uniform-model-error";
  if (a.scalar_growth) s << " --scalar-growth";
  if (a.zc_count != CalibrateArgs{}.zc_count) s << " --zc-count " << a.zc_count;
  if (a.s_K != CalibrateArgs{}.s_K) s << " --s-K " << a.s_K;
  if (a.weights != CalibrateArgs{}.weights) s << " --weights " << a.weights;
  if (a.friction_slope) s << " --friction-slope";
  if (!a.from_packings.empty()) {
    s << " --from-packings";
    for (const auto& f : a.from_packings) s << " " << f;
  }
  s << " --out " << a.out;
  return s.str();
}

// Event lines scroll; the status line (runs, strain per run, ETA) is
// rewritten in place and cleared before the next event line.
bool g_status_shown = false;
// Farmed over R > 1 ranks: event lines carry the rank; only rank 0 shows the
// status line (of its own runs), the others would overwrite it.
int g_rank = 0, g_ranks = 1;

void print_progress(const CampaignProgress& p) {
  if (p.event != CampaignProgress::Event::kStatus) {
    if (g_status_shown) std::fprintf(stderr, "\r%-160s\r", "");
    g_status_shown = false;
    if (g_ranks > 1) std::fprintf(stderr, "[rank %d/%d] %s\n", g_rank, g_ranks, p.message.c_str());
    else std::fprintf(stderr, "%s\n", p.message.c_str());
    std::fflush(stderr);
    return;
  }
  if (g_rank > 0) return;
  g_status_shown = true;
  std::ostringstream s;
  s << "[" << p.runs_done << "/" << p.runs_total << " runs done]";
  for (const auto& k : p.packings) {
    // Phases of dem::StateRow: compression (fast, slow), then the hold(s).
    static const char* phase[] = {"", "compress", "compress", "hold", "hold"};
    char b[120];
    std::snprintf(b, sizeof b, "  packing %llu %s phi %.4f p/E* %.2e Z %.2f", static_cast<unsigned long long>(k.seed),
                  phase[std::clamp(k.phase, 0, 4)], k.phi, k.p_over_estar, k.z);
    s << b;
  }
  for (const auto& a : p.active) {
    char b[120];
    std::snprintf(b, sizeof b, "  %s eps_q %.4f/%.3g (%d/%d)", a.label.c_str(), a.eps_q, a.max_strain,
                  a.next_instance, a.instances);
    s << b;
  }
  char t[80];
  if (p.eta_seconds >= 0)
    std::snprintf(t, sizeof t, "  %.0f s, ETA %.0f s", p.elapsed_seconds, p.eta_seconds);
  else
    std::snprintf(t, sizeof t, "  %.0f s, ETA -", p.elapsed_seconds);
  s << t;
  std::fprintf(stderr, "\r%-160s", s.str().c_str());
  std::fflush(stderr);
}

void run_calibrate(const CalibrateArgs& a) {
  CalibrateOptions o;
  o.shape = a.shape;
  o.frictions = a.frictions;
  o.holdout = a.holdout;
  o.preset = a.preset;
  const Preset pre = campaign_preset(a.preset);
  o.scene = pre.scene;
  o.seeds = a.seeds > 0 ? a.seeds : pre.seeds;
  if (!a.from_packings.empty()) {
    if (a.seeds > 0 && a.seeds != static_cast<int>(a.from_packings.size()))
      throw ConfigError("--seeds " + std::to_string(a.seeds) + " with " + std::to_string(a.from_packings.size()) +
                        " --from-packings: one packing per seed (leave --seeds out)");
    if (a.particles > 0) throw ConfigError("--particles with --from-packings: N is the packings'");
    o.seeds = static_cast<int>(a.from_packings.size());
    o.from_packings = a.from_packings;
  }
  if (a.first_seed < 1) throw ConfigError("--first-seed must be >= 1");
  o.first_seed = static_cast<std::uint64_t>(a.first_seed);
  if (a.particles > 0) o.scene.particles = a.particles;
  if (a.pressure > 0) o.scene.pressure = a.pressure;
  if (a.inertial_number > 0) o.scene.inertial_number = a.inertial_number;
  if (a.instances > 0) o.scene.instances = a.instances;
  if (a.max_strain > 0) o.scene.max_strain = a.max_strain;
  if (a.alpha_t >= 0) o.scene.alpha_t = a.alpha_t;
  if (a.polydispersity >= 0) o.scene.polydispersity = a.polydispersity;
  if (a.merge_length >= 0) {
    if (a.shape == "sphere") throw ConfigError("--merge-length applies to polyhedral shapes only");
    o.scene.merge_length = a.merge_length;
  }
  if (a.relax_max_time > 0) o.scene.relax_max_time = a.relax_max_time;
  o.scene.moduli = a.moduli;
  if (a.probe_relax_time > 0) o.scene.probe_relax_time = a.probe_relax_time;
  if (a.all_rows && a.peak_tolerance > 0) throw ConfigError("--peak-tolerance applies to the pre-peak rows, not with --all-rows");
  if (a.all_rows) o.fit.selection = RowSelection::All;
  o.fit.peak_tolerance = a.peak_tolerance;
  o.fit.model_error_ac = !a.uniform_model_error;
  o.fit.model_error_common = !a.scalar_growth;
  o.fit.zc_count = zc_count_from_string(a.zc_count);
  o.fit.s_K_zero = a.s_K == "zero";
  o.fit.weights = fit_weights_from_string(a.weights);
  o.fit.friction_slope = a.friction_slope;
  o.packing_max_steps = a.packing_max_steps;
  o.skip_failed_runs = a.skip_failed;
  o.jobs = a.jobs;
  o.out_dir = a.out;
  o.command_line = command_line(a);
  o.cancel = &interrupt_state().stop;
  o.validate();

  // Started by mpirun / srun: farm the runs over the ranks (MPI is set up here
  // and finalised when `group` goes); otherwise this process alone.
  const std::unique_ptr<farm::Group> group = farm::world_group(nullptr, nullptr);
  o.group = group.get();
  g_rank = group->rank();
  g_ranks = group->size();

  install_interrupt_handler(kStopMessage);
  CalibrateSummary s;
  try {
    s = calibrate(o, a.quiet ? std::function<void(const CampaignProgress&)>{} : print_progress);
  } catch (const std::exception& e) {
    if (g_ranks == 1) throw;
    // Other ranks may be waiting in a collective: end them all, with the
    // status the error would have given one process.
    const int code = dynamic_cast<const InputError*>(&e) || dynamic_cast<const ConfigError*>(&e) ? 2
                     : dynamic_cast<const NumericalError*>(&e)                                  ? 3
                                                                                                : 1;
    std::fprintf(stderr, "polyelastic calibrate [rank %d/%d]: %s\n", g_rank, g_ranks, e.what());
    std::fflush(stderr);
    group->abort(code);
  }
  remove_interrupt_handler();
  if (!a.quiet && g_status_shown) std::fprintf(stderr, "\n");
  if (s.rank > 0) {
    // Rank 0 prints the campaign; the others say what they did.
    int mine = 0, done = 0;
    for (std::size_t i = 0; i < s.runs.size(); ++i)
      if (static_cast<int>(i) % s.ranks == s.rank) {
        ++mine;
        done += s.runs[i].status == "done" || s.runs[i].status == "reused";
      }
    std::printf("polyelastic calibrate [rank %d/%d]: %d of my %d runs complete; status: %s (%s)\n", s.rank,
                s.ranks, done, mine, to_string(s.status), s.message.c_str());
    if (s.status == CampaignStatus::kInterrupted) throw CLI::RuntimeError(130);
    if (s.status != CampaignStatus::kCompleted) throw NumericalError(s.message);
    return;
  }

  const CampaignScene& sc = o.scene;
  std::printf("polyelastic calibrate: shape %s, preset %s: N = %d, p/E* = %g, I < %g, alpha_t = %g, "
              "%d instances to eps_q = %g, %d seed(s), moduli %s\n",
              o.shape.c_str(), o.preset.c_str(), s.scene.particles, sc.pressure, sc.inertial_number, sc.alpha_t, sc.instances, sc.max_strain, o.seeds, sc.moduli.c_str());
  if (!o.from_packings.empty())
    std::printf("packings given (--from-packings, no compaction): %s ...\n", o.from_packings.front().c_str());
  if (s.ranks > 1)
    std::printf("farmed over %d MPI ranks (run i on rank i mod %d); rank 0 fits\n", s.ranks, s.ranks);
  std::printf("\n  %-16s %-9s %-12s %5s %8s %9s  %s\n", "run", "role", "status", "rows", "resumed", "wall s",
              "trajectory");
  for (const auto& r : s.runs)
    std::printf("  %-16s %-9s %-12s %5d %8d %9.1f  %s%s%s\n", r.label.c_str(), r.held_out ? "held out" : "fit",
                r.status.c_str(), r.rows, r.resumed_from, r.wall_seconds, r.trajectory.c_str(),
                r.message.empty() ? "" : "  ", r.message.c_str());
  std::printf("\ntime: packings %.1f s (summed), packings + runs %.1f s wall on %d job(s) per rank, fit %.1f s, "
              "total %.1f s (all calls on this folder: %.1f s)\n",
              s.packing_seconds, s.simulation_seconds, s.jobs,
              s.fit_seconds, s.wall_seconds, s.cumulative_seconds);
  std::printf("status: %s (%s)\n", to_string(s.status), s.message.c_str());
  if (s.status == CampaignStatus::kInterrupted) throw CLI::RuntimeError(130);
  if (s.status != CampaignStatus::kCompleted) throw NumericalError(s.message);

  const FitSummary& f = s.fit;
  std::printf("\nRows used by the fit (%s):\n",
              a.all_rows ? "all rows" : pre_peak_rule(a.peak_tolerance));
  for (const auto& fs : f.files)
    std::printf("  %-40s %3zu of %3zu rows  %s\n", fs.path.c_str(), fs.n_used, fs.n_rows, fs.reason.c_str());
  std::printf("  %d rows, %d moduli values, chi2 %.1f on %d dof, RMS relative residual %.2f %%\n",
              f.n_instances, f.n_points, f.chi2, f.dof, 100 * f.rms);
  std::printf("  relative noise per modulus (estimated):");
  for (std::size_t j = 0; j < 6; ++j) std::printf("  %s %.2f %%", kModulusNames[j], 100 * f.sigma_rel[j]);
  std::printf("\n");
  if (!a.uniform_model_error) print_model_error_growth(f, "  ");
  print_parameter_table(*s.calibration, s.fit);
  print_paper_procedure(*s.calibration, s.fit.weights, s.paper_procedure, s.paper_procedure_fit,
                        s.paper_procedure_note);
  if (s.holdout_validation) {
    std::printf("\nHeld-out runs (validate):\n");
    std::fputs(validate_summary_table(*s.holdout_validation).c_str(), stdout);
  }
  if (s.new_packing_validation) {
    std::printf("\n");
    std::fputs(new_packing_table(*s.new_packing_validation).c_str(), stdout);
  }
  if (s.friction_validation) {
    std::printf("\n");
    std::fputs(left_out_table(*s.friction_validation).c_str(), stdout);
  }
  std::printf("\nwrote %s\n", s.calibration_path.c_str());
}

}  // namespace

void add_calibrate(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "calibrate",
      "The calibration campaign of one shape: isotropic packings (one per seed; frictionless compaction\n"
      "to p/E*), one triaxial compression per friction x seed with the microstructure and the static\n"
      "linear-response moduli at every instance, then the joint fit of Eq. 29 to the pre-peak rows of\n"
      "the frictions not held out. Writes DIR/calibration.json and DIR/trajectory-mu<mu>-seed<k>.csv\n"
      "(held-out runs included), DIR/campaign.json (scene, runs, times) and DIR/work/ (checkpoints).\n"
      "Runs go in parallel (--jobs), and over processes under MPI: mpirun -np R (or srun -n R) polyelastic\n"
      "calibrate ... gives rank r the packings of seeds r, r+R, ... and the runs r, r+R, ...; rank 0 fits;\n"
      "the result equals the one-process campaign's. Interrupted (Ctrl-C, SIGTERM, kill), the same command resumes every\n"
      "run from its last checkpoint and ends with the same calibration; finished runs are not redone.\n"
      "Units: d = mean diameter, E* = k_n/d, tau = sqrt(m/k_n). Presets (README, 'calibrate', has the\n"
      "cost here): quick = N 500, 3 seeds, p/E* 1e-4, I < 3e-3, 24 instances to eps_q 0.12;\n"
      "quick-poly = the same with N 150, 8 seeds and instances relaxed for at most 1000 tau (for\n"
      "polyhedral shapes: eight packings show the spread between packings that a new sample has);\n"
      "standard = N 1000, 2 seeds, p/E* 1e-4, I < 1e-3, 16 instances to 0.3; paper = N 8000, 1 seed,\n"
      "p/E* 4e-6, I < 1e-3, 16 instances to 0.3; all alpha_t = 0.8.");
  auto a = std::make_shared<CalibrateArgs>();
  cmd->add_option("--shape", a->shape,
                  "Particle shape: sphere, or a polyhedron of data/shapes (e.g. dodecahedron; rounding r_s = "
                  "0.02 d, phi_gas 0.2, time step 0.9 of the shape's limit, as `simulate isotropic --shape`); "
                  "for polyhedra use --preset quick-poly")
      ->capture_default_str();
  cmd->add_option("--frictions", a->frictions, "Interparticle friction coefficients, comma-separated")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--holdout", a->holdout,
                  "Frictions (of --frictions) that are run but kept out of the fit, for validation; "
                  "comma-separated (default: none)")
      ->delimiter(',');
  cmd->add_option("--preset", a->preset, "Scene preset: quick, quick-poly, standard or paper (see above)")
      ->check(CLI::IsMember(preset_names()))
      ->capture_default_str();
  cmd->add_option("--particles", a->particles, "Particles per packing N (default: the preset's)");
  cmd->add_option("--seeds", a->seeds, "Number of packings, i.e. runs per friction (default: the preset's)");
  cmd->add_option("--first-seed", a->first_seed, "First random seed; seeds are consecutive")->capture_default_str();
  cmd->add_option("--pressure", a->pressure, "p/E* of the packings and of the lateral stress (default: preset)");
  cmd->add_option("--inertial-number", a->inertial_number,
                  "Bound on I = eps_dot_z d sqrt(rho/p) during loading (default: preset)");
  cmd->add_option("--instances", a->instances, "Probe instances per run, >= 3 (default: preset)");
  cmd->add_option("--max-strain", a->max_strain, "eps_q of the last instance (default: preset)");
  cmd->add_option("--alpha-t", a->alpha_t, "Stiffness ratio k_t/k_n in [0, 1] (default 0.8)");
  cmd->add_option("--polydispersity", a->polydispersity,
                  "Radius spread w of the packings, radii uniform in [(1-w)/2, (1+w)/2] d (default 0)");
  cmd->add_option("--merge-length", a->merge_length,
                  "Polyhedra: points of one contact closer than this (in d) share their spring, as "
                  "`simulate isotropic --merge-length` (default 0.05: it settles the packings that a flickering point "
                  "held, docs/relaxation.md; 0 = one spring per point, the paper's model and the default of the "
                  "campaigns made before 2026-12-24, which resume with --merge-length 0)")
      ->check(CLI::Range(0.0, 0.2));
  cmd->add_option("--relax-max-time", a->relax_max_time,
                  "Longest relaxation of an instance to static, in tau; then measured anyway, and stderr "
                  "says so (default: 5000, quick-poly 1000)");
  cmd->add_option("--moduli", a->moduli,
                  "Moduli at each instance: linear (static linear response, all contacts sticking) or "
                  "probe (dynamic strain probes of 1e-7, paper Sect. 4)")
      ->check(CLI::IsMember({"linear", "probe"}))
      ->capture_default_str();
  cmd->add_option("--probe-relax-time", a->probe_relax_time,
                  "Relaxation per strain probe, in tau (--moduli probe; default 100)");
  cmd->add_flag("--all-rows", a->all_rows, "Fit every row (default: rows up to and including the peak of q/p)");
  cmd->add_option("--peak-tolerance", a->peak_tolerance,
                  std::string(kPeakToleranceHelp) + " (the held-out validation uses the same rule)")
      ->check(CLI::Range(0.0, 0.4999))
      ->capture_default_str();
  cmd->add_flag("--uniform-model-error", a->uniform_model_error, kUniformModelErrorHelp);
  cmd->add_flag("--scalar-growth", a->scalar_growth, kScalarGrowthHelp);
  cmd->add_option("--zc-count", a->zc_count, kZcCountHelp)
      ->check(CLI::IsMember(zc_count_names()))
      ->capture_default_str();
  add_joint_fit_choices(cmd, &a->s_K, &a->weights);
  cmd->add_flag("--friction-slope", a->friction_slope, kFrictionSlopeHelp);
  cmd->add_option("--jobs", a->jobs,
                  "Runs in parallel per process, one single-threaded engine each (default 0 = hardware threads; "
                  "under mpirun/srun with R > 1 ranks: 1 per rank)")
      ->capture_default_str();
  cmd->add_option("--from-packings", a->from_packings,
                  "Isotropic sphere packings to start the runs from instead of compacting, one per seed "
                  "(seeds 1, 2, ... in the order given): polyelastic snapshots or LAMMPS/LIGGGHTS text dumps "
                  "(ITEM: ATOMS id type x y z radius, lengths in d, at rest). N is theirs; give --pressure "
                  "p/E* they were made at (it is the runs' lateral stress)")
      ->expected(1, -1);
  cmd->add_option("--out", a->out, "Campaign folder (created; holding a campaign: resumed)")->required();
  cmd->add_flag("--quiet", a->quiet, "No progress on stderr");
  cmd->add_option("--packing-max-steps", a->packing_max_steps,
                  "Step limit of each packing's compaction (default 0 = the protocol's, 10 M). A packing not static "
                  "within it fails with its runs (--skip-failed fits without them), and a later call with no larger "
                  "limit says so at once. A flickering contact point can hold one of several N = 150 dodecahedra "
                  "packings for millions of steps where the others need ~150 000 (docs/relaxation.md)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--skip-failed", a->skip_failed,
                "Fit and validate without the runs that failed (named in the output and in the calibration's "
                "provenance) once every other run is done. The runs are deterministic: without this flag a failed "
                "run fails again on every rerun and the campaign never fits");
  cmd->callback([a]() { run_calibrate(*a); });
}

}  // namespace polyelastic::app
