// Contact detection between sphero-polyhedra (dodecahedra, icosahedra, d = 1,
// r_s = 0.02 unless stated): pairs per second for
//   touching   core gap uniform in (0, 2 r_s): every pair is in contact;
//   packing    overlap uniform in (0, 1e-3): contacts as in a packing at p/E* ~ 1e-4;
//   nearmiss   core gap uniform in (2 r_s, 2 r_s + 0.1): Verlet neighbours that do not touch;
//   verlet     centre distance uniform in [0.9, 1.3] (a neighbour list with a ~0.1 d skin),
//              configurations overlapping by more than 1e-3 d redrawn;
// and three modes: pruned (GJK + features near the contact plane), cached (the
// same with a per-pair SeparationCache kept across calls, as the engine would
// between steps of a quasi-static run), all (every feature pair, the blind baseline).
// Counters: points per pair, and the share of pairs decided at each stage.
#include <benchmark/benchmark.h>

#include <random>
#include <string>
#include <vector>

#include "polyelastic/geometry/polyhedron_contact.hpp"

using namespace polyelastic;
using Eigen::Quaterniond;
using Eigen::Vector3d;

namespace {

struct Config {
  Pose a, b;
};

enum Scene { Touching = 0, Packing = 1, NearMiss = 2, Verlet = 3 };
enum Mode { Pruned = 0, Cached = 1, All = 2 };

const SpheroPolyhedron& shape(int which, double r) {
  static std::vector<std::pair<std::pair<int, double>, SpheroPolyhedron>> cache;
  for (auto& c : cache)
    if (c.first.first == which && c.first.second == r) return c.second;
  const std::string dir = std::string(POLYELASTIC_SOURCE_DIR) + "/data/shapes";
  cache.push_back({{which, r}, make_sphero_polyhedron(
                                   shape_by_name(which == 0 ? "dodecahedron" : "icosahedron", dir).normalized(), r)});
  return cache.back().second;
}

std::vector<Config> configs(const SpheroPolyhedron& s, Scene scene, int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0, 1);
  const double R = 2 * s.radius;
  std::vector<Config> out;
  for (int k = 0; k < n; ++k) {
    Config c;
    c.a.orientation = Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
    c.b.orientation = Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
    const Vector3d dir = Vector3d(g(rng), g(rng), g(rng)).normalized();
    if (scene == Verlet) {
      // Neighbours of a packing: no overlap deeper than 1e-3 d.
      do {
        c.b.position = (0.9 + 0.4 * u(rng)) * dir;
      } while (core_distance(s, c.a, s, c.b) < R - 1e-3);
    } else {
      const double gap = scene == Touching ? R * u(rng) : scene == Packing ? R - 1e-3 * u(rng) : R + 0.1 * u(rng);
      double lo = 0.3, hi = 2.0;
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        Pose b = c.b;
        b.position = mid * dir;
        (core_distance(s, c.a, s, b) < gap ? lo : hi) = mid;
      }
      c.b.position = hi * dir;
    }
    out.push_back(c);
  }
  return out;
}

void BM_Contacts(benchmark::State& state) {
  const int which = static_cast<int>(state.range(0));
  const Scene scene = static_cast<Scene>(state.range(1));
  const Mode mode = static_cast<Mode>(state.range(2));
  const double r = state.range(3) / 1000.0;
  const SpheroPolyhedron& s = shape(which, r);
  const auto cfg = configs(s, scene, 1024, 17 + static_cast<unsigned>(scene));
  std::vector<SeparationCache> caches(cfg.size());
  std::vector<ContactFeature> out;
  out.reserve(64);
  long pairs = 0, points = 0, stage[5] = {0, 0, 0, 0, 0};
  for (auto _ : state) {
    for (std::size_t k = 0; k < cfg.size(); ++k) {
      out.clear();
      ContactSummary sum;
      if (mode == All) sum = polyhedron_contacts_all_features(s, cfg[k].a, s, cfg[k].b, out);
      else sum = polyhedron_contacts(s, cfg[k].a, s, cfg[k].b, out, mode == Cached ? &caches[k] : nullptr);
      points += static_cast<long>(out.size());
      ++stage[static_cast<int>(sum.stage)];
      benchmark::DoNotOptimize(out.data());
    }
    pairs += static_cast<long>(cfg.size());
  }
  state.SetItemsProcessed(pairs);
  state.counters["points_per_pair"] = static_cast<double>(points) / pairs;
  state.counters["rej_bsphere"] = static_cast<double>(stage[0]) / pairs;
  state.counters["rej_cache"] = static_cast<double>(stage[1]) / pairs;
  state.counters["rej_gjk"] = static_cast<double>(stage[2]) / pairs;
  state.counters["features"] = static_cast<double>(stage[3]) / pairs;
  state.counters["cached_features"] = static_cast<double>(stage[4]) / pairs;
  state.SetLabel(std::string(which == 0 ? "dodecahedron" : "icosahedron") + " " +
                 (scene == Touching ? "touching" : scene == Packing ? "packing" : scene == NearMiss ? "nearmiss" : "verlet") +
                 " " + (mode == Pruned ? "pruned" : mode == Cached ? "cached" : "all-features") + " r_s=" +
                 std::to_string(r).substr(0, 5));
}

void Args(benchmark::internal::Benchmark* b) {
  for (int which : {0, 1})
    for (int scene : {Touching, Packing, NearMiss, Verlet})
      for (int mode : {Pruned, Cached, All}) b->Args({which, scene, mode, 20});
  for (int which : {0, 1}) b->Args({which, Packing, Pruned, 50});
}

}  // namespace

BENCHMARK(BM_Contacts)->Apply(Args)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
