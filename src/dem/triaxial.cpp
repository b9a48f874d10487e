#include "polyelastic/dem/triaxial.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/common/folder_lock.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/dem/strain_probe.hpp"
#include "polyelastic/elasticity/voigt.hpp"
#include "polyelastic/micro/microstructure.hpp"

namespace polyelastic::dem {

void RelaxOptions::validate() const {
  if (!(drag >= 0) || !std::isfinite(drag)) throw ConfigError("relaxation drag must be >= 0");
  if (!(ke_tol > 0) || !(unbalanced_tol > 0) || !(stress_tol > 0))
    throw ConfigError("relaxation tolerances must be positive");
  if (!(check_interval > 0) || !(max_time >= check_interval))
    throw ConfigError("relaxation check interval must be positive and below the maximum time");
  if (stable_checks < 1) throw ConfigError("relaxation stable_checks must be >= 1");
}

LateralServo::LateralServo(double p, double modulus, double time, double integral_time,
                           double max_rate)
    : p_(p), gain_(1.0 / (modulus * time)), ti_(integral_time), max_rate_(max_rate) {}

Eigen::Matrix3d LateralServo::update(const Eigen::Matrix3d& s, double axial_rate, double dt) {
  Eigen::Matrix3d L = Eigen::Matrix3d::Zero();
  for (int k = 0; k < 2; ++k) {
    const double e = gain_ * (s(k, k) - p_);
    // Anti-windup: the integral only moves while the output is not saturated.
    const double out = e + integral_[k];
    if (std::abs(out) < max_rate_) integral_[k] += e * dt / ti_;
    L(k, k) = std::clamp(e + integral_[k], -max_rate_, max_rate_);
  }
  L(2, 2) = -axial_rate;
  return L;
}

void TriaxialOptions::validate() const {
  if (!(mu > 0) || !std::isfinite(mu)) throw ConfigError("--friction must be positive");
  if (alpha_t > 1) throw ConfigError("--alpha-t must be in [0, 1]");
  // The same bound as the isotropic compaction's (p <= 1e-2 E*), so that every packing it makes can be sheared.
  if (!(pressure <= 0.01)) throw ConfigError("--pressure must be at most 1e-2 E* (rigid-particle regime)");
  if (instances < 2) throw ConfigError("--instances must be >= 2");
  if (!(max_strain > 0) || max_strain > 1) throw ConfigError("--max-strain must be in (0, 1]");
  if (!(inertial_number > 0) || inertial_number > 0.1)
    throw ConfigError("--inertial-number must be in (0, 0.1] (quasi-static: paper < 1e-3)");
  if (!(rate_fraction > 0) || rate_fraction > 1) throw ConfigError("rate_fraction must be in (0, 1]");
  if (!(servo_modulus > 0) || !(servo_time > 0) || !(servo_integral_time > 0))
    throw ConfigError("servo modulus, time and integral time must be positive");
  if (!(loading_drag >= 0)) throw ConfigError("loading drag must be >= 0");
  if (!(shape.empty() || shape == "sphere")) {
    // The shape comes from the snapshot; a name given here must at least exist.
    try {
      (void)shape_by_name(shape);
    } catch (const InputError& e) {
      throw ConfigError(std::string("--shape: ") + e.what());
    }
  }
  relax.validate();
  if (moduli == ModuliMethod::Probe) probe.validate();
  linear.validate();
}

std::vector<double> instance_strains(int n, double max_strain) {
  std::vector<double> t{0.0};
  const int n_geo = (n - 1) / 2, n_lin = n - 1 - n_geo;
  const double lo = max_strain / 300, mid = max_strain / 5;
  for (int k = 0; k < n_geo; ++k)
    t.push_back(n_geo == 1 ? mid : lo * std::pow(mid / lo, double(k) / (n_geo - 1)));
  const double start = n_geo > 0 ? mid : 0.0;
  for (int k = 1; k <= n_lin; ++k) t.push_back(start + (max_strain - start) * k / n_lin);
  return t;
}

namespace {

std::string num(double v) { return format_exact(v); }

// Compressive-positive logarithmic strains of the cell against h0 (diagonal).
Eigen::Vector3d cell_strain(const PeriodicCell& c, const Eigen::Vector3d& h0) {
  Eigen::Vector3d e;
  for (int k = 0; k < 3; ++k) e[k] = -std::log(c.h()(k, k) / h0[k]);
  return e;
}

struct StressState {
  double p = 0, q = 0;
};
StressState stress_state(const Eigen::Matrix3d& s) {
  // Paper: q = (sigma_1 - sigma_2) / 3, axis 1 = z, sigma_2 the lateral mean.
  return {s.trace() / 3.0, (s(2, 2) - 0.5 * (s(0, 0) + s(1, 1))) / 3.0};
}

// What the stress and the cell were when the loading failed, for the run's
// message. A frictional packing flows at sigma_zz / sigma_lateral of a few (the
// peak q/p of the paper's Fig. 3 is 0.3-0.5, i.e. 2-4); far beyond that the
// packing no longer flows and the imposed strain compresses it elastically,
// as a rigid column across the periodic cell along z would, which a small
// cell allows (N = 75 dodecahedra, L_z = 3.6 d: sigma_zz / sigma_lateral 66
// when the cores met, q/p having jumped from 0.30 to 0.73 at eps_q 0.08).
// The run is deterministic, so a resume fails the same way.
std::string loading_failure_context(const Eigen::Matrix3d& sigma, double p_lateral, const PeriodicCell& cell) {
  const StressState ss = stress_state(sigma);
  const double lat = 0.5 * (sigma(0, 0) + sigma(1, 1));
  const double ratio = lat > 0 ? sigma(2, 2) / lat : INFINITY;
  char b[512];
  std::snprintf(b, sizeof b,
                "at that point p/E* = %.3g (lateral target %.3g), q/p = %.3f, sigma_zz/sigma_lateral = %.3g, "
                "cell %.3g x %.3g x %.3g d",
                ss.p, p_lateral, ss.p > 0 ? ss.q / ss.p : 0.0, ratio, cell.h()(0, 0), cell.h()(1, 1),
                cell.h()(2, 2));
  std::string m = b;
  if (ratio > 10)
    m += ": far above the stress ratio of frictional flow, so the packing no longer flows but is compressed "
         "elastically, as by a rigid column of particles across the periodic cell along z; a larger cell (more "
         "particles) avoids it";
  return m + ". The run is deterministic: resuming it repeats the same loading";
}

}  // namespace

bool load_triaxial(Engine& eng, LateralServo& servo, double axial_rate, std::int64_t steps) {
  const std::int64_t chunk = 10;
  for (std::int64_t s = 0; s < steps; s += chunk) {
    const std::int64_t n = std::min(chunk, steps - s);
    eng.set_velocity_gradient(servo.update(eng.stress() / eng.estar(), axial_rate, n * eng.dt()));
    eng.run(n);
    if (eng.failed()) return false;
  }
  return true;
}

bool relax_to_static(Engine& eng, double p_lateral, const RelaxOptions& opt,
                     const TriaxialOptions& so, double* time_tau) {
  const double tau = eng.time_unit(), dt = eng.dt();
  const std::int64_t chunk = 10;
  const std::int64_t per_check =
      std::max<std::int64_t>(chunk, std::llround(opt.check_interval * tau / dt) / chunk * chunk);
  const std::int64_t max_steps = std::llround(opt.max_time * tau / dt);
  LateralServo servo(p_lateral, so.servo_modulus, so.servo_time * tau, so.servo_integral_time * tau,
                     1e-4 / tau);
  const bool held = p_lateral > 0;
  if (!held) eng.set_velocity_gradient(Eigen::Matrix3d::Zero());
  int stable = 0, last_nc = -1;
  bool ok = false;
  std::int64_t s = 0;
  for (; s < max_steps && !ok;) {
    if (held) eng.set_velocity_gradient(servo.update(eng.stress() / eng.estar(), 0.0, chunk * dt));
    eng.run(chunk);
    s += chunk;
    if (eng.failed()) throw NumericalError("relaxation failed: " + eng.failure());
    if (s % per_check != 0) continue;
    if (so.stop && so.stop()) break;
    const int nc = eng.n_contacts();
    stable = nc == last_nc ? stable + 1 : 0;
    last_nc = nc;
    const double el = eng.elastic_energy();
    bool st = el > 0 && eng.kinetic_energy() / el < opt.ke_tol &&
              eng.unbalanced_ratio() < opt.unbalanced_tol && stable >= opt.stable_checks;
    if (held) {
      const Eigen::Matrix3d sig = eng.stress() / eng.estar();
      st = st && std::abs(sig(0, 0) / p_lateral - 1) < opt.stress_tol &&
           std::abs(sig(1, 1) / p_lateral - 1) < opt.stress_tol;
    }
    ok = st;
  }
  eng.set_velocity_gradient(Eigen::Matrix3d::Zero());
  if (time_tau) *time_tau = s * dt / tau;
  return ok;
}

TriaxialSummary run_triaxial(const TriaxialOptions& opt) {
  opt.validate();
  const auto t0 = std::chrono::steady_clock::now();
  auto wall = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  TriaxialSummary sum;
  const bool write = !opt.out_dir.empty();
  const std::string traj_path = write ? opt.out_dir + "/trajectory.csv" : "";
  const std::string snap_path = write ? opt.out_dir + "/snapshot.txt" : "";
  sum.trajectory_path = traj_path;
  sum.snapshot_path = snap_path;
  std::optional<FolderLock> lock;  // one process per output folder
  if (write) {
    std::filesystem::create_directories(opt.out_dir);
    lock.emplace(folder_lock_path(opt.out_dir), "triaxial run");
  }

  // Start or resume.
  Snapshot snap;
  int next = 0, at_instance = -1;
  bool resumed = false;
  if (write && std::filesystem::exists(snap_path)) {
    snap = read_snapshot(snap_path);
    auto it = snap.metadata.find("protocol");
    if (it == snap.metadata.end() || it->second != "triaxial")
      throw ConfigError(snap_path + " exists but is not a triaxial snapshot: use an empty --out");
    const int done = static_cast<int>(metadata_number(snap.metadata, "instances_done", -1));
    at_instance = static_cast<int>(metadata_number(snap.metadata, "at_instance", -1));
    if (std::abs(metadata_number(snap.metadata, "mu", -1) - opt.mu) > 1e-12 ||
        static_cast<int>(metadata_number(snap.metadata, "instances", -1)) != opt.instances ||
        std::abs(metadata_number(snap.metadata, "max_strain", -1) - opt.max_strain) > 1e-12)
      throw ConfigError(snap_path +
                        ": the run there has other --friction/--instances/--max-strain; resume "
                        "it with the same options or use another --out");
    int rows = 0;
    if (std::filesystem::exists(traj_path)) rows = static_cast<int>(read_trajectory(traj_path).rows.size());
    if (rows < done)
      throw InputError(traj_path, 0,
                       "has " + std::to_string(rows) + " rows but the snapshot says " +
                           std::to_string(done) + " instances were finished");
    if (at_instance >= 0) {
      // Checkpoint of instance a (the state its measurement starts from):
      // rows a (killed while measuring: measure it again, from the same state)
      // or a + 1 (measured: go on loading to the next instance).
      if (rows != at_instance && rows != at_instance + 1)
        throw InputError(traj_path, 0,
                         "has " + std::to_string(rows) + " rows but the snapshot is the state of instance " +
                             std::to_string(at_instance + 1) + ": the files are not of the same run");
    }
    // Older snapshots (no at_instance: written after the measurement): a row
    // appended just before a kill, whose snapshot was not written, is kept and
    // the run goes on from the older state to the next instance.
    next = rows;
    resumed = true;
  } else {
    if (write && std::filesystem::exists(traj_path))
      throw ConfigError(traj_path + " exists without a triaxial snapshot beside it: use an empty --out");
    if (opt.from.empty()) throw ConfigError("--from: an isotropic snapshot is required");
    snap = read_snapshot(opt.from);
  }
  sum.resumed_from = next;
  const auto& md = snap.metadata;

  EngineOptions eo = opt.engine;
  eo.kn = metadata_number(md, "kn", eo.kn);
  eo.alpha_t = opt.alpha_t >= 0 ? opt.alpha_t : metadata_number(md, "alpha_t", eo.alpha_t);
  eo.mu = opt.mu;
  eo.restitution = metadata_number(md, "restitution", eo.restitution);
  eo.tangential_damping = metadata_number(md, "tangential_damping", eo.tangential_damping);
  eo.density = metadata_number(md, "density", eo.density);
  eo.drag = opt.loading_drag;
  eo.dt_fraction = metadata_number(md, "dt_tau", eo.dt_fraction);
  // Rebuilt at every checkpoint (see checkpoint below).
  std::optional<Engine> eng;
  eng.emplace(snap.scene, eo);
  // The scene's step count goes on from the snapshot (it includes the compaction
  // that made the packing); the summary reports this call's steps.
  const std::int64_t steps_at_start = eng->steps();
  const double tau = eng->time_unit(), estar = eng->estar();
  const double d = eo.kn / estar;  // mean diameter

  Eigen::Vector3d h0;
  double p_lat;
  if (resumed) {
    h0 = {metadata_number(md, "h0_xx", 0), metadata_number(md, "h0_yy", 0), metadata_number(md, "h0_zz", 0)};
    p_lat = metadata_number(md, "p_lateral", 0);
  } else {
    const Eigen::Matrix3d h = snap.scene.cell.h();
    if (!(h - Eigen::Matrix3d(h.diagonal().asDiagonal())).isZero(1e-12 * h.norm()))
      throw InputError(opt.from, 0, "the cell is not rectangular: triaxial compression needs an axis-aligned cell");
    h0 = h.diagonal();
    p_lat = opt.pressure > 0 ? opt.pressure
                             : metadata_number(md, "p_over_estar_target", eng->pressure() / estar);
  }
  if (!(p_lat > 0)) throw ConfigError("lateral pressure must be positive");
  // I = eps_dot d sqrt(rho / p) <= bound at p >= p_lateral (code units: rate per code time).
  const double rate = opt.rate_fraction * opt.inertial_number * std::sqrt(p_lat * estar / eo.density) / d;
  sum.eps_rate = rate * tau;
  sum.p_lateral = p_lat;
  LateralServo servo(p_lat, opt.servo_modulus, opt.servo_time * tau, opt.servo_integral_time * tau,
                     20 * rate);
  if (resumed) {
    servo.set_integral(0, metadata_number(md, "servo_integral_x", 0));
    servo.set_integral(1, metadata_number(md, "servo_integral_y", 0));
  }

  const std::vector<double> targets = instance_strains(opt.instances, opt.max_strain);
  std::map<std::string, std::string> tmeta = {
      {"shape", snap.scene.polyhedral() ? snap.scene.shape : std::string("sphere")},
      {"alpha_t", num(eo.alpha_t)},
      {"k_n", num(eo.kn)},
      {"d_definition", snap.scene.polyhedral() ? "equal-volume sphere diameter"
                                               : "mean sphere diameter"},
      {"p_over_estar", num(p_lat)},
      {"seed", md.count("seed") ? md.at("seed") : "unknown"},
      {"mu", num(opt.mu)},
      {"version", "polyelastic 0.1.0"},
      {"protocol", "triaxial: imposed eps_dot_z, sigma_xx = sigma_yy = p (PI servo); probes relaxed at fixed eps_z, lateral p held"},
      {"eps_rate_per_tau", num(rate * tau)},
      {"inertial_number_bound", num(opt.inertial_number)},
      {"moduli", opt.moduli == ModuliMethod::Probe
                     ? "dynamic strain probes (paper Sect. 4), increment " + num(opt.probe.strain) +
                           ", relaxation " + num(opt.probe.relax_time) + " tau per probe"
                     : std::string("static linear response, ") +
                           (opt.sliding ? "sliding contacts without k_t" : "all contacts sticking") +
                           ", prestress neglected"},
      {"z_zc_rattlers", "non-rattlers (fewer than 2 force-bearing contacts, iterated)"},
      {"strain", "logarithmic, compressive positive; eps_q = eps_z - (eps_x + eps_y)/2"},
      {"source", opt.from.empty() ? "resumed" : opt.from}};

  // Checkpoint at instance k, before its measurement: the snapshot of the
  // running state is written, and the running engine is rebuilt from that very
  // text, as a resumed run rebuilds it from the file. An uninterrupted run and
  // one killed and resumed any number of times then step through the same
  // states bit for bit (without the rebuild the resumed engine would build its
  // neighbour list at another step, sum forces in another order, and the
  // chaotic dynamics would amplify the round-off; see the resume test).
  auto checkpoint = [&](int k) {
    Snapshot s;
    s.scene = eng->scene();
    s.metadata = {{"protocol", "triaxial"},
                  {"instances_done", std::to_string(k)},
                  {"at_instance", std::to_string(k)},
                  {"instances", std::to_string(opt.instances)},
                  {"max_strain", num(opt.max_strain)},
                  {"mu", num(opt.mu)},
                  {"kn", num(eo.kn)},
                  {"alpha_t", num(eo.alpha_t)},
                  {"restitution", num(eo.restitution)},
                  {"tangential_damping", num(eo.tangential_damping)},
                  {"density", num(eo.density)},
                  {"dt_tau", num(eo.dt_fraction)},
                  {"p_lateral", num(p_lat)},
                  {"p_over_estar_target", num(p_lat)},
                  {"h0_xx", num(h0[0])},
                  {"h0_yy", num(h0[1])},
                  {"h0_zz", num(h0[2])},
                  {"servo_integral_x", num(servo.integral(0))},
                  {"servo_integral_y", num(servo.integral(1))},
                  {"eps_rate_per_tau", num(rate * tau)},
                  {"seed", md.count("seed") ? md.at("seed") : "unknown"},
                  {"source", opt.from.empty() ? (md.count("source") ? md.at("source") : "") : opt.from}};
    const std::string text = format_snapshot(s);
    if (write) write_file_atomic(snap_path, text);
    const Snapshot back = parse_snapshot(text, snap_path.empty() ? "checkpoint" : snap_path);
    eng.emplace(back.scene, eo);
    servo.set_integral(0, metadata_number(back.metadata, "servo_integral_x", 0));
    servo.set_integral(1, metadata_number(back.metadata, "servo_integral_y", 0));
  };

  // Measures instance k and appends its row; false (nothing written) when
  // opt.stop asked to stop during the relaxation.
  const auto stop_asked = [&] { return opt.stop && opt.stop(); };
  auto measure = [&](int k) {
    EngineOptions ro = eo;
    ro.drag = opt.relax.drag;
    Engine copy(eng->scene(), ro);
    double trelax = 0;
    const bool ok = relax_to_static(copy, p_lat, opt.relax, opt, &trelax);
    sum.relax_steps += copy.steps() - eng->steps();
    if (!ok && stop_asked()) return false;
    const ContactNetwork net = copy.contact_network();
    const Microstructure m = analyze(net);
    std::string method = "static";
    TIModuli ti;
    double xi = NAN;
    // Diagnostics of the progress line (linear response only).
    probe::Nonaffinity na;
    na.xi = na.xi_literal = na.mean = na.max_deviation = na.top_percent_share = NAN;
    std::string solver = "probe";
    int iterations = 0;
    if (opt.moduli == ModuliMethod::Probe) {
      // The paper's method (Sect. 4) on the relaxed copy; xi (Eq. 30) needs the
      // non-affine field of the linear response and is left empty.
      ti = strain_probe_moduli(copy.scene(), ro, opt.probe).ti;
      method = "probe";
    } else {
      probe::LinearResponseOptions lin = opt.linear;
      if (lin.rattler_min_contacts < 0) lin.rattler_min_contacts = m.rattler_min_contacts;
      lin.sliding_drops_tangential = opt.sliding;
      lin.keep_all_fields = false;
      // A frictional network may hold a floppy cluster (e.g. particles with two
      // or three contacts arranged as a mechanism) that the rule "fewer than 2
      // contacts" leaves in; the factorisation then reports a zero pivot.
      // Retry with the stricter rules 3 and 4 (= d + 1), and say so in the
      // method column; the microstructure columns keep the rule of micro::analyze.
      probe::LinearResponse r;
      for (;;) {
        try {
          r = probe::linear_response(net, lin);
          break;
        } catch (const NumericalError& err) {
          if (lin.rattler_min_contacts >= 4) throw;
          ++lin.rattler_min_contacts;
          method = "static(rattlers<" + std::to_string(lin.rattler_min_contacts) + ")";
          if (opt.progress)
            opt.progress(nullptr, std::string("instance ") + std::to_string(k + 1) + ": " + err.what() +
                                      "; retrying with rattlers = fewer than " +
                                      std::to_string(lin.rattler_min_contacts) + " contacts\n");
        }
      }
      ti = ti_entries(Voigt6(r.voigt / estar));
      xi = r.nonaffinity.xi;
      na = r.nonaffinity;
      solver = r.summary.solver;
      iterations = r.summary.iterations;
    }
    const Eigen::Vector3d e = cell_strain(copy.cell(), h0);
    const StressState ss = stress_state(copy.stress() / estar);
    TrajectoryRow row;
    row.eps_z = e[2];
    row.eps_q = e[2] - 0.5 * (e[0] + e[1]);
    row.p_over_estar = ss.p;
    row.q_over_p = ss.q / ss.p;
    row.phi = m.phi;
    row.z = m.z_nonrattler;
    row.zc = m.zc_nonrattler;
    row.zc_all = m.zc;
    row.n_simple = m.n_simple;
    row.n_double = m.n_double;
    row.n_triple = m.n_triple;
    row.n_particles = m.n_particles;
    row.n_rattlers = m.n_rattlers;
    row.ac = m.ac;
    row.af = m.af;
    row.C11 = ti.C11; row.C22 = ti.C22; row.C12 = ti.C12;
    row.C23 = ti.C23; row.C44 = ti.C44; row.C55 = ti.C55;
    row.K = ti.K();
    row.sym_residual = ti.sym_residual();
    row.xi = xi;
    // Of the loading at this instance (k = 0: the rate about to be imposed).
    row.inertial_number = rate * d * std::sqrt(eo.density / (eng->pressure()));
    row.method = method;
    if (write) append_trajectory_row(traj_path, tmeta, row);
    sum.rows.push_back(row);
    char line[600];
    std::snprintf(line, sizeof line,
                  "instance %d/%d  eps_q %.4g  q/p %.4f  phi %.4f  Zc %.3f  ac %.4f  K %.4g  "
                  "C11 %.4g  xi %.3g (literal %.3g, <de> %.3g, max dev %.3g, top 1%% share %.2f)  "
                  "solver %s %d it  I %.2e  relax %.0f tau%s",
                  k + 1, opt.instances, row.eps_q, row.q_over_p, row.phi, row.zc, row.ac, row.K,
                  row.C11, na.xi, na.xi_literal, na.mean, na.max_deviation, na.top_percent_share,
                  solver.c_str(), iterations, row.inertial_number, trelax,
                  ok ? "" : " (NOT static: max time)");
    if (opt.progress) opt.progress(&row, line);
    return true;
  };

  const std::int64_t chunk = 10;
  double last_status = 0;
  const double eps_start = [&] {
    const Eigen::Vector3d e = cell_strain(eng->cell(), h0);
    return e[2] - 0.5 * (e[0] + e[1]);
  }();
  int measured = 0;
  bool interrupted = false;
  // Instance whose state the checkpoint on disk holds (snapshots older than
  // at_instance hold the state after the last measured one).
  int last_checkpoint = !resumed ? -1 : at_instance >= 0 ? at_instance : next - 1;
  // Resumed from the checkpoint of an instance whose row is missing (killed
  // while measuring): measure it from the checkpointed state.
  if (resumed && at_instance >= 0 && next == at_instance && next < opt.instances &&
      opt.stop_after != 0) {
    if (measure(next)) {
      ++next;
      ++measured;
    } else {
      interrupted = true;
    }
  }
  while (!interrupted && next < opt.instances && (opt.stop_after < 0 || measured < opt.stop_after)) {
    const Eigen::Vector3d e = cell_strain(eng->cell(), h0);
    const double eq = e[2] - 0.5 * (e[0] + e[1]);
    if (eq >= targets[next] - 1e-15) {
      checkpoint(next);
      last_checkpoint = next;
      if (!measure(next)) {
        interrupted = true;
        break;
      }
      ++next;
      ++measured;
      continue;
    }
    if (stop_asked()) {
      interrupted = true;
      break;
    }
    if (!load_triaxial(*eng, servo, rate, chunk)) {
      sum.status = RunStatus::Failed;
      sum.message = eng->failure() + "; " + loading_failure_context(eng->stress() / estar, p_lat, eng->cell());
      break;
    }
    if ((opt.progress || opt.loading_status) && wall() - last_status > opt.progress_interval) {
      last_status = wall();
      if (opt.loading_status) opt.loading_status(eq, next);
      if (!opt.progress) continue;
      const StressState ss = stress_state(eng->stress() / estar);
      const double frac = (eq - eps_start) / std::max(1e-12, opt.max_strain - eps_start);
      const double eta = frac > 1e-6 ? wall() * (1 - frac) / frac : NAN;
      char line[300];
      std::snprintf(line, sizeof line,
                    "eps_q %.5f  eps_z %.5f  q/p %.4f  p/E* %.4e  sxx/p-1 %+.1e  syy/p-1 %+.1e  "
                    "next instance %d  ETA %.0f s",
                    eq, e[2], ss.q / ss.p, ss.p, eng->stress()(0, 0) / estar / p_lat - 1,
                    eng->stress()(1, 1) / estar / p_lat - 1, next + 1, eta);
      opt.progress(nullptr, line);
    }
  }
  sum.instances_done = next;
  sum.steps = eng->steps() - steps_at_start;
  if (interrupted) {
    sum.status = RunStatus::NotConverged;
    const Eigen::Vector3d e = cell_strain(eng->cell(), h0);
    char msg[300];
    std::snprintf(msg, sizeof msg, "interrupted at eps_q %.5g with %d of %d instances measured",
                  e[2] - 0.5 * (e[0] + e[1]), next, opt.instances);
    sum.message = msg;
    // Instance 1's checkpoint is written before any loading, so a run with an
    // output folder always has one to resume from.
    if (write && last_checkpoint >= 0) {
      std::snprintf(msg, sizeof msg, "; the same command resumes from the checkpoint of instance %d (eps_q %.5g)",
                    last_checkpoint + 1, targets[last_checkpoint]);
      sum.message += msg;
    }
  } else if (sum.status != RunStatus::Failed) {
    sum.status = next >= opt.instances ? RunStatus::Converged : RunStatus::NotConverged;
    sum.message = next >= opt.instances ? "all instances measured" : "stopped early";
  }
  sum.wall_seconds = wall();
  return sum;
}

}  // namespace polyelastic::dem
