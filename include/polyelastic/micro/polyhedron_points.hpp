#pragma once
// Contact points of one sphero-polyhedron pair (geometry/polyhedron_contact.hpp)
// as entries of the frozen ContactNetwork, so that micro::analyze classifies
// the pair by its points: 1 simple, collinear double (edge-face), >= 3
// non-collinear triple (face-face) (paper Sect. 2, Eq. 12).
//
// Header only and in micro/ because micro depends on geometry, not the
// other way round.
#include <vector>

#include <Eigen/Core>

#include "polyelastic/geometry/polyhedron_contact.hpp"
#include "polyelastic/micro/contact_network.hpp"

namespace polyelastic {

/// Appends one ContactPoint per contact of particles i (A) and j (B).
/// branch: minimum-image vector from the centre of i to the centre of j.
/// The force is the elastic normal force of Eq. 1 at rest, k_n x overlap
/// along the normal (force of i on j); an engine with damping or friction
/// overwrites it with its own.
inline void append_contact_points(int i, int j, const Eigen::Vector3d& branch,
                                  const std::vector<ContactFeature>& contacts,
                                  std::vector<ContactPoint>& out, double kn = 1.0, double kt = 0.0) {
  for (const ContactFeature& c : contacts) {
    ContactPoint p;
    p.i = i;
    p.j = j;
    p.branch = branch;
    p.normal = c.normal;
    p.ri = c.lever_a;
    p.rj = c.lever_b;
    p.overlap = c.overlap;
    p.force = kn * c.overlap * c.normal;
    p.kn = kn;
    p.kt = kt;
    out.push_back(p);
  }
}

}  // namespace polyelastic
