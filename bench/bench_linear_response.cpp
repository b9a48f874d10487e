// Time of the static linear response (probe/linear_response.hpp) on LAMMPS
// packings given at run time (they are made by scripts/bench-linear-response.sh,
// not committed): POLYELASTIC_BENCH_PACKINGS="a.dump,b.dump" (bench/support/packings.hpp).
// For each packing: LDLT and CG, frictional (alpha_t = 0.8, rotations) and
// frictionless (alpha_t = 0, translations only) responses.
#include <benchmark/benchmark.h>

#include <string>

#include "polyelastic/io/lammps_dump.hpp"
#include "polyelastic/probe/linear_response.hpp"
#include "support/packings.hpp"

using namespace polyelastic;

namespace {

void run(benchmark::State& state, const ContactNetwork& net, probe::LinearSolver solver) {
  probe::LinearResponseOptions opt;
  opt.solver = solver;
  opt.rattler_min_contacts = 4;  // frictionless-made packings: the micro::analyze rule
  probe::LinearResponse r;
  for (auto _ : state) {
    r = probe::linear_response(net, opt);
    benchmark::DoNotOptimize(r.voigt.data());
  }
  const auto& s = r.summary;
  state.counters["N"] = net.n_particles();
  state.counters["dof"] = s.n_dof;
  state.counters["iters"] = s.iterations;
  state.counters["assemble_s"] = s.seconds_assemble;
  state.counters["solve_s"] = s.seconds_solve;
  state.counters["K"] = r.ti.K();
  state.counters["C44"] = r.ti.C44;
}

}  // namespace

int main(int argc, char** argv) {
  bench::for_each_packing([](const io::SpherePacking& packing) {
    for (double alpha : {0.8, 0.0}) {
      io::SphereNetworkOptions o;
      o.alpha_t = alpha;
      const ContactNetwork net = io::sphere_network(packing, o);
      const std::string base = "linear_response/N" + std::to_string(packing.size()) +
                               (alpha > 0 ? "/frictional" : "/frictionless");
      for (auto solver : {probe::LinearSolver::SimplicialLDLT, probe::LinearSolver::ConjugateGradient,
                          probe::LinearSolver::ConjugateGradientIC})
        benchmark::RegisterBenchmark((base + "/" + probe::name(solver)).c_str(),
                                     [net, solver](benchmark::State& st) { run(st, net, solver); })
            ->Unit(benchmark::kMillisecond)
            ->MeasureProcessCPUTime()
            ->UseRealTime();
    }
  });
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
