#pragma once
// Preparation protocols built on the engine.
//
// Isotropic compaction (DESIGN.md, "Notes from measurements"):
//  1. gas: N spheres placed at random without overlap (random sequential
//     addition) in a cubic cell at solid fraction phi_gas, at rest;
//  2. fast: isotropic compression at the strain rate fast_rate to phi_fast;
//  3. slow: compression at slow_rate until the pressure reaches the target;
//  4. hold, until the packing is static at the target pressure, by one of
//     (IsotropicOptions::relax; docs/relaxation.md has the measurements):
//     - fire (default): FIRE (fire.hpp) at fixed cell, its step growing to the
//       critical step, alternating with affine volume steps x <- s x, h <- s h.
//       A volume step is taken at a check when p is off target and the
//       fixed-cell relaxation has brought the unbalanced force ratio below
//       fire_rescale_unbalanced (forces only; or p is below half the target: an unjammed
//       packing has no meaningful ratio). Its size follows p(ln V) of the
//       relaxed states: the secant through the last two, started with the
//       affine bulk modulus of the contacts (an upper bound of the relaxed
//       one, so the first steps undershoot), at most fire_max_volume_step.
//       The alternative, FIRE with the servo moving the cell continuously,
//       was measured first and dropped: at a fixed step it was no faster
//       than the servo alone (N = 150-250: 1.07-1.7x the servo's steps), as
//       the packing keeps rearranging while the cell moves.
//     - servo: the stress servo holds p at the target (it does not hold the
//       volume: near jamming a packing relaxed at fixed volume can lose almost
//       all its pressure) while the packing relaxes at the weak drag.
//     Static means:
//       - E_kin / E_elastic < ke_tol, its largest value over the check
//         interval (sampled every 10 steps: a FIRE restart zeroes E_kin, so
//         the value at the check alone can pass an unrelaxed packing),
//       - unbalanced force ratio (mean |F_i| / mean |f_c|; polyhedra: also
//         the net torque, Engine::unbalanced_ratio) < unbalanced_tol,
//       - |p / p_target - 1| < pressure_tol,
//       - number of contacts unchanged over stable_checks consecutive checks
//         (one check every check_interval / dt_0 steps: check_interval tau,
//         or more when FIRE has raised the step).
//  Preload (optional, preload_pressure > pressure): steps 3-4 first go to the
//  preload pressure and hold there until static (phase 3), then the target
//  is lowered to the pressure and the hold continues (phase 4): the packing
//  approaches its final state from above, by decompression, as in the
//  jamming literature (O'Hern et al. 2003). Why: frictionless polyhedra
//  compressed from below to p/E* = 1e-4 stay in a slowly creeping hypostatic
//  state (Z_c ~ 10.7, pressure decaying at fixed volume; docs/polyhedral-
//  contact-continuity.md) that does not become static in 10^5-10^6 steps,
//  while at 1e-3 they jam and relax to static isostatic states (N = 200
//  dodecahedra: Z_c 12.00, 87 500 steps). Decompressing a jammed packing
//  keeps it in its basin: contacts open, the network stays rigid.
// All rates are linear strain rates per tau on each axis, tau = sqrt(m/k_n).
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/fire.hpp"
#include "polyelastic/dem/servo.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/micro/microstructure.hpp"

namespace polyelastic::dem {

/// N spheres of mean diameter 1, radii uniform in [(1 - w) / 2, (1 + w) / 2]
/// for polydispersity w (rescaled so that the sample mean diameter is exactly
/// 1), placed without overlap at solid fraction phi in a cubic cell, at rest.
/// Throws ConfigError for phi outside (0, 0.35] (random sequential addition
/// jams near 0.38), w outside [0, 0.9], or when placement fails.
Scene random_gas(int n, double phi, double polydispersity, std::uint64_t seed,
                 double density = 1.0);

/// N sphero-polyhedra of one shape (scene_polyhedron(shape, rounding), d = 1)
/// at solid fraction phi, at rest, with uniformly random orientations: their
/// bounding spheres are placed without overlap by random_gas (so the
/// bounding-sphere fraction phi (2 R_b)^3 must stay below 0.35; the error
/// says which phi is the most). Throws ConfigError / InputError.
Scene random_polyhedra_gas(int n, double phi, const std::string& shape, double rounding,
                           std::uint64_t seed, double density = 1.0);

struct StateRow;

/// The `protocol` of run_isotropic's checkpoints (IsotropicOptions::checkpoint_path).
inline constexpr const char* kIsotropicCheckpoint = "isotropic checkpoint";

/// The merge length (Scene::merge_length, in d) of polyhedral compactions and
/// campaigns unless told otherwise. Why 0.05 d: with one spring per point a
/// corner born beside another adds a whole spring at once, and dense packings
/// held on such a switch never become static (docs/polyhedral-contact-
/// continuity.md, section 2). Merged within 0.05 d, 15 of 16 N = 150 dodecahedra
/// packings became static against 10 of 12, in 0.61 of the steps, with Z_c and
/// Phi unchanged (paired over seeds: -0.018 +- 0.029 and -0.0001 +- 0.0025), and
/// N = 1000 seeds that had never settled did (docs/relaxation.md, "Energy shares,
/// faded in"). 0.05 d stays far below the edges (about 0.4 d for dodecahedra,
/// 0.6 d for icosahedra), so only near-coincident points share a spring. 0 is the
/// paper's one spring per point (Sect. 2). Spheres have one point per contact.
inline constexpr double kDefaultMergeLength = 0.05;

struct IsotropicOptions {
  /// "sphere", or a polyhedron (name in data/shapes or vertex file) with
  /// rounding radius r_s in units of the equal-volume diameter d.
  std::string shape = "sphere";
  double rounding = 0.02;
  /// Polyhedra: the normal of multi-point contacts (ContactNormal). With
  /// `initial`, the run continues under this choice whatever the scene's
  /// (simulate isotropic --from keeps the snapshot's unless told otherwise).
  ContactNormal contact_normal = ContactNormal::PerPoint;
  /// Polyhedra: Scene::merge_length, points of a pair closer than this (in d)
  /// share their spring (apply_point_merge). 0 = none (the paper's model). As
  /// contact_normal, it overrides a given scene's; a resumed run must keep it.
  /// Spheres ignore it, as they ignore `rounding`.
  double merge_length = kDefaultMergeLength;
  int n_particles = 1000;
  std::uint64_t seed = 1;
  double pressure = 1e-4;        ///< target p / E*
  /// Pressure p/E* to compress to and make static first, then decompress
  /// from to `pressure` (0 = none; must exceed `pressure`, at most 1e-2).
  double preload_pressure = 0;
  double polydispersity = 0.0;   ///< w, radius spread (see random_gas)
  double phi_gas = 0.30;
  double phi_fast = 0.58;
  double fast_rate = 1e-3;       ///< per tau
  double slow_rate = 3e-5;       ///< per tau
  EngineOptions engine = default_engine();
  ServoOptions servo = default_servo();
  double ke_tol = 1e-8;
  double unbalanced_tol = 1e-3;
  double pressure_tol = 1e-2;
  int stable_checks = 5;
  double check_interval = 50.0;  ///< tau
  double state_interval = 50.0;  ///< tau between rows of the state CSV
  /// Hold-phase relaxation: Servo = the servo alone at the engine's weak drag;
  /// Fire = FIRE at fixed cell alternating with affine volume steps (see the
  /// header comment).
  enum class Relax { Servo, Fire };
  Relax relax = Relax::Fire;
  FireOptions fire;
  /// Fire: the volume is stepped when the fixed-cell relaxation has brought
  /// the unbalanced force ratio below this (and p is off target). Stepping
  /// before the relaxation is complete (1e-2) ratchets a large packing to
  /// ever higher Phi (N = 8000: 640 k steps without converging).
  double fire_rescale_unbalanced = 1e-3;
  /// Fire, polyhedral scenes: when the packing meets every static criterion but E_k/E_el for
  /// this many consecutive checks, FIRE is switched off and the hold goes on
  /// with the drag polish_drag (per tau) at the engine's step (0 = never). Why:
  /// in polyhedral packings a contact point can flicker, born with finite
  /// overlap at a corner of a face-on-face or edge-on-face contact
  /// (docs/polyhedral-contact-continuity.md); the energy it injects restarts
  /// FIRE over and over, which freezes every particle, while a drag dissipates
  /// it (measured: N = 200 dodecahedra at 1e-4, one E-E point flickering every
  /// ~11 steps, stopped after ~2500 steps at drag 1/tau). Not for spheres:
  /// a sphere packing one contact short of rigidity (p/E* 1e-7) then creeps
  /// under the drag instead of FIRE taking it on to a rigid network.
  int fire_polish_checks = 5;
  double polish_drag = 1.0;
  /// Fire: largest volumetric strain |dV/V| of one volume step.
  double fire_max_volume_step = 3e-3;
  /// Fire: an expansion (p above the target, e.g. after a preload) removes at
  /// most this fraction of the mean contact overlap affinely, so that the
  /// packing unloads elastically instead of opening its contacts at once.
  double fire_max_expansion_overlap = 0.2;
  /// Fire: in a jammed packing (p at least half the target) the modulus that
  /// sizes a volume step, du = (p - p*) / K, is at least this fraction of the
  /// affine bulk modulus K_aff of the contacts. K is
  /// the secant of p(ln V) through the last two relaxed states; when the
  /// pressure between them fell by rearrangement rather than by the volume
  /// change, that secant is far too small and the step far too large
  /// (measured, N = 200 dodecahedra compressed to 1e-4 without preload: one
  /// step of the full fire_max_volume_step took p from 0.63 to 15 times the
  /// target). The relaxed bulk
  /// modulus of a packing is close to the affine one (bulk, unlike shear,
  /// stays finite at jamming), so this bounds an overshoot past the target by
  /// (1/fraction - 1) times the deficit, and a true K below it only slows the
  /// approach (geometrically, by 1 - K / (fraction K_aff) per step).
  double fire_min_modulus_fraction = 0.5;
  /// Fire: the floor above applies from p >= fire_floor_from * target. Below
  /// half the target (the default) a volume step is taken before the
  /// relaxation has ended and is not floored, so that an unjammed packing is
  /// compressed by the largest step, which jams spheres fast (with the floor
  /// everywhere, 0, N = 1000 spheres took 1.6-3.3 times the steps). 0 floors
  /// every step: the packing is then compacted quasi-statically near the
  /// target instead of by overshoots (N = 200 dodecahedra, straight to 1e-4:
  /// static at Phi 0.6827, Z_c 11.70, in 614 500 steps, where the preload and
  /// decompression of the default gave Phi 0.6709, Z_c 11.62 in 215 000 with
  /// that build, Phi 0.6775, Z_c 11.57 in 403 000 with the build of session 17;
  /// docs/relaxation.md). Where the run knows the packing is jammed (the
  /// decompression after the preload, or a hold from a given scene once it has
  /// borne the target) every step is floored whatever this says: a dip below
  /// it is a rearrangement at fixed volume, and its unfloored step overshot
  /// the target 5-15 times.
  double fire_floor_from = 0.5;
  /// Start from this scene instead of a random gas (simulate isotropic
  /// --from): the compaction phases are skipped and the run begins with the
  /// hold at the preload (if any) or the target, from the scene's state,
  /// time and step count. Its shape and rounding must be those of `shape`
  /// and `rounding`, and its particle count `n_particles` (validate()
  /// checks). Used to resume an interrupted run and to relax a packing
  /// further with tighter criteria.
  std::optional<Scene> initial;
  /// Exact checkpoints (calibrate's packings). Every checkpoint_interval tau
  /// of the run, at a check, the running state (the scene and the protocol's
  /// own: phase, counters, FIRE's step and mixing) is written atomically to
  /// checkpoint_path, the state CSV so far to checkpoint_path + ".csv", and
  /// the running engine is rebuilt from that very text. A run resumed from
  /// the file (`resume`) then steps through the same states bit for bit as
  /// one never stopped (the triaxial checkpoints do the same; without the
  /// rebuild a resumed engine sums its forces in another order and the
  /// chaotic dynamics amplify the round-off). 0 = no checkpoints.
  double checkpoint_interval = 0;
  std::string checkpoint_path;
  /// Go on from a checkpoint written by a run of these same options (seed,
  /// N, shape, pressures: validate() checks), from where it was written.
  /// Excludes `initial`. The run's cadences, step limit and summary count
  /// from the original start.
  std::optional<Snapshot> resume;
  /// Steps of this run (a resumed scene's earlier steps do not count).
  std::int64_t max_steps = 10000000;
  std::string out_dir;           ///< snapshot.txt and state.csv go here ("" = write nothing)
  /// Called with the running engine after every state row (every
  /// state_interval tau, after the progress callback): a hook that leaves the
  /// protocol alone, for frames of the compaction (simulate isotropic --vtk).
  std::function<void(const Engine&, const StateRow&)> on_state;
  /// Polled at every check (check_interval tau): true ends the run there, with
  /// status NotConverged and the state of that check written as the snapshot
  /// (simulate isotropic sets it from SIGINT/SIGTERM: nothing is lost).
  std::function<bool()> stop;

  static EngineOptions default_engine();
  static ServoOptions default_servo();
  void validate() const;         ///< throws ConfigError
};

/// One row of the state CSV (and of the progress callback).
struct StateRow {
  double time = 0;               ///< tau
  std::int64_t steps = 0;
  int phase = 0;                 ///< 1 fast, 2 slow, 3 hold (at the preload if any), 4 hold after the preload
  double phi = 0, p_over_estar = 0, z = 0;
  double kinetic_energy = 0;     ///< E_kin / (k_n d^2)
  double ke_ratio = 0;           ///< E_kin / E_elastic
  double unbalanced = 0;          ///< Engine::unbalanced_ratio (polyhedra: forces and torques)
  double unbalanced_force = 0;    ///< forces only: the trigger of FIRE's volume steps
  int n_contacts = 0;
  /// The static criteria (IsotropicOptions, "Static means") that the last check of
  /// this hold failed, as bits kWait*; -1 when the hold has had no check yet (the
  /// compaction phases, the start of a hold or of a resumed call). Never 0 in a row:
  /// the check that finds every criterion met ends the hold. Not written to the CSV;
  /// the progress line shows it, so that a long hold says what it waits for.
  int waiting = -1;
};

inline constexpr int kWaitKineticEnergy = 1;  ///< E_kin/E_el (largest since the check before) >= ke_tol
inline constexpr int kWaitUnbalanced = 2;     ///< unbalanced ratio >= unbalanced_tol
inline constexpr int kWaitPressure = 4;       ///< p off the held pressure by pressure_tol or more
inline constexpr int kWaitContacts = 8;       ///< contact count changed within the last stable_checks checks
/// "E_k/E_el unbalanced p contacts" for the bits set ("" for 0 or -1).
std::string waiting_names(int waiting);

enum class RunStatus { Converged, NotConverged, Failed };
const char* to_string(RunStatus s);

const char* to_string(IsotropicOptions::Relax r);
/// "servo" or "fire"; throws ConfigError otherwise.
IsotropicOptions::Relax parse_relax(const std::string& name);

/// The preload an isotropic packing of this kind needs to end static
/// (IsotropicOptions::preload_pressure): polyhedra below p/E* = 1e-3 are
/// compressed to min(10 p, 1e-2) first and decompressed, because compressed
/// from below they creep at 1e-4, or overshoot the target and stall there
/// (docs/relaxation.md, "Polyhedra"); spheres and p >= 1e-3: none (0).
/// `calibrate` and `simulate isotropic --preload auto` both use it.
double default_preload_pressure(bool polyhedral, double pressure);

/// The FIRE hold's volume step du = d ln V > 0 expands (docs/relaxation.md,
/// "Holding the pressure"): du = (p - target) / K, clamped to
/// +-fire_max_volume_step. K is `secant` (-dp/d ln V through the last two
/// relaxed states; NaN or <= 0 when there is none) or, without one, the affine
/// bulk modulus of the contacts k_aff = (1 / 9V) sum_c k_n (l_c . n_c)^2 / E*;
/// for p >= fire_floor_from * target, or at any p when `jammed` (the run knows the
/// packing bears load: a decompression, or a given scene that bore the target), it
/// is at least fire_min_modulus_fraction k_aff. An
/// expansion is at most fire_max_expansion_overlap * overlap_scale, where
/// overlap_scale = 3 (mean overlap) / (mean |l_c . n_c|) is the du that would
/// remove the mean overlap affinely (0: no bound). p and target over E*.
double fire_volume_step(const IsotropicOptions& opt, double p, double target, double secant, double k_aff,
                        double overlap_scale, bool jammed = false);

struct IsotropicSummary {
  RunStatus status = RunStatus::NotConverged;
  std::string message;
  Microstructure micro;          ///< of the final state (rattler rule in micro.rattler_min_contacts)
  double p_over_estar = 0;
  double phi = 0;
  std::int64_t steps = 0;
  double time = 0;               ///< tau
  double dt = 0;                 ///< tau
  double wall_seconds = 0;
  double ke_ratio = 0, unbalanced = 0;
  int neighbor_builds = 0;
  std::int64_t hold_steps = 0;   ///< steps of the hold phases (3 and 4)
  std::int64_t preload_steps = 0;  ///< steps until the preload state was static (0 = no preload)
  double preload_zc = 0;         ///< Z_c (non-rattlers) of the static preload state
  double preload_phi = 0;        ///< Phi of the static preload state
  std::int64_t fire_restarts = 0;  ///< FIRE's P <= 0 events in the hold phase
  std::int64_t polish_step = 0;  ///< step at which FIRE gave way to the drag polish (0 = never)
  std::string snapshot_path, state_path;
};

using ProgressFn = std::function<void(const StateRow&)>;

/// Runs the protocol. On a blow-up the last good state (at most one check
/// interval old) is written as the snapshot and the status is Failed.
IsotropicSummary run_isotropic(const IsotropicOptions& opt, const ProgressFn& progress = {});

}  // namespace polyelastic::dem
