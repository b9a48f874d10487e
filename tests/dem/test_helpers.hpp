#pragma once
#include <random>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/protocol.hpp"

namespace polyelastic::dem::testing {

/// A gas with random velocities (and spins), for dynamics tests.
inline Scene agitated_gas(int n, double phi, double w, std::uint64_t seed, double vmax) {
  Scene s = random_gas(n, phi, w, seed);
  std::mt19937_64 rng(seed + 17);
  std::uniform_real_distribution<double> u(-vmax, vmax);
  for (double& v : s.particles.v) v = u(rng);
  for (double& v : s.particles.w) v = u(rng);
  return s;
}

inline Eigen::Vector3d momentum(const Engine& e) {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  const auto& q = e.particles();
  for (int i = 0; i < q.size(); ++i)
    for (int k = 0; k < 3; ++k) p[k] += q.mass[i] * q.v[3 * i + k];
  return p;
}

}  // namespace polyelastic::dem::testing
