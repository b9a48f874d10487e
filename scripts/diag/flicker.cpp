// Build (from the worktree root, after building build-tests):
//   g++ -O2 -std=c++17 -Iinclude -isystem /usr/include/eigen3 scripts/diag/flicker.cpp \
//     build-tests/src/{dem/libpolyelastic_dem,micro/libpolyelastic_micro,geometry/libpolyelastic_geometry,elasticity/libpolyelastic_elasticity,common/libpolyelastic_common}.a -fopenmp -o /tmp/flicker
// Findings: docs/polyhedral-contact-continuity.md
// Diagnostic (not part of the build): relaxes a polyhedral snapshot at fixed
// cell with a strong drag and reports, per block of steps, how many contact
// points appear or vanish per step, their overlap relative to the mean, and
// the unbalanced force ratio and E_kin/E_el: does the point set flicker in a
// near-static dense packing?
#include <cmath>
#include <cstdio>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/snapshot.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  const int steps = argc > 2 ? std::atoi(argv[2]) : 20000;
  const double drag = argc > 3 ? std::atof(argv[3]) : 1.0;
  const int block = argc > 4 ? std::atoi(argv[4]) : 1000;
  const int verbose = argc > 5 ? std::atoi(argv[5]) : 0;  // list the changes of the first VERBOSE steps
  Snapshot snap = read_snapshot(argv[1]);
  Scene s = snap.scene;
  s.velocity_gradient.setZero();
  EngineOptions o;
  o.mu = 0;
  o.restitution = 0.5;
  o.drag = drag;
  o.dt_fraction = std::stod(snap.metadata.at("dt_tau"));
  o.threads = 1;
  Engine e(s, o);
  using Key = std::tuple<int, int, std::uint64_t>;
  auto keys = [&] {
    std::set<Key> k;
    for (const auto& c : e.scene().contacts) k.emplace(c.i, c.j, c.feature);
    return k;
  };
  auto prev = keys();
  long app = 0, dis = 0, sw = 0;
  double eprev = e.kinetic_energy() + e.elastic_energy(), de_sw = 0, de_smooth = 0;
  for (int st = 1; st <= steps; ++st) {
    e.run(1);
    if (e.failed()) { std::printf("failed %s\n", e.failure().c_str()); return 1; }
    auto now = keys();
    int a = 0, d = 0;
    for (auto& k : now) a += !prev.count(k);
    for (auto& k : prev) d += !now.count(k);
    if (verbose && st <= verbose) {
      // Which features flicker: +/- pair i-j, types (V 0, E 1, F 2) and indices, |force|.
      auto show = [&](const Key& k, char sign) {
        const std::uint64_t f = std::get<2>(k);
        double fn = 0;
        for (const auto& c : e.scene().contacts)
          if (c.i == std::get<0>(k) && c.j == std::get<1>(k) && c.feature == f) fn = c.force.norm();
        std::printf("  step %d %c %d-%d %c%llu-%c%llu |f| %.3e\n", st, sign, std::get<0>(k), std::get<1>(k),
                    "VEF"[f >> 62], static_cast<unsigned long long>((f >> 30) & 0x3fffffff), "VEF"[(f >> 60) & 3],
                    static_cast<unsigned long long>(f & 0x3fffffff), fn);
      };
      for (auto& k : now) if (!prev.count(k)) show(k, '+');
      for (auto& k : prev) if (!now.count(k)) show(k, '-');
    }
    app += a; dis += d; sw += (a + d) > 0;
    const double E = e.kinetic_energy() + e.elastic_energy();
    ((a + d) > 0 ? de_sw : de_smooth) += E - eprev;
    eprev = E;
    prev.swap(now);
    if (st % block == 0) {
      std::printf("step %6d  points %5zu  appeared %5ld vanished %5ld (steps with changes %4ld / %d)  Ek/Ee %.3e  unbalanced %.3e  p %.4e  dE: switch steps %+.3e, others %+.3e (E %.3e)\n",
                  st, prev.size(), app, dis, sw, block, e.kinetic_energy() / e.elastic_energy(),
                  e.unbalanced_force_ratio(), e.pressure() / e.estar(), de_sw, de_smooth, E);
      de_sw = de_smooth = 0;
      std::fflush(stdout);
      app = dis = sw = 0;
    }
  }
}
