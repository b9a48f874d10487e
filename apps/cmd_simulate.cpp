// `polyelastic simulate isotropic`: prepare a static isotropic packing with the
// embedded DEM engine (random gas -> frictionless compaction -> servo-held
// relaxation); `polyelastic simulate triaxial`: triaxial compression from
// such a packing with probe instances (moduli, microstructure) appended to a
// trajectory CSV.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "interrupt.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/packing.hpp"
#include "polyelastic/dem/protocol.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/dem/triaxial.hpp"
#include "polyelastic/interop/export_vtk.hpp"

namespace polyelastic::app {

namespace {
// SIGINT/SIGTERM during `simulate isotropic`: the protocol stops at its next
// check and writes the snapshot of that state (interrupt.hpp: a second signal
// 2 s or more later kills).
constexpr char kIsotropicStopMessage[] =
    "\npolyelastic simulate isotropic: stopping at the next check and writing that state; the same command with "
    "--resume goes on from the last checkpoint (signal again, 2 s or more later, to kill now)\n";
// SIGINT/SIGTERM during `simulate triaxial`: the run stops within 10 steps of
// loading or one relaxation check, leaving its last instance checkpoint.
constexpr char kTriaxialStopMessage[] =
    "\npolyelastic simulate triaxial: stopping; the same command resumes from the last instance's checkpoint "
    "(signal again, 2 s or more later, to kill now)\n";
}  // namespace


namespace {

// --preload as a number: true when v is all of a pressure p/E* >= 0.
bool parse_preload(const std::string& v, double* x) {
  try {
    std::size_t used = 0;
    *x = std::stod(v, &used);
    return used == v.size() && *x >= 0;
  } catch (const std::exception&) {
    return false;
  }
}

void add_isotropic(CLI::App& sim) {
  auto* cmd = sim.add_subcommand(
      "isotropic",
      "Random gas -> isotropic compaction -> relaxation at the target pressure held by a servo\n"
      "(with FIRE velocity mixing by default, --relax).\n"
      "Writes DIR/snapshot.txt (docs/formats.md, Snapshot) and DIR/state.csv.\n"
      "Units: d = mean diameter, k_n, rho = 1; E* = k_n/d; tau = sqrt(m/k_n), m = rho pi d^3/6.");
  auto o = std::make_shared<dem::IsotropicOptions>();
  auto shape = std::make_shared<std::string>("sphere");
  auto out = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  auto quiet = std::make_shared<bool>(false);
  auto from = std::make_shared<std::string>();
  cmd->add_option("--from", *from,
                  "Start from this snapshot (an earlier run's DIR/snapshot.txt, e.g. one interrupted or not "
                  "static) instead of a random gas: no compaction, the hold at --preload (if given) or "
                  "--pressure starts from its state. Shape, rounding, N, seed and the material come from the "
                  "snapshot (--alpha-t, --mu, --restitution, --dt may override); --max-steps counts this run's steps");
  auto* shape_opt = cmd->add_option("--shape", *shape,
                  "Particle shape: sphere, a polyhedron of data/shapes (tetrahedron, cube, octahedron, "
                  "dodecahedron, icosahedron) or a vertex file (docs/formats.md, Shape files)")
      ->capture_default_str();
  auto* rounding_opt = cmd->add_option("--rounding", o->rounding,
                  "Polyhedra: rounding radius r_s of the sphero-polyhedron, in units of the equal-volume "
                  "diameter d, in (0, 0.2] (the core is shrunk so that the volume stays that of the shape)")
      ->capture_default_str();
  auto normal = std::make_shared<std::string>("point");
  auto* normal_opt = cmd->add_option("--contact-normal", *normal,
                  "Polyhedra: normal of a contact with several points. point: each point its own (the "
                  "sub-element's; forces conservative between point births and deaths, but tilted faces then hold 4-5 constraints instead of "
                  "3); pair: one overlap-weighted normal for all the points of a pair, so that a face-face "
                  "contact is exactly the 3 constraints of Eq. 12 (the paper's count; forces not conservative). "
                  "With --from: the snapshot's unless given (docs/relaxation.md)")
      ->check(CLI::IsMember({"point", "pair"}))
      ->capture_default_str();
  auto* merge_opt = cmd->add_option("--merge-length", o->merge_length,
                  "Polyhedra: points of one contact closer than this (in d, in [0, 0.2]) share their spring "
                  "(each point's share of the elastic energy delta^2 of its neighbours within LENGTH, weighted by "
                  "(1 - s^2)^2 at distance s x LENGTH; an edge-edge point born beside a vertex on a face fades in over "
                  "LENGTH), so that a point born beside another does not add a whole spring at once. 0: one "
                  "spring per point, the paper's model and the default before 2026-12-24; the points then flicker "
                  "in some dense packings, which never become static. With 0.05 the N = 1000 runs tried and 15 of 16 "
                  "N = 150 dodecahedra were static, with Z_c and Phi unchanged (docs/relaxation.md). "
                  "Forces are then not conservative, by O(overlap / LENGTH). With --from or --resume: the snapshot's "
                  "or checkpoint's unless given (files made before 2026-12-24 hold none: 0)")
      ->capture_default_str();
  auto* particles_opt =
      cmd->add_option("--particles", o->n_particles, "Number of particles N (>= 2; >= ~20 for the periodic cell)")
          ->capture_default_str();
  auto* seed_opt = cmd->add_option("--seed", o->seed, "Random seed of the gas")->capture_default_str();
  cmd->add_option("--pressure", o->pressure, "Target pressure p/E* (> 0; paper 4e-6)")->capture_default_str();
  auto preload = std::make_shared<std::string>("auto");
  cmd->add_option("--preload", *preload,
                  "Compress to this pressure p/E* first, relax to static there, then decompress to --pressure "
                  "(0 = none; in (--pressure, 1e-2]). auto: as calibrate, min(10 --pressure, 1e-2) for polyhedra "
                  "below 1e-3, none for spheres and with --from. Frictionless polyhedra compressed from below to "
                  "1e-4 creep without becoming static, or overshoot the target and stall there; from 1e-3 they "
                  "jam. Spheres: 1e-3 makes packings of 8000 or more static sooner (N = 27 000: only so), "
                  "denser by ~0.002 in Phi (docs/relaxation.md)")
      ->check([](const std::string& v) -> std::string {
        double x = 0;
        return v == "auto" || parse_preload(v, &x) ? "" : "expected auto or a pressure p/E* >= 0, not '" + v + "'";
      })
      ->capture_default_str();
  cmd->add_option("--out", *out, "Output directory (created)")->required();
  auto* mu_opt =
      cmd->add_option("--mu", o->engine.mu, "Friction coefficient during compaction (>= 0)")->capture_default_str();
  auto* alpha_opt =
      cmd->add_option("--alpha-t", o->engine.alpha_t, "Stiffness ratio k_t/k_n in [0, 1]")->capture_default_str();
  auto* restitution_opt =
      cmd->add_option("--restitution", o->engine.restitution, "Normal restitution coefficient in (0, 1]")
          ->capture_default_str();
  auto* dt_opt = cmd->add_option("--dt", o->engine.dt_fraction,
                  "Time step in tau (rejected above the stability limit; polyhedra: default "
                  "min(0.1, 0.9 x limit))")
      ->capture_default_str();
  cmd->add_option("--drag", o->engine.drag, "Weak global drag on velocities, per tau (>= 0)")
      ->capture_default_str();
  cmd->add_option("--skin", o->engine.skin, "Verlet skin, in d")->capture_default_str();
  auto* poly_opt = cmd->add_option("--polydispersity", o->polydispersity,
                  "Radius spread w: radii uniform in [(1-w)/2, (1+w)/2] d, in [0, 0.9]")
      ->capture_default_str();
  auto* phi_gas_opt = cmd->add_option("--phi-gas", o->phi_gas,
                  "Solid fraction of the initial gas, in (0, 0.35] (polyhedra: default 0.2, bounding "
                  "spheres at most 0.35)")->capture_default_str();
  cmd->add_option("--phi-fast", o->phi_fast, "Solid fraction reached by the fast compression")
      ->capture_default_str();
  cmd->add_option("--fast-rate", o->fast_rate, "Fast compression strain rate per axis, per tau")
      ->capture_default_str();
  cmd->add_option("--slow-rate", o->slow_rate,
                  "Slow compression strain rate per axis, per tau (also the servo's rate bound)")
      ->capture_default_str();
  cmd->add_option("--servo-time", o->servo.time, "Servo time T, in tau")->capture_default_str();
  cmd->add_option("--ke-tol", o->ke_tol, "Static criterion: E_kin / E_elastic below this")->capture_default_str();
  cmd->add_option("--unbalanced-tol", o->unbalanced_tol,
                  "Static criterion: mean |F_i| / mean |f_c| below this")->capture_default_str();
  cmd->add_option("--pressure-tol", o->pressure_tol, "Static criterion: |p/p_target - 1| below this")
      ->capture_default_str();
  cmd->add_option("--max-steps", o->max_steps, "Give up after this many steps")->capture_default_str();
  cmd->add_option("--state-interval", o->state_interval,
                  "Time between the rows of DIR/state.csv (and the --vtk frames), in tau")->capture_default_str();
  auto relax = std::make_shared<std::string>(dem::to_string(o->relax));
  cmd->add_option("--relax", *relax,
                  "Hold-phase relaxation: 'fire' (servo holds p, FIRE velocity mixing relaxes the "
                  "particles) or 'servo' (servo at the weak --drag only); bench/RESULTS.md compares them")
      ->capture_default_str();
  cmd->add_option("--fire-max-dt", o->fire.max_dt_factor,
                  "FIRE: largest step as a multiple of --dt (>= 1; capped at the stability limit)")
      ->capture_default_str();
  cmd->add_option("--fire-alpha", o->fire.alpha_start, "FIRE: initial mixing parameter alpha, in (0, 1)")
      ->capture_default_str();
  cmd->add_option("--fire-nmin", o->fire.n_min, "FIRE: steps with P > 0 before dt grows and alpha shrinks")
      ->capture_default_str();
  cmd->add_option("--polish-checks", o->fire_polish_checks,
                  "FIRE, polyhedra: after this many checks that meet every static criterion but E_k/E_el, "
                  "FIRE gives way to a drag (--polish-drag) that dissipates a flickering contact point (0 = never)")
      ->capture_default_str();
  cmd->add_option("--polish-drag", o->polish_drag, "Drag of that polish, per tau (>= 0)")->capture_default_str();
  cmd->add_option("--fire-rescale-unbalanced", o->fire_rescale_unbalanced,
                  "FIRE: step the volume towards the target pressure once the fixed-cell relaxation has "
                  "brought the unbalanced force ratio below this")
      ->capture_default_str();
  cmd->add_option("--fire-floor-from", o->fire_floor_from,
                  "FIRE: from p >= this fraction of the target, a volume step is sized with a modulus of at "
                  "least half the contacts' affine bulk modulus, so that it cannot overshoot the target by "
                  "more than the deficit. 0: every step (a quasi-static compaction near the target instead of "
                  "compressions past it; slower, docs/relaxation.md). In a decompression (after --preload, or --from a "
                  "denser state) every step is floored whatever this says")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--threads", o->engine.threads,
                  "OpenMP threads for the pair loop and neighbour build (sphere scenes below 4000 particles run on one: 2 threads were slower there, bench/RESULTS.md; set OMP_WAIT_POLICY=passive on a shared machine)")->capture_default_str();
  o->checkpoint_interval = 500;
  cmd->add_option("--checkpoint-every", o->checkpoint_interval,
                  "Write DIR/checkpoint.txt every this many tau of the run (0 = never): an interrupted or killed "
                  "run goes on from it with --resume and ends exactly as the run never stopped; removed when "
                  "the run ends")
      ->capture_default_str();
  auto resume = std::make_shared<bool>(false);
  cmd->add_flag("--resume", *resume,
                "Go on from DIR/checkpoint.txt, left by an interrupted run of this same command (same options, "
                "--from included): the result equals that of the run never stopped. Not with --vtk");
  auto vtk = std::make_shared<int>(0);
  cmd->add_option("--vtk", *vtk,
                  "VTK XML files (ParaView): every EVERY state rows (one per --state-interval tau) the running "
                  "compaction as DIR/vtk/compaction-NNNN-*.vtp with DIR/vtk/compaction-{particles,contacts}.pvd, "
                  "and the final packing and its contact-force network as DIR/vtk/isotropic-*.vtp (0 = none)")
      ->capture_default_str();
  cmd->add_flag("--json", *json, "Print one JSON object with the result as the last stdout line");
  cmd->add_flag("--quiet", *quiet, "No progress line on stderr");
  cmd->callback([=]() {
    if (*vtk < 0) throw ConfigError("--vtk: EVERY must be >= 0");
    const std::string checkpoint = *out + "/checkpoint.txt";
    if (*resume) {
      if (*vtk > 0) throw ConfigError("--resume cannot be combined with --vtk");
      if (!std::filesystem::exists(checkpoint))
        throw InputError(checkpoint, 0, "no checkpoint to resume from (the run ended, or never wrote one)");
      o->resume = dem::read_snapshot(checkpoint);
      // The run goes on with the merge length it was begun with unless told otherwise, so that a
      // run begun before merging was the default (none in its checkpoint) resumes by the same command.
      if (merge_opt->count() == 0 && o->resume->scene.polyhedral()) o->merge_length = o->resume->scene.merge_length;
    } else if (std::filesystem::exists(checkpoint)) {
      throw ConfigError(checkpoint + " is the checkpoint of an interrupted run: rerun the same command with "
                        "--resume to go on from it, or delete it (or use another --out) to start afresh");
    }
    o->checkpoint_path = checkpoint;
    if (!from->empty()) {
      for (const CLI::Option* opt : {shape_opt, rounding_opt, particles_opt, seed_opt, poly_opt, phi_gas_opt})
        if (opt->count() > 0)
          throw ConfigError(opt->get_name() + " cannot be combined with --from: it comes from the snapshot");
      dem::Snapshot snap = dem::read_snapshot(*from);
      const auto& md = snap.metadata;
      auto meta = [&](const std::string& k, double fallback) { return dem::metadata_number(md, k, fallback, *from); };
      *shape = snap.scene.polyhedral() ? snap.scene.shape : "sphere";
      o->rounding = snap.scene.polyhedral() ? snap.scene.rounding : o->rounding;
      if (normal_opt->count() == 0) *normal = contact_normal_name(snap.scene.contact_normal);
      if (merge_opt->count() == 0) o->merge_length = snap.scene.merge_length;
      o->n_particles = static_cast<int>(snap.scene.particles.radius.size());
      o->seed = static_cast<std::uint64_t>(meta("seed", static_cast<double>(o->seed)));
      o->polydispersity = meta("polydispersity", 0.0);
      o->engine.kn = meta("kn", o->engine.kn);
      o->engine.density = meta("density", o->engine.density);
      o->engine.tangential_damping = meta("tangential_damping", o->engine.tangential_damping);
      if (alpha_opt->count() == 0) o->engine.alpha_t = meta("alpha_t", o->engine.alpha_t);
      if (mu_opt->count() == 0) o->engine.mu = meta("mu", o->engine.mu);
      if (restitution_opt->count() == 0) o->engine.restitution = meta("restitution", o->engine.restitution);
      // The run's step (below, polyhedra: capped at 0.9 of the stability limit, which it already is).
      if (dt_opt->count() == 0) o->engine.dt_fraction = meta("dt_tau", o->engine.dt_fraction);
      // Resumed, the run goes on from the checkpoint: --from has given the
      // options (shape, N, seed, material) that the checkpoint must match.
      if (!*resume) o->initial = std::move(snap.scene);
    }
    o->shape = *shape;
    o->relax = dem::parse_relax(*relax);
    const bool poly = *shape != "sphere";
    if (!poly && rounding_opt->count() > 0) throw ConfigError("--rounding applies to polyhedral shapes only");
    if (!poly && normal_opt->count() > 0) throw ConfigError("--contact-normal applies to polyhedral shapes only");
    if (!poly && merge_opt->count() > 0) throw ConfigError("--merge-length applies to polyhedral shapes only");
    o->contact_normal = parse_contact_normal(*normal);
    if (*preload == "auto")
      o->preload_pressure = from->empty() ? dem::default_preload_pressure(poly, o->pressure) : 0.0;
    else
      parse_preload(*preload, &o->preload_pressure);  // checked at parse time
    if (poly && phi_gas_opt->count() == 0) o->phi_gas = 0.2;
    if (poly && dt_opt->count() == 0) {
      if (!(o->rounding > 0) || o->rounding > 0.2)
        throw ConfigError("--rounding r_s must be in (0, 0.2] d for polyhedra");
      o->engine.dt_fraction = std::min(o->engine.dt_fraction, 0.9 * dem::polyhedron_dt_limit_tau(*shape, o->rounding, o->engine));
    }
    o->servo.max_rate = o->slow_rate;
    o->validate();  // before creating anything
    std::filesystem::create_directories(*out);
    o->out_dir = *out;
    dem::ProgressFn progress;
    if (!*quiet)
      progress = [](const dem::StateRow& r) {
        // In a hold, what its last check found missing (padded: the line is rewritten in place).
        const std::string w = r.waiting > 0 ? "waiting: " + dem::waiting_names(r.waiting) : "";
        std::fprintf(stderr, "\r[phase %d] t=%.4g tau  steps=%lld  phi=%.5f  p/E*=%.4e  Z=%.3f  Ek/Ee=%.2e  unb=%.2e  %-42s",
                     r.phase, r.time, static_cast<long long>(r.steps), r.phi, r.p_over_estar, r.z,
                     r.ke_ratio, r.unbalanced, w.c_str());
        std::fflush(stderr);
      };
    interop::VtkSeriesOptions vs;
    vs.every = std::max(1, *vtk);
    install_interrupt_handler(kIsotropicStopMessage);
    o->stop = [] { return interrupt_state().stop.load(); };
    const dem::IsotropicSummary s =
        *vtk > 0 ? interop::run_isotropic_with_vtk(*o, vs, progress) : dem::run_isotropic(*o, progress);
    remove_interrupt_handler();
    if (!*quiet) std::fprintf(stderr, "\n");
    const bool stopped = interrupt_state().stop.load() && s.message.find("interrupted") != std::string::npos;
    if (!stopped) {
      // Ended (static, max steps or failed): nothing to resume.
      std::filesystem::remove(checkpoint);
      std::filesystem::remove(checkpoint + ".csv");
    }
    const auto& m = s.micro;
    std::printf("status        %s (%s)\n", dem::to_string(s.status), s.message.c_str());
    if (o->resume)
      std::printf("resumed       from %s at step %lld\n", checkpoint.c_str(),
                  static_cast<long long>(o->resume->scene.steps));
    if (stopped && std::filesystem::exists(checkpoint))
      std::printf("checkpoint    %s: the same command with --resume goes on from it\n", checkpoint.c_str());
    std::printf("phi           %.5f\n", s.phi);
    std::printf("p/E*          %.5e\n", s.p_over_estar);
    std::printf("Z             %.4f (all particles)   Z_nonrattler %.4f   Z_c %.4f\n", m.z,
                m.z_nonrattler, m.zc_nonrattler);
    std::printf("rattlers      %d of %d (fewer than %d force-bearing contacts, iterated)\n",
                m.n_rattlers, m.n_particles, m.rattler_min_contacts);
    std::printf("a_c           %.4f\n", m.ac);
    if (poly) {
      const int np = m.n_simple + m.n_double + m.n_triple;
      std::printf("shape         %s, rounding r_s = %.4g d, contact normal per %s", shape->c_str(), o->rounding,
                  contact_normal_name(o->contact_normal));
      if (o->merge_length > 0) std::printf(", points merged within %.4g d", o->merge_length);
      else std::printf(", one spring per point (no merging)");
      std::printf("\n");
      std::printf("contacts      simple %d  double %d  triple %d  (fractions %.3f / %.3f / %.3f; paper, "
                  "dodecahedra: 0.50 / 0.36 / 0.14); %d points; Z_c (all particles) %.4f\n",
                  m.n_simple, m.n_double, m.n_triple, np ? double(m.n_simple) / np : 0.0,
                  np ? double(m.n_double) / np : 0.0, np ? double(m.n_triple) / np : 0.0, m.n_points, m.zc);
    }
    std::printf("steps         %lld (dt = %.4g tau, t = %.6g tau), %.2f s wall\n",
                static_cast<long long>(s.steps), s.dt, s.time, s.wall_seconds);
    std::printf("relaxation    Ek/Ee %.3e  unbalanced %.3e\n", s.ke_ratio, s.unbalanced);
    std::printf("hold          %s: %lld steps, %lld FIRE restarts\n", dem::to_string(o->relax),
                static_cast<long long>(s.hold_steps), static_cast<long long>(s.fire_restarts));
    if (s.polish_step > 0)
      std::printf("polish        FIRE stopped at step %lld (every static criterion met but E_k/E_el for %d checks: a "
                  "flickering contact point); drag %.3g / tau from there\n",
                  static_cast<long long>(s.polish_step), o->fire_polish_checks, o->polish_drag);
    if (o->preload_pressure > 0) {
      if (s.preload_steps > 0)
        std::printf("preload       p/E* %.3g: static (step %lld, Phi %.5f, Z_c %.4f), then decompressed\n",
                    o->preload_pressure, static_cast<long long>(s.preload_steps), s.preload_phi, s.preload_zc);
      else  // stopped (or failed) before the preload state was static: no decompression yet
        std::printf("preload       p/E* %.3g: not static yet, so not decompressed\n", o->preload_pressure);
    }
    std::printf("wrote         %s, %s\n", s.snapshot_path.c_str(), s.state_path.c_str());
    if (*vtk > 0 && !s.snapshot_path.empty()) {
      const auto e = interop::export_vtk(s.snapshot_path, *out + "/vtk/isotropic");
      std::printf("vtk           %s, %s, %s; compaction: %s/vtk/compaction-particles.pvd, "
                  "compaction-contacts.pvd\n",
                  e.paths.particles.c_str(), e.paths.contacts.c_str(), e.paths.cell.c_str(), out->c_str());
    }
    if (*json) {
      nlohmann::json j;
      j["status"] = dem::to_string(s.status);
      j["message"] = s.message;
      j["phi"] = s.phi;
      j["p_over_estar"] = s.p_over_estar;
      j["z"] = m.z;
      j["z_nonrattler"] = m.z_nonrattler;
      j["zc"] = m.zc_nonrattler;
      j["zc_all"] = m.zc;
      j["n_particles"] = m.n_particles;
      j["n_rattlers"] = m.n_rattlers;
      j["rattler_min_contacts"] = m.rattler_min_contacts;
      j["ac"] = m.ac;
      j["steps"] = s.steps;
      j["dt_tau"] = s.dt;
      j["time_tau"] = s.time;
      j["wall_seconds"] = s.wall_seconds;
      j["relax"] = dem::to_string(o->relax);
      j["hold_steps"] = s.hold_steps;
      j["fire_restarts"] = s.fire_restarts;
      j["polish_step"] = s.polish_step;
      if (o->preload_pressure > 0) {
        j["preload"] = o->preload_pressure;
        j["preload_steps"] = s.preload_steps;
        j["preload_zc"] = s.preload_zc;
        j["preload_phi"] = s.preload_phi;
      }
      j["ke_ratio"] = s.ke_ratio;
      j["unbalanced"] = s.unbalanced;
      j["seed"] = o->seed;
      j["shape"] = *shape;
      j["rounding"] = poly ? o->rounding : 0.0;
      j["contact_normal"] = poly ? contact_normal_name(o->contact_normal) : "point";
      j["merge_length"] = poly ? o->merge_length : 0.0;
      j["n_simple"] = m.n_simple;
      j["n_double"] = m.n_double;
      j["n_triple"] = m.n_triple;
      j["n_points"] = m.n_points;
      j["snapshot"] = s.snapshot_path;
      if (stopped && std::filesystem::exists(checkpoint)) j["checkpoint"] = checkpoint;
      std::printf("%s\n", j.dump().c_str());
    }
    if (s.status == dem::RunStatus::Failed) throw NumericalError(s.message);
    if (stopped) throw CLI::RuntimeError(130);  // as calibrate: interrupted, resumable
  });
}


void add_triaxial(CLI::App& sim) {
  auto* cmd = sim.add_subcommand(
      "triaxial",
      "Triaxial compression of an isotropic snapshot: friction switched on, constant compressive\n"
      "eps_dot_z, sigma_xx = sigma_yy = p held by a PI servo; at each probe instance a copy is\n"
      "relaxed to static (eps_z fixed, lateral p held) and its microstructure and linear-response\n"
      "moduli are appended to DIR/trajectory.csv (docs/formats.md, Trajectory CSV). The running\n"
      "state is saved to DIR/snapshot.txt before each instance: the same command again resumes\n"
      "(Ctrl-C/SIGTERM stops within 10 steps or one relaxation check, exit status 130).\n"
      "Units: d = mean diameter, k_n, rho = 1; E* = k_n/d; tau = sqrt(m/k_n), m = rho pi d^3/6.");
  auto o = std::make_shared<dem::TriaxialOptions>();
  auto out = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  auto quiet = std::make_shared<bool>(false);
  cmd->add_option("--from", o->from,
                  "Isotropic packing to start from: simulate isotropic's DIR/snapshot.txt, or a LAMMPS/LIGGGHTS "
                  "text dump of spheres (last frame; converted to DIR/from-lammps-snapshot.txt, lengths in d)");
  cmd->add_option("--friction", o->mu, "Coulomb friction coefficient mu (> 0) of the shear phase")->required();
  cmd->add_option("--out", *out, "Output directory (created); holding a run: resumed")->required();
  cmd->add_option("--instances", o->instances,
                  "Probe instances (>= 2): eps_q = 0, then geometric spacing up to max/5, then linear")
      ->capture_default_str();
  cmd->add_option("--max-strain", o->max_strain, "Deviatoric strain eps_q = eps_z - eps_x of the last instance")
      ->capture_default_str();
  cmd->add_option("--inertial-number", o->inertial_number,
                  "Bound on I = eps_dot_z d sqrt(rho/p); eps_dot_z = 0.9 x bound x sqrt(p/rho)/d")
      ->capture_default_str();
  cmd->add_option("--pressure", o->pressure, "Lateral stress p/E* (default: the snapshot's target)");
  cmd->add_option("--alpha-t", o->alpha_t, "k_t/k_n in [0, 1] (default: the snapshot's)");
  cmd->add_option("--servo-time", o->servo_time, "Lateral servo time T, in tau (gain 1/(M T), M = 0.1 E*)")
      ->capture_default_str();
  cmd->add_option("--servo-integral-time", o->servo_integral_time, "Servo integral time T_i, in tau")
      ->capture_default_str();
  cmd->add_option("--relax-drag", o->relax.drag, "Drag while relaxing an instance to static, per tau")
      ->capture_default_str();
  cmd->add_option("--relax-max-time", o->relax.max_time,
                  "Longest relaxation of an instance, in tau (then measured anyway; stderr says so)")
      ->capture_default_str();
  cmd->add_option("--unbalanced-tol", o->relax.unbalanced_tol,
                  "Static criterion: mean |F_i| / mean |f_c| below this")->capture_default_str();
  cmd->add_option("--ke-tol", o->relax.ke_tol, "Static criterion: E_kin / E_elastic below this")
      ->capture_default_str();
  cmd->add_flag("--sliding", o->sliding,
                "Linear response: contacts at the Coulomb limit have no tangential stiffness "
                "(default: all contacts stick)");
  cmd->add_option("--threads", o->engine.threads,
                  "OpenMP threads for the pair loop, neighbour build (sphere scenes of 4000 particles or more) and the linear-response solves (results equal to 1 thread; "
                  "set OMP_WAIT_POLICY=passive on a shared machine)")->capture_default_str();
  auto vtk = std::make_shared<int>(0);
  cmd->add_option("--vtk", *vtk,
                  "Every EVERY probe instances, VTK XML files (ParaView) of the running state: particles, "
                  "contact-force network, cell, in DIR/vtk/instance-NNNN-*.vtp with DIR/vtk/*.pvd "
                  "(0 = none; frame 0 is the starting packing)")
      ->capture_default_str();
  cmd->add_flag("--json", *json, "Print one JSON object with the result as the last stdout line");
  cmd->add_flag("--quiet", *quiet, "No progress on stderr");
  cmd->callback([=]() {
    if (*vtk < 0) throw ConfigError("--vtk: EVERY must be >= 0");
    o->linear.threads = o->engine.threads;
    o->validate();
    std::filesystem::create_directories(*out);
    o->out_dir = *out;
    if (!o->from.empty() && std::filesystem::exists(o->from) && !dem::is_snapshot_file(o->from)) {
      // A LAMMPS/LIGGGHTS dump: the triaxial protocol starts from a snapshot.
      const std::string converted = *out + "/from-lammps-snapshot.txt";
      interop::convert_packing(o->from, converted, interop::PackingFormat::Snapshot);
      if (!*quiet) std::fprintf(stderr, "converted LAMMPS dump %s -> %s\n", o->from.c_str(), converted.c_str());
      o->from = converted;
    }
    if (!*quiet)
      o->progress = [](const TrajectoryRow* row, const std::string& line) {
        if (row) std::fprintf(stderr, "\r%-150s\n", line.c_str());
        else std::fprintf(stderr, "\r%-150s", line.c_str());
        std::fflush(stderr);
      };
    interop::VtkSeriesOptions vs;
    vs.every = std::max(1, *vtk);
    install_interrupt_handler(kTriaxialStopMessage);
    o->stop = [] { return interrupt_state().stop.load(); };
    const dem::TriaxialSummary s = *vtk > 0 ? interop::run_triaxial_with_vtk(*o, vs) : dem::run_triaxial(*o);
    remove_interrupt_handler();
    const bool stopped = interrupt_state().stop.load() && s.message.rfind("interrupted", 0) == 0;
    if (!*quiet) std::fprintf(stderr, "\n");
    std::printf("status        %s (%s)\n", dem::to_string(s.status), s.message.c_str());
    if (*vtk > 0) std::printf("vtk           %s/vtk/particles.pvd, contacts.pvd\n", out->c_str());
    std::printf("instances     %d of %d (%d present when started)\n", s.instances_done, o->instances,
                s.resumed_from);
    std::printf("eps_dot_z     %.4e per tau at p/E* = %.4e\n", s.eps_rate, s.p_lateral);
    std::printf("steps         %lld loading + %lld relaxing the instances (this call), %.1f s wall\n",
                static_cast<long long>(s.steps), static_cast<long long>(s.relax_steps), s.wall_seconds);
    std::printf("wrote         %s, %s\n", s.trajectory_path.c_str(), s.snapshot_path.c_str());
    if (*json) {
      nlohmann::json j;
      j["status"] = dem::to_string(s.status);
      j["message"] = s.message;
      j["instances_done"] = s.instances_done;
      j["resumed_from"] = s.resumed_from;
      j["eps_rate_per_tau"] = s.eps_rate;
      j["p_over_estar"] = s.p_lateral;
      j["steps"] = s.steps;
      j["relax_steps"] = s.relax_steps;
      j["wall_seconds"] = s.wall_seconds;
      j["trajectory"] = s.trajectory_path;
      j["snapshot"] = s.snapshot_path;
      std::printf("%s\n", j.dump().c_str());
    }
    if (s.status == dem::RunStatus::Failed) throw NumericalError(s.message);
    if (stopped) throw CLI::RuntimeError(130);  // as calibrate: interrupted, resumable
  });
}

}  // namespace

void add_simulate(CLI::App& app) {
  auto* sim = app.add_subcommand("simulate", "Prepare packings with the embedded DEM engine");
  sim->require_subcommand(1);
  add_isotropic(*sim);
  add_triaxial(*sim);
}

}  // namespace polyelastic::app
