// Build (from the worktree root, after building build-tests):
//   g++ -O2 -std=c++17 -Iinclude -Itests -isystem /usr/include/eigen3 scripts/diag/transitions.cpp \
//     build-tests/src/{dem/libpolyelastic_dem,micro/libpolyelastic_micro,geometry/libpolyelastic_geometry,elasticity/libpolyelastic_elasticity,common/libpolyelastic_common}.a -fopenmp -o /tmp/transitions
// Findings: docs/polyhedral-contact-continuity.md
// Diagnostic (not part of the build): runs the undamped tumbling cluster of
// tests/dem/test_polyhedra.cpp and logs, for every contact point that appears
// or vanishes between two steps, its feature pair and overlap, so that the
// rule transitions creating points with finite overlap can be named.
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/geometry/polyhedron_contact.hpp"
#include "support/tumbling.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

static const char* tn(FeatureType t) { return t == FeatureType::Vertex ? "V" : t == FeatureType::Edge ? "E" : "F"; }

int main(int argc, char** argv) {
  const std::string shape = argc > 1 ? argv[1] : "dodecahedron";
  const int steps = argc > 2 ? std::atoi(argv[2]) : 20000;
  const int verbose = argc > 3 ? std::atoi(argv[3]) : 1;
  const double rs = argc > 4 ? std::atof(argv[4]) : 0.05;
  const double cell = 2.9;
  const int n = 8;
  Scene s = test::tumbling_cluster(shape, n, cell, 11, rs);  // the cluster of tests/dem/test_polyhedra.cpp
  EngineOptions o;
  o.mu = 0;
  o.restitution = 1.0;
  o.dt_fraction = 0.01;
  o.max_overlap = 0.1;
  Engine e(s, o);
  const SpheroPolyhedron sp = scene_polyhedron(shape, rs);
  using Key = std::tuple<int, int, std::uint64_t>;
  struct P { FeaturePair id; double ov; };
  auto points = [&] {
    std::map<Key, P> m;
    const Scene sc = e.scene();
    std::vector<ContactFeature> out;
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) {
        Pose pa, pb;
        pa.position = Eigen::Vector3d(sc.particles.x[3 * i], sc.particles.x[3 * i + 1], sc.particles.x[3 * i + 2]);
        pb.position = Eigen::Vector3d(sc.particles.x[3 * j], sc.particles.x[3 * j + 1], sc.particles.x[3 * j + 2]);
        pb.position = pa.position + sc.cell.minimum_image(pb.position - pa.position);
        pa.orientation = Eigen::Quaterniond(sc.particles.q[4 * i], sc.particles.q[4 * i + 1], sc.particles.q[4 * i + 2], sc.particles.q[4 * i + 3]);
        pb.orientation = Eigen::Quaterniond(sc.particles.q[4 * j], sc.particles.q[4 * j + 1], sc.particles.q[4 * j + 2], sc.particles.q[4 * j + 3]);
        out.clear();
        polyhedron_contacts(sp, pa, sp, pb, out);
        for (const auto& c : out) m[Key(i, j, c.id.key())] = P{c.id, c.overlap};
      }
    return m;
  };
  auto prev = points();
  const double e0 = e.kinetic_energy() + e.elastic_energy();
  double eprev = e0, smooth = 0, maxd = 0, sw_abs = 0, sw_res = 0, big_app = 0;
  std::map<std::string, std::pair<int, double>> cat;  // transition -> count, sum of 0.5 ov^2 jumps
  for (int st = 0; st < steps; ++st) {
    e.run(1);
    if (e.failed()) { std::printf("failed: %s\n", e.failure().c_str()); return 1; }
    const double E = e.kinetic_energy() + e.elastic_energy();
    auto now = points();
    std::vector<std::pair<Key, P>> app, dis;
    for (auto& [k, p] : now) if (!prev.count(k)) app.push_back({k, p});
    for (auto& [k, p] : prev) if (!now.count(k)) dis.push_back({k, p});
    if (app.empty() && dis.empty()) smooth += E - eprev;
    else {
      double pred = 0;  // 0.5 k (sum ov_app^2 - sum ov_dis^2), k = 1
      for (auto& [k, p] : app) pred += 0.5 * p.ov * p.ov, big_app = std::max(big_app, p.ov);
      for (auto& [k, p] : dis) pred -= 0.5 * p.ov * p.ov;
      sw_abs += std::abs(E - eprev);
      sw_res += std::abs(E - eprev - pred);
      // group by particle pair
      std::map<std::pair<int,int>, std::pair<std::string,std::string>> by;
      std::map<std::pair<int,int>, double> sa, sd;
      for (auto& [k, p] : app) {
        auto pr = std::make_pair(std::get<0>(k), std::get<1>(k));
        char b[64]; std::snprintf(b, 64, "+%s%s ", tn(p.id.type_a), tn(p.id.type_b));
        by[pr].first += b; sa[pr] += p.ov;
      }
      for (auto& [k, p] : dis) {
        auto pr = std::make_pair(std::get<0>(k), std::get<1>(k));
        char b[64]; std::snprintf(b, 64, "-%s%s ", tn(p.id.type_a), tn(p.id.type_b));
        by[pr].second += b; sd[pr] += p.ov;
      }
      for (auto& [pr, ss] : by) {
        const double d = std::abs(sa[pr] - sd[pr]);
        const std::string key = ss.first + "| " + ss.second;
        if (d > 1e-4) { cat[key].first++; cat[key].second += d; }
        if (verbose && d > 1e-3) {
          std::printf("step %d pair %d-%d: %s| %s  ov+ %.4f ov- %.4f  dE/E0 %.2e\n", st, pr.first, pr.second,
                      ss.first.c_str(), ss.second.c_str(), sa[pr], sd[pr], (E - eprev) / e0);
          for (auto& [k, p] : app) if (std::get<0>(k)==pr.first && std::get<1>(k)==pr.second)
            std::printf("   + %s%d-%s%d ov %.5f\n", tn(p.id.type_a), p.id.index_a, tn(p.id.type_b), p.id.index_b, p.ov);
          for (auto& [k, p] : dis) if (std::get<0>(k)==pr.first && std::get<1>(k)==pr.second)
            std::printf("   - %s%d-%s%d ov %.5f\n", tn(p.id.type_a), p.id.index_a, tn(p.id.type_b), p.id.index_b, p.ov);
          auto cur = now;
          for (auto& [k, p] : now) if (std::get<0>(k)==pr.first && std::get<1>(k)==pr.second && !app.empty())
            std::printf("   = %s%d-%s%d ov %.5f\n", tn(p.id.type_a), p.id.index_a, tn(p.id.type_b), p.id.index_b, p.ov);
        }
      }
    }
    maxd = std::max(maxd, std::abs(E / e0 - 1));
    eprev = E;
    prev.swap(now);
  }
  std::printf("summary %s r_s %g: smooth drift %.3e  max |E/E0-1| %.3e  final %.3e\n", shape.c_str(), rs, std::abs(smooth) / e0, maxd,
              eprev / e0 - 1);
  std::printf("  switch steps: sum |dE|/E0 %.3e, sum |dE - 0.5 k (sum d_app^2 - sum d_dis^2)|/E0 %.3e, largest appearing overlap %.4f\n",
              sw_abs / e0, sw_res / e0, big_app);
  for (auto& [k, v] : cat) std::printf("  %-30s n=%d  sum|dov|=%.4f\n", k.c_str(), v.first, v.second);
}
