// Throughput of the polyhedral engine against spheres at the same N (issue 5).
// Plain executable (driven by bench/bench_poly_engine.sh), not a test.
//
//   poly_engine_scene run SNAPSHOT STEPS MU
//       loads a dense snapshot (any shape), switches friction to MU, and runs
//       STEPS steps at fixed cell (one thread). Prints particle-steps/s, then
//       the narrow phase alone: the same neighbour pairs through detect() with
//       their separation caches, STEPS times at the final state, and its share
//       of the step time.
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "polyelastic/dem/detection.hpp"
#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/neighbor_list.hpp"
#include "polyelastic/dem/snapshot.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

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
  eng.run(steps);
  const double s = seconds_since(t0);
  if (eng.failed()) {
    std::fprintf(stderr, "run failed: %s\n", eng.failure().c_str());
    return 1;
  }
  const int n = eng.n_particles();
  std::printf("shape %s r_s %g N=%d mu=%g dt=%.4g tau steps=%ld: %.3f s, phi %.4f, pairs in list %d, "
              "contacts %d, points %d, list builds %d\n",
              snap.scene.shape.c_str(), snap.scene.rounding, n, mu, eng.dt() / eng.time_unit(), steps, s,
              eng.solid_fraction(), eng.n_pairs(), eng.n_contacts(), eng.n_points(), eng.neighbor_builds());
  std::printf("particle-steps/s %.4g\n", double(steps) * n / s);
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
  const auto t1 = std::chrono::steady_clock::now();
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
  const double sd = seconds_since(t1);
  std::printf("narrow phase alone: %.3f s for %ld x %d pairs (%.3g points per sweep): %.1f %% of the step time\n",
              sd, steps, nl.n_pairs(), double(npts) / steps, 100.0 * sd / s);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (argc == 5 && std::string(argv[1]) == "run") return run(argv[2], std::atol(argv[3]), std::atof(argv[4]));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "poly_engine_scene: %s\n", e.what());
    return 2;
  }
  std::fprintf(stderr, "usage: poly_engine_scene run SNAPSHOT STEPS MU\n");
  return 2;
}
