#pragma once
// The frozen contact network of a packing: what the microstructure analysis
// (micro/) and the linear-response moduli (probe/) need, independent of how it
// was produced (the DEM engine, a LAMMPS dump, a user's own data).
//
// Every interaction is a list of point contacts. A sphere pair has one point;
// a polyhedron pair has one point per sub-element contact (vertex-face,
// edge-edge), so that face-face and edge-face contacts appear as 3+ and 2
// points of the same particle pair (paper Sect. 2, Fig. 1).
#include <vector>

#include <Eigen/Core>

#include "polyelastic/geometry/periodic_cell.hpp"

namespace polyelastic {

struct ContactPoint {
  int i = -1, j = -1;           ///< particle indices (any order)
  Eigen::Vector3d branch;       ///< minimum-image vector from the centre of i to the centre of j
  Eigen::Vector3d normal;       ///< unit contact normal, pointing from i towards j
  Eigen::Vector3d ri;           ///< from the centre of i to the contact point
  Eigen::Vector3d rj;           ///< from the centre of j to the contact point
  double overlap = 0;           ///< > 0 when the surfaces overlap (-delta_n of Eq. 1)
  Eigen::Vector3d force = Eigen::Vector3d::Zero();  ///< force exerted by i on j
  double kn = 1, kt = 0;        ///< normal and tangential stiffness at this point
  bool sliding = false;         ///< at the Coulomb limit |f_t| = mu f_n
};

struct ContactNetwork {
  PeriodicCell cell;
  std::vector<Eigen::Vector3d> positions;  ///< particle centres (centres of mass)
  std::vector<double> volumes;             ///< particle volumes (solid fraction)
  std::vector<ContactPoint> points;        ///< all contact points, any order
  /// Particles with rotational degrees of freedom that matter: false only for
  /// frictionless spheres, whose rotations are free (3 dof per particle).
  bool rotations = true;
  bool frictional = true;                  ///< mu > 0 (selects the rattler rule)
  double mean_diameter = 1;                ///< d of DESIGN.md: E* = k_n / d

  int n_particles() const { return static_cast<int>(positions.size()); }
};

}  // namespace polyelastic
