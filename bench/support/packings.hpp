#pragma once
// The packings a benchmark runs on, given at run time (they are not built
// into the programs): POLYELASTIC_BENCH_PACKINGS="a.dump,b.dump", LAMMPS text
// dumps of spheres (e.g. data/packings/isotropic-N1000-1.dump). With
// POLYELASTIC_BENCH_REPLICATE=K each packing is also used replicated K x K x K
// (a periodic packing stays a periodic packing: N = 8000 from N = 1000, K = 2).
// Used by bench_linear_response and bench_scaleout.
#include <cstdlib>
#include <sstream>
#include <string>

#include "polyelastic/io/lammps_dump.hpp"

namespace polyelastic::bench {

/// The packing replicated k times along each cell vector (ids renumbered).
inline io::SpherePacking replicate(const io::SpherePacking& p, int k) {
  io::SpherePacking r = p;
  r.source = p.source + " x" + std::to_string(k * k * k);
  r.cell = PeriodicCell(p.cell.h() * static_cast<double>(k));
  r.ids.clear();
  r.types.clear();
  r.positions.clear();
  r.radii.clear();
  for (int a = 0; a < k; ++a)
    for (int b = 0; b < k; ++b)
      for (int c = 0; c < k; ++c) {
        const Eigen::Vector3d shift = p.cell.h() * Eigen::Vector3d(a, b, c);
        for (int i = 0; i < p.size(); ++i) {
          r.ids.push_back(static_cast<long long>(r.positions.size()) + 1);
          r.types.push_back(p.types.empty() ? 1 : p.types[i]);
          r.positions.push_back(p.positions[i] + shift);
          r.radii.push_back(p.radii[i]);
        }
      }
  return r;
}

/// Calls fn(packing) for every packing of POLYELASTIC_BENCH_PACKINGS (and its
/// replica, see above), in the order given.
template <class Fn>
void for_each_packing(Fn&& fn) {
  const char* env = std::getenv("POLYELASTIC_BENCH_PACKINGS");
  const char* rep = std::getenv("POLYELASTIC_BENCH_REPLICATE");
  const int k = rep ? std::atoi(rep) : 1;
  std::stringstream list(env ? env : "");
  std::string path;
  while (std::getline(list, path, ',')) {
    if (path.empty()) continue;
    const io::SpherePacking packing = io::read_lammps_dump(path);
    fn(packing);
    if (k > 1) fn(replicate(packing, k));
  }
}

}  // namespace polyelastic::bench
