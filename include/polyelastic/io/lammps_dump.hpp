#pragma once
// LAMMPS text dumps of sphere packings (DESIGN.md "File formats"; docs/formats.md),
// and the contact network of a sphere packing (contacts = overlapping pairs).
//
// Accepted dump (one or more snapshots; the LAST complete one is read):
//   ITEM: TIMESTEP            <integer>
//   ITEM: NUMBER OF ATOMS     <N>
//   ITEM: BOX BOUNDS pp pp pp                 3 lines "lo hi"  (orthogonal), or
//   ITEM: BOX BOUNDS xy xz yz pp pp pp        3 lines "lo hi tilt" (triclinic,
//                                             LAMMPS bounding-box convention)
//   ITEM: ATOMS <columns>     N lines
// Columns in any order, extra columns ignored: id (required), type (optional),
// x y z (or unwrapped xu yu zu, or scaled xs ys zs / xsu ysu zsu), and radius
// or diameter. Other ITEM sections (UNITS, TIME) are skipped. Every boundary
// must be periodic (pp). Errors are InputError with file and line.
#include <iosfwd>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "polyelastic/geometry/periodic_cell.hpp"
#include "polyelastic/micro/contact_network.hpp"

namespace polyelastic::io {

struct SpherePacking {
  std::string source;                    ///< file name (for messages)
  long long timestep = 0;
  bool triclinic = false;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  ///< (xlo, ylo, zlo) of the cell
  PeriodicCell cell;                     ///< columns a, b, c (LAMMPS: a = (lx,0,0), b = (xy,ly,0), c = (xz,yz,lz))
  std::vector<long long> ids;
  std::vector<int> types;
  std::vector<Eigen::Vector3d> positions;  ///< relative to origin, wrapped into the cell
  std::vector<double> radii;

  int size() const { return static_cast<int>(positions.size()); }
};

/// Reads the last snapshot of a LAMMPS text dump. Throws InputError (file:line: what).
SpherePacking read_lammps_dump(const std::string& path);
/// Same from a stream; `name` is used in messages.
SpherePacking parse_lammps_dump(std::istream& in, const std::string& name);

struct SphereNetworkOptions {
  double kn = 1.0;        ///< normal stiffness k_n at every contact
  double alpha_t = 0.8;   ///< k_t = alpha_t k_n (0: frictionless linear response)
  /// The packing is frictional: selects the rattler rule of micro::analyze
  /// (fewer than 2 contacts instead of 4). No contact is marked sliding: a
  /// sphere dump carries no tangential contact state.
  bool frictional = false;
  /// Pair searches use a cell grid above this many particles (brute force below).
  int grid_threshold = 500;

  void validate() const;  ///< throws ConfigError
};

/// Contact network of spheres: every overlapping pair (|l| < r_i + r_j, l the
/// minimum image from i to j) is one contact point in the middle of the
/// overlap, normal l/|l|, lever arms (r_i - delta/2) n and -(r_j - delta/2) n,
/// stiffness k_n, k_t = alpha_t k_n, force k_n delta n (the linear spring of
/// Eq. 1 at rest, so micro::analyze sees force-bearing contacts). Rotations are
/// included when alpha_t > 0. Throws ConfigError when 2 r_max exceeds half the
/// smallest cell width (minimum image would be ambiguous).
ContactNetwork sphere_network(const PeriodicCell& cell, const std::vector<Eigen::Vector3d>& x,
                              const std::vector<double>& radii, const SphereNetworkOptions& opt);
inline ContactNetwork sphere_network(const SpherePacking& p, const SphereNetworkOptions& opt) {
  return sphere_network(p.cell, p.positions, p.radii, opt);
}

}  // namespace polyelastic::io
