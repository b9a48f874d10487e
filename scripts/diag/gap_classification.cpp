// Build (from the repository root, after building build-cc):
//   g++ -O2 -std=c++17 -Iinclude -isystem /usr/include/eigen3 scripts/diag/gap_classification.cpp \
//     build-cc/src/{dem/libpolyelastic_dem,probe/libpolyelastic_probe,io/libpolyelastic_io,micro/libpolyelastic_micro,geometry/libpolyelastic_geometry,elasticity/libpolyelastic_elasticity,common/libpolyelastic_common}.a -fopenmp -o /tmp/gapclass
// Diagnostic (not part of the build; findings in docs/relaxation.md,
// "Polyhedra"): how the contact classification of Eq. 12 depends on counting
// only overlapping points. For a polyhedral snapshot, the pairs in contact
// (at least one point with positive overlap) are reclassified with every
// point whose core distance is within r_a + r_b + g, for gaps g; Z_c, the
// fractions and the points are printed per g. If Z_c rises to ~12 within
// g of the order of the overlaps, the constraints "missing" from the overlap
// count are corners of nearly aligned faces a rotation of ~g/a would close.
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/micro/microstructure.hpp"
#include "polyelastic/micro/polyhedron_points.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: gapclass SNAPSHOT [g ...]\n");
    return 2;
  }
  const Snapshot snap = read_snapshot(argv[1]);
  const Scene& sc = snap.scene;
  if (!sc.polyhedral()) return 2;
  std::vector<double> gaps;
  for (int a = 2; a < argc; ++a) gaps.push_back(std::atof(argv[a]));
  if (gaps.empty()) gaps = {0, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3};
  const SpheroPolyhedron sp0 = scene_polyhedron(sc.shape, sc.rounding);
  const int n = static_cast<int>(sc.particles.radius.size());
  std::vector<Pose> pose(n);
  for (int i = 0; i < n; ++i) {
    const double* q = &sc.particles.q[4 * i];
    pose[i].orientation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
    pose[i].position = Eigen::Vector3d(sc.particles.x[3 * i], sc.particles.x[3 * i + 1], sc.particles.x[3 * i + 2]);
  }
  ContactNetwork base;
  base.cell = sc.cell;
  base.frictional = false;
  base.positions.resize(n);
  base.volumes.assign(n, sp0.volume);
  for (int i = 0; i < n; ++i) base.positions[i] = pose[i].position;
  // Pairs in contact at g = 0.
  std::vector<std::pair<int, int>> touching;
  std::vector<ContactFeature> out;
  const double reach = 2 * sp0.bounding_radius;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const Eigen::Vector3d b = sc.cell.minimum_image(pose[j].position - pose[i].position);
      if (b.norm() > reach) continue;
      Pose pj = pose[j];
      pj.position = pose[i].position + b;
      out.clear();
      polyhedron_contacts(sp0, pose[i], sp0, pj, out);
      if (!out.empty()) touching.push_back({i, j});
    }
  std::printf("%s: N %d, r_s %g, %zu pairs in contact\n", argv[1], n, sc.rounding, touching.size());
  std::printf("%10s %8s %8s %8s %8s %10s %10s\n", "gap/d", "points", "simple", "double", "triple", "Zc_nr", "Zc_all");
  for (double g : gaps) {
    SpheroPolyhedron sp = sp0;
    sp.radius += 0.5 * g;
    sp.bounding_radius += 0.5 * g;
    ContactNetwork net = base;
    for (auto [i, j] : touching) {
      const Eigen::Vector3d b = sc.cell.minimum_image(pose[j].position - pose[i].position);
      Pose pj = pose[j];
      pj.position = pose[i].position + b;
      out.clear();
      polyhedron_contacts(sp, pose[i], sp, pj, out);
      for (ContactFeature& c : out) c.overlap = std::max(c.overlap - g, 1e-12);  // keep them force-bearing
      append_contact_points(i, j, b, out, net.points);
    }
    const Microstructure m = analyze(net);
    std::printf("%10.2e %8d %8d %8d %8d %10.4f %10.4f\n", g, m.n_points, m.n_simple, m.n_double, m.n_triple,
                m.zc_nonrattler, m.zc);
  }
  return 0;
}
