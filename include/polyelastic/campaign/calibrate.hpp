#pragma once
// A calibration campaign for one particle shape (issue 6; paper Sects. 3-6;
// DESIGN.md "The pipeline"): isotropic packings (one per seed, frictionless
// compaction to p/E*), one triaxial compression per friction x seed with the
// microstructure and the static linear-response moduli at every probe
// instance, then the joint fit of Eq. 29 to the pre-peak rows of the frictions
// that are not held out.
//
// Campaign folder (names that scripts rely on):
//   DIR/calibration.json                  the fit (schema polyelastic.calibration/1)
//   DIR/trajectory-mu<mu>-seed<k>.csv     one per run, held-out runs included
//   DIR/campaign.json                     the resolved scene parameters (checked
//                                         on every rerun), per-run status and wall times
//   DIR/work/packing-seed<k>/             isotropic snapshot of seed k
//   DIR/work/mu<mu>-seed<k>/              the run's checkpoint and its growing trajectory
//
// Interruption. A run appends and flushes each row as soon as it is measured
// and writes an atomic checkpoint of the running state at every instance
// (dem/triaxial.hpp); the running engine is rebuilt from that checkpoint, so a
// campaign stopped at any point (kill, or CalibrateOptions::cancel) and started
// again with the same options resumes every run where its last checkpoint was
// and ends with the same trajectories, bit for bit, hence the same
// calibration. Finished runs and packings are not redone. Independent runs go
// in parallel (one single-threaded engine per worker thread).
//
// Farming over processes (issue 7; farm/farm.hpp): with CalibrateOptions::group
// of R ranks (`mpirun -np R polyelastic calibrate ...`, Slurm `srun -n R ...`)
// rank r makes the packings of seeds k = r, r + R, ... (k counted from 0) and,
// after a barrier, runs r, r + R, ... of the friction-major run list; every
// rank writes only its own files (the packing and run folders it owns, and
// DIR/work/campaign-rank<r>.json for r > 0); after a second barrier rank 0
// merges the ranks' records into DIR/campaign.json and fits. Every run is the
// same single-threaded run whichever rank does it, so an R-rank campaign gives
// the single-process campaign's trajectories, line for line, and its
// calibration. Resuming works as for one process, with any R.
//
// Given packings (CalibrateOptions::from_packings): no compaction; packing k is
// imported as DIR/work/packing-seed<k>/snapshot.txt (project snapshots are
// copied exactly; LAMMPS/LIGGGHTS dumps start at rest) and the runs start from
// it.
#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "polyelastic/campaign/validate.hpp"
#include "polyelastic/dem/protocol.hpp"
#include "polyelastic/farm/farm.hpp"
#include "polyelastic/fit/fit.hpp"
#include "polyelastic/model/calibration.hpp"

namespace polyelastic {

/// The scene of a campaign: what a preset fixes.
struct CampaignScene {
  int particles = 1000;          ///< N per packing
  double pressure = 1e-4;        ///< p / E* of the packing and the lateral stress
  double inertial_number = 1e-3; ///< bound on I = eps_dot_z d sqrt(rho / p)
  double alpha_t = 0.8;          ///< k_t / k_n
  /// Polyhedra: points of a contact closer than this (in d) share their spring
  /// (Scene::merge_length, apply_point_merge; dem::kDefaultMergeLength says why
  /// 0.05); 0 = none, the paper's model. Spheres ignore it.
  double merge_length = dem::kDefaultMergeLength;
  int instances = 16;            ///< probe instances per run (the first at eps_q = 0)
  double max_strain = 0.3;       ///< eps_q of the last instance
  double polydispersity = 0.0;   ///< radius spread w of the packings (dem/protocol.hpp)
  double relax_max_time = 5000;  ///< tau: longest relaxation of an instance to static
  /// Moduli at the instances: "linear" (static linear response, sticking
  /// contacts) or "probe" (dynamic strain probes, paper Sect. 4).
  std::string moduli = "linear";
  double probe_relax_time = 100; ///< tau of relaxation per probe ("probe" only)
};

/// A preset: the scene and the number of seeds used when none is given.
struct Preset {
  CampaignScene scene;
  int seeds = 1;
};

/// "quick", "standard", "paper" (see README, section "calibrate", for what each
/// costs here). Throws ConfigError for another name.
Preset campaign_preset(const std::string& name);
const std::vector<std::string>& preset_names();

struct CalibrateOptions {
  std::string shape = "sphere";  ///< "sphere" or a polyhedron (dem::IsotropicOptions::shape)
  std::vector<double> frictions = {0.1, 0.2, 0.3, 0.4};  ///< mu of the triaxial runs
  std::vector<double> holdout;   ///< frictions run but kept out of the fit (subset of frictions)
  int seeds = campaign_preset("quick").seeds;  ///< packings (and runs per friction)
  std::uint64_t first_seed = 1;  ///< seeds first_seed .. first_seed + seeds - 1
  std::string preset = "quick";  ///< name recorded in campaign.json
  CampaignScene scene = campaign_preset("quick").scene;
  FitOptions fit;                ///< default: joint Ceres fit of the pre-peak rows
  int jobs = 0;                  ///< worker threads per rank; 0 = hardware threads (1 rank) or 1 (R > 1 ranks)
  std::string out_dir;           ///< the campaign folder (created)
  std::string command_line;      ///< recorded in the calibration's provenance
  /// Isotropic packings to start from instead of compacting, one per seed in
  /// seed order (seeds must equal their number): project snapshots or LAMMPS /
  /// LIGGGHTS text dumps of spheres in units of d (interop/packing_files.hpp).
  /// N is taken from them (all the same); scene.pressure must be the pressure
  /// they were made at (it is the lateral stress of the runs).
  std::vector<std::string> from_packings;
  /// Fit (and validate) without the runs that failed, once every other run is
  /// done. A run fails by its physics (e.g. a packing that stops flowing in
  /// a small cell) and the runs are deterministic, so the same command fails
  /// the same way again; false (default): a failed run stops the campaign
  /// before the fit. The failed runs are named in the calibration's provenance
  /// (campaign.runs_failed) and in the summary's message.
  bool skip_failed_runs = false;
  /// Step limit of each packing's isotropic compaction (0 = the protocol's
  /// own, IsotropicOptions::max_steps, 10 M). A packing that is not static
  /// within it fails, and so do its runs (skip_failed_runs then fits without
  /// them); its not-static snapshot is kept, and a later call with no larger
  /// limit reports the failure again instead of compacting anew. Why: one or
  /// two of eight N = 150 dodecahedra packings can stay in the preload hold
  /// for millions of steps, held by a flickering contact point
  /// (docs/relaxation.md, "Two N = 150 packings that do not settle"), where
  /// the others are static within ~150 000 steps.
  std::int64_t packing_max_steps = 0;
  /// The processes the campaign is farmed over (see above); nullptr: this
  /// process alone. Not owned.
  farm::Group* group = nullptr;

  /// Set (e.g. from a signal handler) to stop: every run ends at its last
  /// checkpoint, nothing else is written, the summary says Interrupted.
  const std::atomic<bool>* cancel = nullptr;

  void validate() const;         ///< throws ConfigError
};

enum class CampaignStatus { kCompleted, kInterrupted, kRunFailed };
const char* to_string(CampaignStatus s);

/// One triaxial run of the campaign.
struct RunRecord {
  double mu = 0;
  std::uint64_t seed = 0;
  bool held_out = false;
  std::string label;             ///< "mu0.2-seed1"
  std::string trajectory;        ///< DIR/trajectory-mu0.2-seed1.csv
  std::string status = "pending";  ///< pending | done | reused | interrupted | failed
  std::string message;
  int rows = 0;                  ///< rows in its trajectory now
  int resumed_from = 0;          ///< rows present when this call started it
  double wall_seconds = 0;       ///< of this call
};

/// What the status display gets (serialized: never two calls at once).
struct CampaignProgress {
  enum class Event { kPacking, kRow, kRunDone, kStatus, kFit } event = Event::kStatus;
  std::string message;           ///< a line for the event (empty for kStatus)
  int runs_done = 0, runs_total = 0;
  struct Active {
    std::string label;
    double eps_q = 0, max_strain = 0;
    int next_instance = 0, instances = 0;
  };
  std::vector<Active> active;    ///< runs in progress
  /// A packing being compacted: its last state row (dem::StateRow). A
  /// polyhedral packing can take longer than all its runs (N = 150
  /// dodecahedra: 2-25 min), so the status line shows where it is.
  struct Packing {
    std::uint64_t seed = 0;
    int phase = 0;               ///< dem::StateRow::phase: 1, 2 compression, 3 hold (at the preload if any), 4 hold after it
    std::int64_t steps = 0;
    double phi = 0, p_over_estar = 0, z = 0, ke_ratio = 0;
  };
  std::vector<Packing> packings;  ///< packings in progress
  double elapsed_seconds = 0;
  double eta_seconds = -1;       ///< < 0: not known yet
};

struct CalibrateSummary {
  /// Rank 0 (or one process): the campaign's status. Rank r > 0: kCompleted
  /// when every rank's runs are complete (rank 0 then fits; no calibration
  /// here), else the status of this rank's runs.
  CampaignStatus status = CampaignStatus::kInterrupted;
  int rank = 0, ranks = 1;       ///< of the farm (0 of 1: one process)
  CampaignScene scene;           ///< the scene run (N from the packings when they were given)
  int jobs = 1;                  ///< worker threads of this rank
  std::string message;
  std::vector<RunRecord> runs;   ///< friction-major, then seed
  std::vector<std::string> packings;  ///< snapshot per seed
  double packing_seconds = 0;     ///< summed over the packings made by this call
  double simulation_seconds = 0;  ///< wall time of packings and runs (in parallel) in this call
  double fit_seconds = 0;         ///< fit and hold-out validation
  double wall_seconds = 0;        ///< the whole call
  /// Wall time of every call that worked on this folder and ended (completed or
  /// interrupted by a signal; a SIGKILLed call leaves no record), this one included.
  double cumulative_seconds = 0;
  /// Set when the campaign completed.
  std::optional<Calibration> calibration;
  FitSummary fit;                ///< row selection per training file, diagnostics
  std::string calibration_path;
  /// Held-out frictions: validate() of the calibration on their trajectories.
  std::optional<ValidateSummary> holdout_validation;
  /// Two or more packings: each packing's runs validated with a fit to the
  /// training runs of the others (validate_new_packings), the situation of a
  /// user's sample, which no fit has seen.
  std::optional<NewPackingValidation> new_packing_validation;
  /// Three or more frictions (held-out ones included): each friction's runs
  /// validated with a fit to the runs of the others (validate_left_out by
  /// friction). The hold-out is one of these folds; together they give the
  /// coverage for a sample of unknown friction, which one hold-out in the
  /// middle of the range overstates.
  std::optional<LeftOutValidation> friction_validation;
  /// The joint fit's n and m are not the paper's: Table 1 takes n, m from a
  /// straight line of K against Phi Z_c (Eq. 27, Fig. 9) and r, s from C_ij/K
  /// against a_c (Eq. 28), while the joint fit lets sum_w s differ from 0,
  /// which trades n and m against the a_c terms. So a joint-fit campaign also
  /// fits its training rows by that two-stage procedure (FitMethod::TwoStage,
  /// same options otherwise), the comparison with Table 1 to make. Not
  /// written to the calibration; empty when the fit itself is two-stage.
  std::optional<Calibration> paper_procedure;
  FitSummary paper_procedure_fit;
  std::string paper_procedure_note;  ///< why it is missing, when it failed
};

/// Runs (or resumes) the campaign. Throws ConfigError (options, or DIR holds
/// a campaign with another scene), InputError (unreadable files in DIR),
/// NumericalError (a packing that does not become static; the fit). A run
/// whose engine fails is a result (status kRunFailed, the run's message),
/// the other runs are completed.
CalibrateSummary calibrate(const CalibrateOptions& options,
                           const std::function<void(const CampaignProgress&)>& progress = {});

/// "mu0.2-seed1": %g of mu, the seed in decimal.
std::string run_label(double mu, std::uint64_t seed);
/// The plural of a shape name for messages: "spheres", "dodecahedra", a file
/// path or other name + "s".
std::string shape_plural(const std::string& shape);

}  // namespace polyelastic
