#pragma once
// Writing sphere packings for LAMMPS (and LIGGGHTS): a text dump that LAMMPS'
// read_dump and polyelastic's read_lammps_dump read back, and a data file for
// read_data with atom_style sphere. Numbers are written with %.17g so that a
// round trip through either file is exact (docs/formats.md "Writing LAMMPS files").
//
// LAMMPS' cell is (a, b, c) = ((lx,0,0), (xy,ly,0), (xz,yz,lz)): the cell
// matrix h (columns a, b, c) must be upper triangular with a positive
// diagonal. Dumps of a triclinic cell carry the bounding box of the cell, as
// LAMMPS writes it; data files carry xlo xhi ... and the tilt factors.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "polyelastic/io/lammps_dump.hpp"

namespace polyelastic::io {

struct LammpsWriteOptions {
  /// Per-atom mass density for the data file (LAMMPS atom_style sphere takes
  /// diameter and density); polyelastic's rho = 1 by default.
  double density = 1.0;
  /// Dump: write the diameter column instead of the radius (LIGGGHTS dumps
  /// usually carry radius; both are read back).
  bool diameter = false;
  /// Optional velocities, one per atom (dump: vx vy vz columns; data file:
  /// a Velocities section).
  std::vector<Eigen::Vector3d> velocities;
  void validate() const;  ///< throws ConfigError
};

/// Text of one dump snapshot: ITEM: TIMESTEP / NUMBER OF ATOMS / BOX BOUNDS
/// (pp pp pp, or xy xz yz pp pp pp) / ATOMS id type x y z radius|diameter
/// [vx vy vz]. Positions are written as origin + position. Types default to 1.
/// Throws ConfigError for a cell LAMMPS cannot represent (not upper
/// triangular) or inconsistent sizes.
std::string format_lammps_dump(const SpherePacking& p, const LammpsWriteOptions& opt = {});
/// Text of a data file for `atom_style sphere` (Atoms: id type diameter density x y z).
std::string format_lammps_data(const SpherePacking& p, const LammpsWriteOptions& opt = {});
/// Atomic writes of the above (nothing partial is left on failure).
void write_lammps_dump(const std::string& path, const SpherePacking& p, const LammpsWriteOptions& opt = {});
void write_lammps_data(const std::string& path, const SpherePacking& p, const LammpsWriteOptions& opt = {});

}  // namespace polyelastic::io
