// OpenMP speed-up of the static linear response (conjugate gradient, six
// right-hand sides solved in parallel): 1 vs 2 threads on LAMMPS packings
// given at run time, POLYELASTIC_BENCH_PACKINGS="a.dump,b.dump". Results are
// checked equal across thread counts (the run aborts otherwise).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <sstream>
#include <string>

#include "polyelastic/io/lammps_dump.hpp"
#include "polyelastic/probe/linear_response.hpp"

using namespace polyelastic;

namespace {

std::map<std::string, Voigt6> reference;  // per case, from the first thread count run

void run(benchmark::State& state, const ContactNetwork& net, const std::string& key, int threads) {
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
  state.counters["solve_s"] = r.summary.seconds_solve;
  state.counters["assemble_s"] = r.summary.seconds_assemble;
  state.counters["K"] = r.ti.K();
}

}  // namespace

int main(int argc, char** argv) {
  const char* env = std::getenv("POLYELASTIC_BENCH_PACKINGS");
  std::stringstream list(env ? env : "");
  std::string path;
  while (std::getline(list, path, ',')) {
    if (path.empty()) continue;
    const auto packing = io::read_lammps_dump(path);
    for (double alpha : {0.8, 0.0}) {
      io::SphereNetworkOptions o;
      o.alpha_t = alpha;
      const ContactNetwork net = io::sphere_network(packing, o);
      const std::string key = "linear_response_cg/N" + std::to_string(packing.size()) +
                              (alpha > 0 ? "/frictional" : "/frictionless");
      for (int threads : {1, 2})
        benchmark::RegisterBenchmark((key + "/threads:" + std::to_string(threads)).c_str(),
                                     [net, key, threads](benchmark::State& st) { run(st, net, key, threads); })
            ->Unit(benchmark::kMillisecond)
            ->MeasureProcessCPUTime()
            ->UseRealTime();
    }
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
