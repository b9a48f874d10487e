#pragma once
// Particle state as structure of arrays: one contiguous array per quantity
// (3-vectors stored x0 y0 z0 x1 y1 z1 ...), so that the integrator streams
// through memory and the pair loop gathers only what it needs.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "polyelastic/geometry/contact_normal.hpp"
#include "polyelastic/geometry/periodic_cell.hpp"

namespace polyelastic::dem {

struct SphereParticles {
  std::vector<double> x;      ///< centres (Cartesian; unwrapped between neighbour rebuilds)
  std::vector<double> v;      ///< velocities relative to the affine flow L x (peculiar)
  std::vector<double> w;      ///< angular velocities (kept for every scene; integrated only with friction)
  std::vector<double> radius;
  std::vector<double> mass;   ///< rho 4/3 pi R^3 (polyhedra: rho x shape volume)
  /// Polyhedral scenes only (empty for spheres): orientation quaternions body
  /// -> world, 4n as w x y z, and the world-frame angular momentum, 3n, which
  /// is the integrated rotational variable (w is derived from it through the
  /// body-frame inertia tensor). For polyhedra `radius` holds the bounding
  /// radius (circumradius of the core + r_s), used by the neighbour list.
  std::vector<double> q;
  std::vector<double> angmom;

  int size() const { return static_cast<int>(radius.size()); }
  /// Appends one sphere at rest.
  void add(const Eigen::Vector3d& centre, double r, double density) {
    for (int k = 0; k < 3; ++k) {
      x.push_back(centre[k]);
      v.push_back(0.0);
      w.push_back(0.0);
    }
    radius.push_back(r);
    mass.push_back(density * 4.0 / 3.0 * M_PI * r * r * r);
  }
  void resize(int n) {
    x.assign(3 * n, 0.0); v.assign(3 * n, 0.0); w.assign(3 * n, 0.0);
    radius.assign(n, 0.0); mass.assign(n, 0.0);
  }
  bool oriented() const { return !q.empty(); }
};

/// Tangential history of one contact point, keyed by (i, j, feature) with i < j.
struct ContactRecord {
  int i = -1, j = -1;
  std::uint64_t feature = 0;  ///< 0 for spheres; FeaturePair::key() (as seen from i = A) for polyhedra
  Eigen::Vector3d history = Eigen::Vector3d::Zero();  ///< xi of Eq. 2 (j relative to i)
  Eigen::Vector3d force = Eigen::Vector3d::Zero();    ///< force of i on j (informative)
};

/// Everything needed to resume a run: saved and loaded by snapshot.hpp.
struct Scene {
  /// Particle shape: "sphere" (or empty), or a polyhedron by shape_by_name()
  /// argument (a name in data/shapes or a vertex file path), one per scene.
  /// Polyhedra are sphero-polyhedra with rounding radius `rounding` (in units
  /// of the equal-volume diameter d = 1, core sized by PreserveVolume).
  std::string shape = "sphere";
  double rounding = 0;
  /// Polyhedra: one normal per sub-element point or per particle pair
  /// (geometry/polyhedron_contact.hpp, ContactNormal: the physics of the choice).
  ContactNormal contact_normal = ContactNormal::PerPoint;
  /// Polyhedra: points of one pair closer than this (in d) share their spring
  /// (apply_point_merge, geometry/polyhedron_contact.hpp: why, and the price);
  /// 0 = none, the paper's one spring per point.
  double merge_length = 0;
  bool polyhedral() const { return !(shape.empty() || shape == "sphere"); }
  PeriodicCell cell;
  SphereParticles particles;
  Eigen::Matrix3d velocity_gradient = Eigen::Matrix3d::Zero();  ///< L, code time units
  double time = 0;          ///< code time units (sqrt(rho d^3 / k_n) with rho = d = k_n = 1)
  std::int64_t steps = 0;
  std::vector<ContactRecord> contacts;  ///< every contact: key, history (frictional only), force
  /// Contact force and torque on each particle from the last evaluation (3n
  /// each; empty: recompute). Velocity Verlet's first half kick of the next
  /// step uses them, and they depend on the half-step velocities of the
  /// damping terms, so a resumed run needs them to continue exactly.
  std::vector<double> force, torque;
};

}  // namespace polyelastic::dem
