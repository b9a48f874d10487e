#pragma once
// Triaxial compression of a sphere packing (paper Sect. 3; DESIGN.md "The DEM
// engine", protocols) with probe instances at which the elastic moduli are
// measured (paper Sects. 4-5; DESIGN.md "Elastic moduli of a packing").
//
// From a static isotropic snapshot at pressure p: friction mu (and alpha_t) is
// switched on, the axial strain rate eps_dot_z (compressive) is imposed on z,
// and sigma_xx = sigma_yy = p are held by a lateral stress servo. eps_dot_z is
// chosen so that the inertial number I = eps_dot_z d sqrt(rho / p) is below a
// bound at every instant (p only grows from its lateral value under axial
// compression, so I is largest at the start).
//
// Lateral servo: a proportional-integral law per lateral axis,
//     L_kk = clamp(e_k / (M T) + I_k, +-rate_max),  I_k' = e_k / (M T T_i),
// e_k = sigma_kk - p (compressive positive; L_kk > 0 expands). The integral
// part supplies the steady lateral (dilatant) strain rate, so that the
// stress error does not grow with eps_dot_z as for the purely proportional
// servo of servo.hpp (whose steady error is rate x M T).
//
// At each probe instance the running state is copied and that copy relaxed
// to a static state at fixed eps_z with the lateral stress still held (hold the
// pressure, not the volume: DESIGN.md notes); the relaxed contact network is
// then analysed (micro::analyze) and its moduli measured by static linear
// response (probe/linear_response.hpp; sticking contacts unless `sliding`),
// or by dynamic strain probes (strain_probe.hpp, `moduli = Probe`). The
// running state goes on unperturbed.
//
// Strains are logarithmic, compressive positive: eps_k = -ln(h_kk / h0_kk)
// against the cell h0 of the isotropic snapshot; eps_x is the mean of the two
// lateral strains and eps_q = eps_z - eps_x. Stresses: q = (sigma_1 -
// sigma_2) / 3 with sigma_1 = sigma_zz, sigma_2 = (sigma_xx + sigma_yy) / 2 as
// in the paper, p = tr(sigma) / 3.
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/protocol.hpp"
#include "polyelastic/dem/servo.hpp"
#include "polyelastic/dem/strain_probe.hpp"
#include "polyelastic/model/trajectory.hpp"
#include "polyelastic/probe/linear_response.hpp"

namespace polyelastic::dem {

/// Relaxation of a copy to a static state.
struct RelaxOptions {
  double drag = 0.05;            ///< viscous drag on peculiar velocities during relaxation, per tau
  double ke_tol = 1e-8;          ///< E_kin / E_elastic below this
  double unbalanced_tol = 1e-3;  ///< mean |F_i| / mean |f_c| below this
  double stress_tol = 1e-2;      ///< |sigma_kk / p - 1| below this on the servo-held axes
  double check_interval = 20.0;  ///< tau between checks
  int stable_checks = 3;         ///< consecutive checks with the same contact number
  double max_time = 5000.0;      ///< tau: give up (the state is used, the row says so on stderr)
  void validate() const;         ///< throws ConfigError
};

/// Lateral PI stress servo (see the file comment). Rates per code time unit.
class LateralServo {
 public:
  /// modulus M in E*, times T, T_i and rate bound in code time units.
  LateralServo(double p_target, double modulus, double time, double integral_time, double max_rate);
  /// Velocity gradient for the measured stress (in E*) after a control interval dt.
  Eigen::Matrix3d update(const Eigen::Matrix3d& stress, double axial_rate, double dt);
  double integral(int k) const { return integral_[k]; }
  void set_integral(int k, double v) { integral_[k] = v; }
  double target() const { return p_; }

 private:
  double p_, gain_, ti_, max_rate_;
  double integral_[2] = {0, 0};
};

/// How the moduli of an instance are measured.
enum class ModuliMethod {
  Linear,  ///< static linear response of the frozen network (probe/linear_response.hpp)
  Probe    ///< dynamic strain probes (strain_probe.hpp; the paper's method)
};

struct TriaxialOptions {
  std::string from;              ///< isotropic snapshot (read when `scene` is not given)
  std::string out_dir;           ///< trajectory.csv, snapshot.txt ("" = write nothing)
  double mu = 0.3;               ///< Coulomb friction of the shear phase
  double alpha_t = -1;           ///< k_t / k_n; < 0: from the snapshot metadata (else 0.8)
  double pressure = -1;          ///< lateral p / E*; < 0: the snapshot's target (else its measured p)
  int instances = 16;            ///< probe instances, the first at eps_q = 0
  double max_strain = 0.3;       ///< eps_q of the last instance
  double inertial_number = 1e-3; ///< bound on I = eps_dot_z d sqrt(rho / p)
  double rate_fraction = 0.9;    ///< eps_dot_z = rate_fraction x bound x sqrt(p / rho) / d
  double servo_modulus = 0.1;    ///< M, in E*
  double servo_time = 20.0;      ///< T, in tau
  double servo_integral_time = 200.0;  ///< T_i, in tau
  double loading_drag = 0.0;     ///< drag during loading, per tau (0: contact damping only)
  RelaxOptions relax;
  probe::LinearResponseOptions linear;
  bool sliding = false;          ///< contacts at the Coulomb limit lose k_t in the linear response
  ModuliMethod moduli = ModuliMethod::Linear;
  StrainProbeOptions probe;      ///< for ModuliMethod::Probe
  std::string shape = "sphere";  ///< informative: the shape (and r_s) come from the snapshot
  EngineOptions engine;          ///< restitution, density, dt, threads (kn, alpha_t, mu set from above)
  /// Progress: called with each finished row and a line of text, and with
  /// row = nullptr and a status line (strain, q/p, ETA) during loading.
  std::function<void(const TrajectoryRow*, const std::string&)> progress;
  /// Loading status for displays: eps_q now and the 0-based index of the next
  /// instance, at the times of the status lines. The callbacks may throw to
  /// abandon the run: what is on disk is then what a kill would leave (the last
  /// checkpoint and the rows measured), and the same options resume it.
  std::function<void(double eps_q, int next_instance)> loading_status;
  double progress_interval = 2.0;  ///< seconds of wall time between loading status lines
  /// Stop (resumably) once this call has measured this many instances; -1: run to the end.
  int stop_after = -1;
  /// Asked every 10 steps of the loading and at every check of an instance's
  /// relaxation (e.g. a flag set by a signal handler). When it returns true
  /// the run stops where it is, with status NotConverged and a message that
  /// starts with "interrupted": nothing is written beyond the last checkpoint
  /// and the rows measured, exactly what a kill would leave, so the same
  /// options resume it and reach the rows of the run never stopped. The
  /// loading since the last checkpoint is done again (no checkpoint is written
  /// at the stop: a rebuild there would make the resumed run differ from an
  /// uninterrupted one by round-off). Not asked inside a linear-response
  /// solve or a dynamic strain probe.
  std::function<bool()> stop;

  void validate() const;         ///< throws ConfigError
};

/// eps_q of each probe instance: 0, then geometric from max/300 to max/5 over
/// (n-1)/2 instances (small strains and the peak), then linear to max.
std::vector<double> instance_strains(int instances, double max_strain);

struct TriaxialSummary {
  RunStatus status = RunStatus::NotConverged;
  std::string message;
  int instances_done = 0;        ///< rows in the trajectory
  int resumed_from = 0;          ///< rows already present when started (resumed run)
  double eps_rate = 0;           ///< eps_dot_z per tau
  double p_lateral = 0;          ///< in E*
  std::int64_t steps = 0;        ///< loading steps of this call (not the snapshot's count)
  std::int64_t relax_steps = 0;  ///< steps of this call's instance relaxations (on copies)
  double wall_seconds = 0;
  std::vector<TrajectoryRow> rows;  ///< rows measured by this call
  std::string trajectory_path, snapshot_path;
};

/// One static measurement of a relaxed network at a state of the run.
struct InstanceMeasurement {
  TrajectoryRow row;
  probe::LinearResponse response;
  bool relaxed = false;          ///< static criteria met within max_time
  double relax_time = 0;         ///< tau
};

/// Advances `eng` by `steps` steps of triaxial loading: axial rate imposed
/// (compressive, per code time unit), lateral axes driven by `servo`, which
/// is updated every 10 steps. Returns false if the engine failed.
bool load_triaxial(Engine& eng, LateralServo& servo, double axial_rate, std::int64_t steps);

/// Relaxes `eng` in place at fixed eps_z with the lateral stress held at
/// p_lateral (or, if p_lateral <= 0, at fixed cell). Returns true if static;
/// false also when servo_opt.stop asked to stop (the caller tells the two apart).
bool relax_to_static(Engine& eng, double p_lateral, const RelaxOptions& opt,
                     const TriaxialOptions& servo_opt, double* time_tau = nullptr);

/// Runs (or resumes: same out_dir, a snapshot.txt of protocol triaxial there)
/// the triaxial compression. At each instance the running state is written
/// atomically as a checkpoint (out_dir/snapshot.txt) and the running engine is
/// rebuilt from it, exactly as a resumed run rebuilds it from the file; the
/// instance is then measured and its row appended (and flushed) to
/// out_dir/trajectory.csv. A run killed at any point and started again with the
/// same options continues from its last checkpoint (measuring that instance
/// again if its row is missing) and produces the same rows, bit for bit, as an
/// uninterrupted run (single-threaded engine).
TriaxialSummary run_triaxial(const TriaxialOptions& opt);

}  // namespace polyelastic::dem
