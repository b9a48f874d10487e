// Build (from the repository root, after building build-cc):
//   g++ -O2 -std=c++17 -Iinclude -isystem /usr/include/eigen3 scripts/diag/perturb.cpp \
//     build-cc/src/{dem/libpolyelastic_dem,micro/libpolyelastic_micro,geometry/libpolyelastic_geometry,elasticity/libpolyelastic_elasticity,common/libpolyelastic_common}.a -fopenmp -o /tmp/perturb
// Diagnostic (not part of the build; findings in docs/relaxation.md): is a
// static packing mechanically stable, or only balanced?
//
//   perturb kick IN OUT RATIO SEED   random translational and angular velocities
//                                    with kinetic energy RATIO x the elastic energy;
//                                    relax OUT with `simulate isotropic --from OUT`
//   perturb compare A B              displacements and rotations from A to B
//
// A balanced state with floppy modes (scripts/diag/floppy_modes.cpp) returns
// to itself after a small kick only if the prestress holds the floppy modes
// (second-order stability, as for hypostatic ellipsoid packings); otherwise it
// moves along them to another state.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/snapshot.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

namespace {

EngineOptions options_for(const Scene& sc) {
  EngineOptions eo;
  if (sc.polyhedral()) eo.dt_fraction = 0.5 * polyhedron_dt_limit_tau(sc.shape, sc.rounding, eo);
  return eo;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "kick" && argc == 6) {
    Snapshot snap = read_snapshot(argv[2]);
    const double ratio = std::atof(argv[4]);
    std::mt19937_64 rng(std::strtoull(argv[5], nullptr, 10));
    std::normal_distribution<double> g(0, 1);
    const Engine eng(snap.scene, options_for(snap.scene));
    const double ee = eng.elastic_energy();
    SphereParticles& p = snap.scene.particles;
    const std::vector<double>& mass = eng.particles().mass;  // the engine's (a snapshot stores none)
    const int n = p.size();
    // Unit-variance kicks, then one scale for translations and rotations alike:
    // E_k = sum m v^2 / 2 + sum L.w / 2 with w from L through the engine's inertia
    // (approximated by a sphere's 2/5 m R_eq^2, R_eq = 1/2: enough for a ratio).
    double ek = 0;
    for (int i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) {
        p.v[3 * i + k] = g(rng);
        ek += 0.5 * mass[i] * p.v[3 * i + k] * p.v[3 * i + k];
      }
      if (!p.angmom.empty()) {
        const double I = 0.4 * mass[i] * 0.25;
        for (int k = 0; k < 3; ++k) {
          p.angmom[3 * i + k] = I * g(rng);
          ek += 0.5 * p.angmom[3 * i + k] * p.angmom[3 * i + k] / I;
        }
      }
    }
    const double s = std::sqrt(ratio * ee / ek);
    for (double& v : p.v) v *= s;
    for (double& l : p.angmom) l *= s;
    // w is derived from L by the engine; stale forces would mix the old state in.
    p.w.assign(p.w.size(), 0.0);
    snap.scene.force.clear();
    snap.scene.torque.clear();
    snap.metadata["perturbed"] = std::string(argv[4]) + " x E_el, seed " + argv[5];
    write_snapshot(argv[3], snap);
    std::printf("%s -> %s: E_el %.4g, kick E_k %.4g (ratio %g)\n", argv[2], argv[3], ee, ratio * ee, ratio);
    return 0;
  }
  if (mode == "compare" && argc == 4) {
    const Snapshot a = read_snapshot(argv[2]), b = read_snapshot(argv[3]);
    const SphereParticles &pa = a.scene.particles, &pb = b.scene.particles;
    if (pa.size() != pb.size()) return 2;
    double max_u = 0, sum_u2 = 0, max_rot = 0, sum_r2 = 0;
    for (int i = 0; i < pa.size(); ++i) {
      const Eigen::Vector3d xa(pa.x[3 * i], pa.x[3 * i + 1], pa.x[3 * i + 2]);
      const Eigen::Vector3d xb(pb.x[3 * i], pb.x[3 * i + 1], pb.x[3 * i + 2]);
      // The cells may differ slightly (the servo): compare fractional positions mapped into b's cell.
      const Eigen::Vector3d fa = a.scene.cell.h().inverse() * xa;
      const Eigen::Vector3d u = b.scene.cell.minimum_image(xb - b.scene.cell.h() * fa);
      max_u = std::max(max_u, u.norm());
      sum_u2 += u.squaredNorm();
      if (pa.oriented()) {
        const Eigen::Quaterniond qa(pa.q[4 * i], pa.q[4 * i + 1], pa.q[4 * i + 2], pa.q[4 * i + 3]);
        const Eigen::Quaterniond qb(pb.q[4 * i], pb.q[4 * i + 1], pb.q[4 * i + 2], pb.q[4 * i + 3]);
        const double ang = qa.angularDistance(qb);
        max_rot = std::max(max_rot, ang);
        sum_r2 += ang * ang;
      }
    }
    const int n = pa.size();
    std::printf("%s -> %s: displacement max %.3e d, rms %.3e d; rotation max %.3e rad, rms %.3e rad\n", argv[2],
                argv[3], max_u, std::sqrt(sum_u2 / n), max_rot, std::sqrt(sum_r2 / n));
    return 0;
  }
  std::fprintf(stderr, "usage: perturb kick IN OUT RATIO SEED | perturb compare A B\n");
  return 2;
}
