#pragma once
// A few sphero-polyhedra with random orientations, velocities and spins in a
// small periodic cell, for the undamped energy tests of tests/dem and the
// transition diagnostic scripts/diag/transitions.cpp.
#include <cmath>
#include <cstdint>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "polyelastic/dem/particles.hpp"

namespace polyelastic::test {

inline dem::Scene tumbling_cluster(const std::string& shape, int n, double cell, std::uint64_t seed,
                                  double rounding = 0.05) {
  // A few polyhedra with random orientations, velocities and spins in a small
  // periodic cell: they collide many times, tumbling.
  dem::Scene s;
  s.shape = shape;
  s.rounding = rounding;
  s.cell = PeriodicCell::cubic(cell);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, 1);
  const int side = static_cast<int>(std::ceil(std::cbrt(double(n))));
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d x((i % side + 0.5) * cell / side, ((i / side) % side + 0.5) * cell / side,
                            (i / side / side + 0.5) * cell / side);
    s.particles.add(x, 0.5, 1.0);
    for (int k = 0; k < 3; ++k) s.particles.v[3 * i + k] = 0.05 * u(rng);
    for (int k = 0; k < 3; ++k) s.particles.w[3 * i + k] = 0.1 * u(rng);
    Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
    q.normalize();
    for (double c : {q.w(), q.x(), q.y(), q.z()}) s.particles.q.push_back(c);
  }
  return s;
}

}  // namespace polyelastic::test
