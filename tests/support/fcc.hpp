#pragma once
// FCC crystal of n^3 cubic cells of equal spheres of diameter 1 with nearest
// neighbours at `spacing` d (< 1: every sphere has 12 equal overlaps, and by
// symmetry every net force is zero). Used by the engine, FIRE and triaxial
// tests, whose closed forms are the crystal's contact sums.
#include <cmath>

#include <Eigen/Core>

#include "polyelastic/dem/particles.hpp"

namespace polyelastic::test {

inline dem::Scene fcc_crystal(int n, double spacing) {
  const double a = std::sqrt(2.0) * spacing;
  dem::Scene s;
  s.cell = PeriodicCell::cubic(n * a);
  const double basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  for (int x = 0; x < n; ++x)
    for (int y = 0; y < n; ++y)
      for (int z = 0; z < n; ++z)
        for (const auto& b : basis)
          s.particles.add(a * Eigen::Vector3d(x + b[0] + 0.25, y + b[1] + 0.25, z + b[2] + 0.25), 0.5, 1.0);
  return s;
}

}  // namespace polyelastic::test
