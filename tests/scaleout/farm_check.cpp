// farm_check DIR N_RUNS EXPECTED_RANKS: every rank does its runs of the farm
// (each writes DIR/run-K.txt: K, a value computed from K alone, the rank);
// rank 0 then "fits": it reads every run file, checks that each run was done
// once by the rank round-robin assigns it, and writes DIR/result.txt with the
// sum of the values, which must equal the serial sum. Exit status 0 on success.
// Run by ctest as `mpirun --oversubscribe -np 2 farm_check ...` (MPI builds)
// and without mpirun (one rank), so both give the same result.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "polyelastic/farm/farm.hpp"

namespace {

// A deterministic "simulation" of run k (stands in for a seeded DEM run).
double value_of(int k) {
  double x = 0.5 + k;
  for (int i = 0; i < 1000; ++i) x = std::fmod(3.9 * x * (1 - x / (k + 2.0)) + 0.1, k + 2.0);
  return x;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: farm_check DIR N_RUNS EXPECTED_RANKS\n");
    return 2;
  }
  const std::string dir = argv[1];
  const int n = std::stoi(argv[2]), expected = std::stoi(argv[3]);
  auto group = polyelastic::farm::world_group(&argc, &argv);
  if (group->rank() == 0) std::filesystem::create_directories(dir);
  group->barrier_any(false);  // the folder exists before anyone writes
  bool ok = true;
  const auto s = polyelastic::farm::farm(
      *group, n,
      [&](int k) {
        std::ofstream f(dir + "/run-" + std::to_string(k) + ".txt");
        char b[64];
        std::snprintf(b, sizeof b, "%.17g", value_of(k));
        f << k << " " << b << " " << group->rank() << "\n";
      },
      [&] {
        double sum = 0, serial = 0;
        for (int k = 0; k < n; ++k) {
          std::ifstream f(dir + "/run-" + std::to_string(k) + ".txt");
          int kk = -1, rank = -1;
          double v = NAN;
          if (!(f >> kk >> v >> rank) || kk != k || rank != k % group->size()) {
            std::fprintf(stderr, "run %d: missing or done by the wrong rank (%d)\n", k, rank);
            ok = false;
          }
          sum += v;
          serial += value_of(k);
        }
        std::ofstream(dir + "/result.txt") << sum << "\n";
        if (sum != serial) {
          std::fprintf(stderr, "sum %.17g differs from the serial %.17g\n", sum, serial);
          ok = false;
        }
      });
  std::printf("rank %d of %d (%s): %zu runs%s\n", s.rank, s.size, group->kind().c_str(), s.runs.size(),
              s.finished ? ", fitted" : "");
  if (s.size != expected) {
    std::fprintf(stderr, "expected %d ranks, got %d (%s)\n", expected, s.size, group->kind().c_str());
    return 1;
  }
  if (s.any_failed || (s.rank == 0 && !s.finished)) return 1;
  return ok ? 0 : 1;
}
