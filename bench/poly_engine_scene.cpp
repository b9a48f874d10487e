// Throughput of the polyhedral engine against spheres at the same N (issue 5).
// Plain executable (driven by bench/bench_poly_engine.sh), not a test.
//
//   poly_engine_scene run SNAPSHOT STEPS MU
//       loads a dense snapshot (any shape), switches friction to MU, and runs
//       STEPS steps at fixed cell (one thread). Prints particle-steps/s, then
//       the narrow phase alone: the same neighbour pairs through detect() with
//       their separation caches, STEPS times at the final state, and its share
//       of the step time.
//   poly_engine_scene relax SNAPSHOT STEPS DRAG OUT [P]
//       relaxes with drag DRAG per tau at fixed cell, or with the pressure held at P (isotropic
//       servo of servo.hpp) when P > 0; prints the static criteria and Z_c, writes OUT.
//   poly_engine_scene switches SNAPSHOT STEPS
//       counts contact points that appear or vanish with a finite spring.
#include <array>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <cstdlib>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <Eigen/Geometry>

#include "polyelastic/dem/detection.hpp"
#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/neighbor_list.hpp"
#include "polyelastic/dem/servo.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/micro/microstructure.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
// Process CPU time: the machine is shared, so wall time overstates the cost
// by the load factor; one thread, so CPU time is the cost of the run.
double cpu_seconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

int run(const std::string& path, long steps, double mu) {
  Snapshot snap = read_snapshot(path);
  EngineOptions o;
  o.mu = mu;
  o.restitution = 0.5;
  o.skin = 0.1;
  if (auto it = snap.metadata.find("dt_tau"); it != snap.metadata.end()) o.dt_fraction = std::stod(it->second);
  snap.scene.velocity_gradient.setZero();
  Engine eng(snap.scene, o);
  eng.run(10);  // warm caches and histories
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = cpu_seconds();
  eng.run(steps);
  const double s = cpu_seconds() - c0, wall = seconds_since(t0);
  if (eng.failed()) {
    std::fprintf(stderr, "run failed: %s\n", eng.failure().c_str());
    return 1;
  }
  const int n = eng.n_particles();
  std::printf("shape %s r_s %g N=%d mu=%g dt=%.4g tau steps=%ld: %.3f s CPU (%.3f s wall), phi %.4f, pairs in list %d, "
              "contacts %d, points %d, list builds %d\n",
              snap.scene.shape.c_str(), snap.scene.rounding, n, mu, eng.dt() / eng.time_unit(), steps, s, wall,
              eng.solid_fraction(), eng.n_pairs(), eng.n_contacts(), eng.n_points(), eng.neighbor_builds());
  std::printf("particle-steps/s %.4g (CPU time)\n", double(steps) * n / s);
  if (!eng.polyhedral()) return 0;
  // Narrow phase alone on the same pairs.
  const Scene sc = eng.scene();
  NeighborList nl;
  std::vector<double> x = sc.particles.x;
  wrap_positions(sc.cell, x.data(), n);
  if (!nl.build(sc.cell, x.data(), sc.particles.radius.data(), n, o.skin)) return 1;
  std::array<V3, 27> shift;
  NeighborList::shift_table(sc.cell, shift);
  std::vector<SeparationCache> cache(nl.n_pairs());
  std::vector<ContactGeometry> pts;
  const SpheroPolyhedron& shape = *eng.polyhedron();
  auto quat = [&](int i) {
    const double* q = &sc.particles.q[4 * i];
    return Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
  };
  long npts = 0;
  const double c1 = cpu_seconds();
  for (long it = 0; it < steps; ++it) {
    for (int i = 0; i < n; ++i) {
      Pose pi;
      pi.orientation = quat(i);
      const V3 xi = V3::load(&x[3 * i]);
      for (int k = nl.start()[i]; k < nl.start()[i + 1]; ++k) {
        const int j = nl.neighbor()[k];
        const V3 l = V3::load(&x[3 * j]) - xi + shift[nl.image()[k]];
        Pose pj;
        pj.position = Eigen::Vector3d(l.x, l.y, l.z);
        pj.orientation = quat(j);
        pts.clear();
        detect(shape, pi, shape, pj, pts, &cache[k]);
        npts += static_cast<long>(pts.size());
      }
    }
  }
  const double sd = cpu_seconds() - c1;
  std::printf("narrow phase alone: %.3f s CPU for %ld x %d pairs (%.3g points per sweep): %.1f %% of the step time\n",
              sd, steps, nl.n_pairs(), double(npts) / steps, 100.0 * sd / s);
  return 0;
}

// Point-set changes of a scene: per step, points that appear or vanish with
// a finite spring (|f| > 1e-6 k_n d), and the spring energy they bring or take
// away, against the kinetic energy (diagnostic of the sub-element model).
int switches(const std::string& path, long steps) {
  Snapshot snap = read_snapshot(path);
  EngineOptions o;
  o.restitution = 0.5;
  if (auto it = snap.metadata.find("dt_tau"); it != snap.metadata.end()) o.dt_fraction = std::stod(it->second);
  if (const char* e = std::getenv("POLYELASTIC_BENCH_DT")) o.dt_fraction = std::atof(e);  // time step override, tau
  if (const char* e = std::getenv("POLYELASTIC_BENCH_RESTITUTION")) o.restitution = std::atof(e);
  snap.scene.velocity_gradient.setZero();
  Engine eng(snap.scene, o);
  auto points = [&] {
    std::map<std::tuple<int, int, std::uint64_t>, double> m;
    for (const auto& c : eng.scene().contacts) m[{c.i, c.j, c.feature}] = c.force.norm();
    return m;
  };
  auto prev = points();
  long appear = 0, vanish = 0;
  double e_in = 0, e_out = 0, ek = 0;
  for (long s = 0; s < steps; ++s) {
    eng.run(1);
    auto now = points();
    for (const auto& [k, f] : now)
      if (!prev.count(k) && f > 1e-6) ++appear, e_in += 0.5 * f * f;
    for (const auto& [k, f] : prev)
      if (!now.count(k) && f > 1e-6) ++vanish, e_out += 0.5 * f * f;
    ek += eng.kinetic_energy();
    prev.swap(now);
  }
  std::printf("%ld steps: %ld points appeared and %ld vanished with a finite spring; spring energy brought "
              "%.3e, taken %.3e (per step %.3e net); mean kinetic energy %.3e, elastic %.3e\n",
              steps, appear, vanish, e_in, e_out, (e_in - e_out) / steps, ek / steps, eng.elastic_energy());
  return 0;
}

// Relaxation of a snapshot at fixed cell with drag DRAG per tau: E_kin/E_el,
// unbalanced force, contacts every STEPS/10 steps; writes OUT.
int relax(const std::string& path, long steps, double drag, const std::string& out, double p_target) {
  Snapshot snap = read_snapshot(path);
  EngineOptions o;
  o.restitution = 0.5;
  o.drag = drag;
  if (auto it = snap.metadata.find("dt_tau"); it != snap.metadata.end()) o.dt_fraction = std::stod(it->second);
  snap.scene.velocity_gradient.setZero();
  Engine eng(snap.scene, o);
  ServoOptions so;
  so.max_rate = 1e-4;
  const StressServo servo = StressServo::isotropic(p_target > 0 ? p_target : 1e-4, so);
  for (int b = 0; b < 10; ++b) {
    if (p_target > 0) {
      for (long s = 0; s < steps / 10; s += 10) {
        eng.set_velocity_gradient(servo.velocity_gradient(eng.stress() / eng.estar()) / eng.time_unit());
        eng.run(10);
        if (eng.failed()) break;
      }
    } else {
      eng.run(steps / 10);
    }
    if (eng.failed()) {
      std::fprintf(stderr, "%s\n", eng.failure().c_str());
      return 1;
    }
    const double el = eng.elastic_energy();
    const Microstructure m = analyze(eng.contact_network());
    std::printf("t %.0f tau: Ek/Ee %.3e unbalanced %.3e p/E* %.4e phi %.4f pairs %d points %d Z_c %.3f "
                "(non-rattlers %.3f, %d rattlers) s/d/t %d/%d/%d\n",
                eng.time() / eng.time_unit(), eng.kinetic_energy() / el, eng.unbalanced_force_ratio(),
                eng.pressure() / eng.estar(), eng.solid_fraction(), eng.n_contacts(), eng.n_points(), m.zc,
                m.zc_nonrattler, m.n_rattlers, m.n_simple, m.n_double, m.n_triple);
    std::fflush(stdout);
  }
  snap.scene = eng.scene();
  write_snapshot(out, snap);
  return 0;
}

// Energy step by step after loading (diagnostic).
int trace(const std::string& path, long steps) {
  Snapshot snap = read_snapshot(path);
  EngineOptions o;
  o.restitution = 1.0;
  if (auto it = snap.metadata.find("dt_tau"); it != snap.metadata.end()) o.dt_fraction = std::stod(it->second);
  if (const char* e = std::getenv("POLYELASTIC_BENCH_DT")) o.dt_fraction = std::atof(e);
  snap.scene.velocity_gradient.setZero();
  Engine eng(snap.scene, o);
  for (long s = 0; s <= steps; ++s) {
    const auto& p = eng.particles();
    double et = 0, er = 0;
    for (int i = 0; i < eng.n_particles(); ++i) {
      et += 0.5 * p.mass[i] * (p.v[3 * i] * p.v[3 * i] + p.v[3 * i + 1] * p.v[3 * i + 1] + p.v[3 * i + 2] * p.v[3 * i + 2]);
      er += 0.5 * (p.angmom[3 * i] * p.w[3 * i] + p.angmom[3 * i + 1] * p.w[3 * i + 1] + p.angmom[3 * i + 2] * p.w[3 * i + 2]);
    }
    std::printf("step %ld: E_trans %.4e E_rot %.4e E_el %.4e total %.6e\n", s, et, er, eng.elastic_energy(), et + er + eng.elastic_energy());
    eng.run(1);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (argc == 5 && std::string(argv[1]) == "run") return run(argv[2], std::atol(argv[3]), std::atof(argv[4]));
    if ((argc == 6 || argc == 7) && std::string(argv[1]) == "relax")
      return relax(argv[2], std::atol(argv[3]), std::atof(argv[4]), argv[5], argc == 7 ? std::atof(argv[6]) : 0.0);
    if (argc == 4 && std::string(argv[1]) == "trace") return trace(argv[2], std::atol(argv[3]));
    if (argc == 4 && std::string(argv[1]) == "switches") return switches(argv[2], std::atol(argv[3]));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "poly_engine_scene: %s\n", e.what());
    return 2;
  }
  std::fprintf(stderr, "usage: poly_engine_scene run SNAPSHOT STEPS MU\n");
  return 2;
}
