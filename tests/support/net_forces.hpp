#pragma once
// Net contact force on every particle of a frozen network, and the mean
// contact-point force: the two sides of the unbalanced-force ratio that the
// static criterion uses (dem::Engine::unbalanced_force_ratio), here for a
// network read from a file, to check that it is a balanced state.
#include <vector>

#include <Eigen/Core>

#include "polyelastic/micro/contact_network.hpp"

namespace polyelastic::test {

struct NetForces {
  std::vector<Eigen::Vector3d> total;  ///< per particle: sum of the forces of its contact points on it
  double mean_contact_force = 0;       ///< mean |f| over the contact points
};

inline NetForces net_forces(const ContactNetwork& net) {
  NetForces r;
  r.total.assign(net.n_particles(), Eigen::Vector3d::Zero());
  for (const auto& c : net.points) {  // c.force is exerted by i on j
    r.total[c.j] += c.force;
    r.total[c.i] -= c.force;
    r.mean_contact_force += c.force.norm();
  }
  if (!net.points.empty()) r.mean_contact_force /= net.points.size();
  return r;
}

}  // namespace polyelastic::test
