// Peer benchmark driver for bench/bench_vs_lammps.sh (not a test).
//
//   dem_scene prepare N SEED SNAPSHOT LAMMPS_DATA
//       random gas -> frictionless compression (1e-3 then 1e-4 per tau) to Phi = 0.63,
//       quenched; writes our snapshot and the same spheres as a LAMMPS data file.
//   dem_scene run SNAPSHOT STEPS RATE THREADS MU
//       the timed scene: dense packing, friction MU, slow isotropic compression
//       at RATE per tau (linear, each axis), STEPS steps; prints particle-steps/s.
// Parameters shared with the LAMMPS input (bench/in.granular): k_n = 1,
// k_t = 0.8, restitution 0.5 (gamma_n per effective mass), gamma_t = gamma_n/2,
// dt = 0.1 tau, skin 0.1 d, rho = 1, d = 1.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/protocol.hpp"
#include "polyelastic/dem/snapshot.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

namespace {

EngineOptions bench_options(double mu, int threads) {
  EngineOptions o;
  o.kn = 1;
  o.alpha_t = 0.8;
  o.mu = mu;
  o.restitution = 0.5;
  o.tangential_damping = 0.5;
  o.dt_fraction = 0.1;
  o.skin = 0.1;
  o.threads = threads;
  o.parallel_min_particles = 0;  // measure the threads asked for, also below the engine's serial cut-over
  return o;
}

int prepare(int n, unsigned seed, const std::string& snap_path, const std::string& data_path) {
  EngineOptions o = bench_options(0.0, 1);
  o.drag = 0.05;
  Engine eng(random_gas(n, 0.30, 0.0, seed), o);
  const double tau = eng.time_unit();
  eng.set_velocity_gradient(-1e-3 / tau * Eigen::Matrix3d::Identity());
  while (eng.solid_fraction() < 0.58 && !eng.failed()) eng.run(100);
  eng.set_velocity_gradient(-1e-4 / tau * Eigen::Matrix3d::Identity());
  while (eng.solid_fraction() < 0.63 && !eng.failed()) eng.run(100);
  eng.set_velocity_gradient(Eigen::Matrix3d::Zero());
  eng.run(2000);  // let the compression flow settle a little
  if (eng.failed()) {
    std::fprintf(stderr, "prepare failed: %s\n", eng.failure().c_str());
    return 1;
  }
  Scene sc = eng.scene();
  for (double& v : sc.particles.v) v = 0;
  sc.contacts.clear();
  sc.force.clear();
  sc.torque.clear();
  Snapshot snap;
  snap.scene = sc;
  snap.metadata["density"] = "1";
  write_snapshot(snap_path, snap);
  // LAMMPS data file (atom_style sphere: id type diameter density x y z).
  const double L = sc.cell.h()(0, 0);
  std::string d = "polyelastic dem_scene " + std::to_string(n) + " spheres\n\n";
  d += std::to_string(n) + " atoms\n1 atom types\n\n";
  char b[256];
  std::snprintf(b, sizeof b, "0 %.17g xlo xhi\n0 %.17g ylo yhi\n0 %.17g zlo zhi\n\nAtoms # sphere\n\n", L, L, L);
  d += b;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d x(sc.particles.x[3 * i], sc.particles.x[3 * i + 1], sc.particles.x[3 * i + 2]);
    x = sc.cell.wrap(x);
    std::snprintf(b, sizeof b, "%d 1 %.17g 1 %.17g %.17g %.17g\n", i + 1, 2 * sc.particles.radius[i],
                  x[0], x[1], x[2]);
    d += b;
  }
  write_file_atomic(data_path, d);
  std::printf("prepared N=%d phi=%.4f L=%.6f Z=%.3f\n", n, eng.solid_fraction(), L,
              2.0 * eng.n_contacts() / n);
  return 0;
}

int run(const std::string& snap_path, long steps, double rate, int threads, double mu) {
  Snapshot snap = read_snapshot(snap_path);
  Engine eng(snap.scene, bench_options(mu, threads));
  eng.set_velocity_gradient(-rate / eng.time_unit() * Eigen::Matrix3d::Identity());
  const double phi0 = eng.solid_fraction();
  const auto t0 = std::chrono::steady_clock::now();
  eng.run(steps);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (eng.failed()) {
    std::fprintf(stderr, "run failed: %s\n", eng.failure().c_str());
    return 1;
  }
  const double rate_ps = static_cast<double>(steps) * eng.n_particles() / s;
  std::printf("ours N=%d mu=%g threads=%d steps=%ld: loop %.3f s, phi %.4f -> %.4f, p/E* %.3e, "
              "Z %.3f, sliding %d, list builds %d, pairs %d\n",
              eng.n_particles(), mu, threads, steps, s, phi0, eng.solid_fraction(), eng.pressure(),
              2.0 * eng.n_contacts() / eng.n_particles(), eng.n_sliding(), eng.neighbor_builds(),
              eng.n_pairs());
  std::printf("particle-steps/s %.4g\n", rate_ps);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string mode = argc > 1 ? argv[1] : "";
    if (mode == "prepare" && argc == 6)
      return prepare(std::atoi(argv[2]), static_cast<unsigned>(std::atoi(argv[3])), argv[4], argv[5]);
    if (mode == "run" && argc == 7)
      return run(argv[2], std::atol(argv[3]), std::atof(argv[4]), std::atoi(argv[5]), std::atof(argv[6]));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dem_scene: %s\n", e.what());
    return 2;
  }
  std::fprintf(stderr,
               "usage: dem_scene prepare N SEED SNAPSHOT LAMMPS_DATA\n"
               "       dem_scene run SNAPSHOT STEPS RATE THREADS MU\n");
  return 2;
}
