// Speed of `invert` (issue 2 aim: >= 1e4 inversions per second on one core):
// 1e4 synthetic measurements from the paper's dodecahedra parameters, six
// moduli with 1 % noise and Phi each, inverted with linearized uncertainty.
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>

#include "polyelastic/inverse/inverse.hpp"
#include "polyelastic/inverse/measurements.hpp"
#include "polyelastic/inverse/output.hpp"

using namespace polyelastic;

namespace {

constexpr int kCount = 10000;

Calibration dodecahedra(bool with_covariance) {
  Calibration c;  // paper Table 1, "Simulation (dodecahedra)"
  c.shape = "dodecahedron";
  c.alpha_t = 0.8;
  c.params.n = -0.378;
  c.params.m = 0.145;
  c.params.r = TIModuli{2.617, 2.542, 0.225, 0.213, 1.132, 1.234};
  c.params.s = TIModuli{4.151, -3.258, 0.387, 0.100, -1.694, 0.500};
  if (with_covariance) {
    // 1 % relative standard errors, uncorrelated: the cost does not depend on the values.
    ParameterVector sd = 0.01 * c.params.to_vector().cwiseAbs();
    c.covariance = Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>(sd.cwiseAbs2().asDiagonal());
  }
  return c;
}

std::vector<Measurement> synthetic(const ModelParameters& p) {
  std::unique_ptr<gsl_rng, void (*)(gsl_rng*)> rng(gsl_rng_alloc(gsl_rng_mt19937), gsl_rng_free);
  gsl_rng_set(rng.get(), 1);
  std::vector<Measurement> ms(kCount);
  for (int j = 0; j < kCount; ++j) {
    const double x = gsl_ran_flat(rng.get(), 4, 8), a = gsl_ran_flat(rng.get(), 0, 0.4);
    Measurement& m = ms[j];
    m.id = "m" + std::to_string(j);
    for (std::size_t i = 0; i < kNumTIModuli; ++i) {
      const auto id = static_cast<Modulus>(i);
      m.set(id, p.modulus(id, x, a, 0.0) * (1 + 0.01 * gsl_ran_gaussian(rng.get(), 1.0)));
    }
    m.phi = gsl_ran_flat(rng.get(), 0.55, 0.65);
    m.sigma_phi = 0.005;
  }
  return ms;
}

void run(benchmark::State& state, bool with_covariance) {
  const Calibration cal = dodecahedra(with_covariance);
  const Inverter inv(cal, InverseOptions{});
  const auto ms = synthetic(cal.params);
  for (auto _ : state) {
    auto res = inv.invert(ms);
    benchmark::DoNotOptimize(res.data());
  }
  state.SetItemsProcessed(state.iterations() * kCount);
}

}  // namespace

// The library call: 1e4 inversions, linearized uncertainty, published calibration (no covariance).
static void BM_Invert1e4_Linearized(benchmark::State& s) { run(s, false); }
BENCHMARK(BM_Invert1e4_Linearized)->Unit(benchmark::kMillisecond);

// Same with a calibration covariance propagated (V = D + J_p Sigma_p J_p^T, effective-variance iterations).
static void BM_Invert1e4_LinearizedCalibrationCovariance(benchmark::State& s) { run(s, true); }
BENCHMARK(BM_Invert1e4_LinearizedCalibrationCovariance)->Unit(benchmark::kMillisecond);

// The whole `invert` job minus disk: parse a 1e4-row measured-moduli CSV, invert, format the result CSV.
static void BM_InvertJob1e4_CsvInCsvOut(benchmark::State& state) {
  const Calibration cal = dodecahedra(false);
  const auto ms = synthetic(cal.params);
  std::string text = "id,C11,C22,C12,C23,C44,C55,phi,sigma_phi\n";
  char buf[64];
  for (const auto& m : ms) {
    text += m.id;
    for (std::size_t i = 0; i < kNumTIModuli; ++i) {
      std::snprintf(buf, sizeof buf, ",%.8g", m.value[i]);
      text += buf;
    }
    std::snprintf(buf, sizeof buf, ",%.6g,%.6g\n", m.phi, m.sigma_phi);
    text += buf;
  }
  const Inverter inv(cal, InverseOptions{});
  for (auto _ : state) {
    const auto parsed = parse_measurements(text, "bench.csv");
    const std::string out = results_to_csv(inv.invert(parsed));
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * kCount);
}
BENCHMARK(BM_InvertJob1e4_CsvInCsvOut)->Unit(benchmark::kMillisecond);

// Monte-Carlo with 1000 resamples, for scale (per measurement, 100 measurements).
static void BM_Invert100_MonteCarlo1000(benchmark::State& state) {
  const Calibration cal = dodecahedra(true);
  InverseOptions o;
  o.monte_carlo_samples = 1000;
  const Inverter inv(cal, o);
  auto ms = synthetic(cal.params);
  ms.resize(100);
  for (auto _ : state) {
    auto res = inv.invert(ms);
    benchmark::DoNotOptimize(res.data());
  }
  state.SetItemsProcessed(state.iterations() * 100);
}
BENCHMARK(BM_Invert100_MonteCarlo1000)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
