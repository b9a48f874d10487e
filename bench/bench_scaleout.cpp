// OpenMP speed-up, 1 vs 2 threads (issue 7, "Threads"), on the sphere packings
// of bench/support/packings.hpp (POLYELASTIC_BENCH_PACKINGS, and with
// POLYELASTIC_BENCH_REPLICATE=2 the same packings at 8 N):
//   linear_response_cg/...  the six conjugate-gradient solves of the static
//                           linear response (one right-hand side per thread);
//   engine/...              DEM steps of the packing with friction under a slow
//                           isotropic compression (pair loop and neighbour
//                           rebuilds; parallel_min_particles = 0, i.e. the
//                           threaded path even where the engine's default
//                           would fall back to one thread);
//   neighbor_build/...      NeighborList::build of the packing.
// Every case checks at set-up that 2 threads give the 1-thread result (moduli
// equal, list equal, state after 200 steps within 1e-12) and aborts otherwise.
// Run with OMP_WAIT_POLICY=passive on a shared machine.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/neighbor_list.hpp"
#include "polyelastic/io/lammps_dump.hpp"
#include "polyelastic/probe/linear_response.hpp"
#include "support/packings.hpp"

using namespace polyelastic;

namespace {

std::map<std::string, Voigt6> reference;  // per case, from the first thread count run

void run_cg(benchmark::State& state, const ContactNetwork& net, const std::string& key, int threads) {
  probe::LinearResponseOptions opt;
  opt.solver = probe::LinearSolver::ConjugateGradient;
  opt.rattler_min_contacts = 4;
  opt.threads = threads;
  probe::LinearResponse r;
  for (auto _ : state) {
    r = probe::linear_response(net, opt);
    benchmark::DoNotOptimize(r.voigt.data());
  }
  auto it = reference.find(key);
  if (it == reference.end()) reference[key] = r.voigt;
  else if (it->second != r.voigt) {
    std::fprintf(stderr, "%s: moduli with %d threads differ from the first run\n", key.c_str(), threads);
    std::abort();
  }
  state.counters["threads"] = threads;
  state.counters["dof"] = r.summary.n_dof;
  state.counters["iters"] = r.summary.iterations;
  state.counters["K"] = r.ti.K();
}

dem::Scene scene_of(const io::SpherePacking& p) {
  dem::Scene s;
  s.cell = p.cell;
  for (int i = 0; i < p.size(); ++i) s.particles.add(p.positions[i], p.radii[i], 1.0);
  return s;
}

// The scene of bench/dem_scene.cpp (and bench/in.granular): k_n = 1,
// k_t = 0.8 k_n, mu = 0.3, restitution 0.5, dt = 0.1 tau, skin 0.1 d.
dem::EngineOptions engine_options(int threads) {
  dem::EngineOptions o;
  o.alpha_t = 0.8;
  o.mu = 0.3;
  o.restitution = 0.5;
  o.tangential_damping = 0.5;
  o.dt_fraction = 0.1;
  o.skin = 0.1;
  o.threads = threads;
  o.parallel_min_particles = 0;
  return o;
}

void compress(dem::Engine& e) {
  e.set_velocity_gradient(-1e-6 / e.time_unit() * Eigen::Matrix3d::Identity());
}

void run_engine(benchmark::State& state, const dem::Scene& scene, int threads) {
  dem::Engine eng(scene, engine_options(threads));
  compress(eng);
  const int steps = 100;
  const long builds0 = eng.neighbor_builds();
  for (auto _ : state) {
    eng.run(steps);
    if (eng.failed()) {
      state.SkipWithError(eng.failure().c_str());
      break;
    }
  }
  state.counters["threads"] = threads;
  state.counters["particle_steps_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * steps * eng.n_particles(), benchmark::Counter::kIsRate);
  state.counters["rebuilds"] = static_cast<double>(eng.neighbor_builds() - builds0);
  state.counters["Z"] = 2.0 * eng.n_contacts() / eng.n_particles();
}

void check_engine(const dem::Scene& scene, const std::string& key) {
  dem::Engine a(scene, engine_options(1)), b(scene, engine_options(2));
  compress(a);
  compress(b);
  a.run(200);
  b.run(200);
  double d = 0;
  for (std::size_t k = 0; k < a.particles().x.size(); ++k)
    d = std::max({d, std::abs(a.particles().x[k] - b.particles().x[k]),
                  std::abs(a.particles().v[k] - b.particles().v[k])});
  if (!(d < 1e-12)) {
    std::fprintf(stderr, "%s: state after 200 steps differs by %g between 1 and 2 threads\n", key.c_str(), d);
    std::abort();
  }
}

struct Positions {
  PeriodicCell cell;
  std::vector<double> x, r;
};

Positions positions_of(const io::SpherePacking& p) {
  Positions q{p.cell, {}, p.radii};
  for (const auto& v : p.positions)
    for (int k = 0; k < 3; ++k) q.x.push_back(v[k]);
  dem::wrap_positions(q.cell, q.x.data(), p.size());
  return q;
}

void run_build(benchmark::State& state, const Positions& q, int threads) {
  dem::NeighborList nl;
  const int n = static_cast<int>(q.r.size());
  for (auto _ : state) {
    if (!nl.build(q.cell, q.x.data(), q.r.data(), n, 0.1, threads)) {
      state.SkipWithError(nl.error());
      break;
    }
    benchmark::DoNotOptimize(nl.neighbor());
  }
  state.counters["threads"] = threads;
  state.counters["pairs"] = nl.n_pairs();
}

void check_build(const Positions& q, const std::string& key) {
  dem::NeighborList a, b;
  const int n = static_cast<int>(q.r.size());
  a.build(q.cell, q.x.data(), q.r.data(), n, 0.1, 1);
  b.build(q.cell, q.x.data(), q.r.data(), n, 0.1, 2);
  bool same = a.n_pairs() == b.n_pairs();
  for (int k = 0; same && k < a.n_pairs(); ++k)
    same = a.neighbor()[k] == b.neighbor()[k] && a.image()[k] == b.image()[k];
  for (int i = 0; same && i <= n; ++i) same = a.start()[i] == b.start()[i];
  if (!same) {
    std::fprintf(stderr, "%s: neighbour list with 2 threads differs from 1 thread\n", key.c_str());
    std::abort();
  }
}

template <class F>
void add(const std::string& name, F f) {
  benchmark::RegisterBenchmark(name.c_str(), f)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime()->UseRealTime();
}

}  // namespace

int main(int argc, char** argv) {
  bench::for_each_packing([](const io::SpherePacking& packing) {
    const std::string n = "N" + std::to_string(packing.size());
    for (double alpha : {0.8, 0.0}) {
      io::SphereNetworkOptions o;
      o.alpha_t = alpha;
      const ContactNetwork net = io::sphere_network(packing, o);
      const std::string key = "linear_response_cg/" + n + (alpha > 0 ? "/frictional" : "/frictionless");
      for (int threads : {1, 2})
        add(key + "/threads:" + std::to_string(threads),
            [net, key, threads](benchmark::State& st) { run_cg(st, net, key, threads); });
    }
    const dem::Scene scene = scene_of(packing);
    check_engine(scene, "engine/" + n);
    for (int threads : {1, 2})
      add("engine/" + n + "/threads:" + std::to_string(threads),
          [scene, threads](benchmark::State& st) { run_engine(st, scene, threads); });
    const Positions q = positions_of(packing);
    check_build(q, "neighbor_build/" + n);
    for (int threads : {1, 2})
      add("neighbor_build/" + n + "/threads:" + std::to_string(threads),
          [q, threads](benchmark::State& st) { run_build(st, q, threads); });
  });
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
