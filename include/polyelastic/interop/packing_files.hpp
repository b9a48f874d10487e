#pragma once
// Sphere packings between polyelastic's snapshot and LAMMPS / LIGGGHTS files,
// so that a packing can go LAMMPS -> polyelastic -> LAMMPS (issue 7,
// docs/formats.md "Converting packings").
//
// Lengths are kept as they are: polyelastic's unit of length is the mean
// diameter d, so a LAMMPS packing should be in units of its mean diameter
// (the engine reads d off the radii in any case; E* = k_n / d).
#include <string>

#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/io/lammps_dump.hpp"
#include "polyelastic/io/lammps_write.hpp"

namespace polyelastic::interop {

struct ImportOptions {
  double density = 1.0;  ///< particle density rho for the masses (LAMMPS dumps carry none)
  void validate() const; ///< throws ConfigError
};

/// A sphere scene at rest from a LAMMPS packing: atoms ordered by id (the
/// snapshot's particle k is the k-th smallest id), velocities zero (forces
/// are recomputed by the engine). Metadata: protocol "imported", source,
/// lammps_timestep, density, origin (xlo ylo zlo, restored on export).
/// Throws ConfigError for duplicate ids or an empty packing.
dem::Snapshot snapshot_from_packing(const io::SpherePacking& p, const ImportOptions& opt = {});

/// The packing of a sphere snapshot: ids 1..N in particle order, type 1,
/// positions wrapped into the cell, origin from the metadata (else 0).
io::SpherePacking packing_from_snapshot(const dem::Snapshot& s, const std::string& source = "");

/// Reads a polyelastic snapshot (first line 'polyelastic-snapshot') or a
/// LAMMPS/LIGGGHTS text dump (anything else) as a snapshot.
dem::Snapshot read_any_packing(const std::string& path, const ImportOptions& opt = {});

enum class PackingFormat { Snapshot, LammpsDump, LammpsData };
/// "snapshot" | "lammps-dump" | "lammps-data"; throws ConfigError otherwise.
PackingFormat packing_format_from_name(const std::string& name);

struct ConvertSummary {
  int n_particles = 0;
  std::string input_kind;   ///< "snapshot" or "lammps-dump"
  std::string output;
};

/// Reads `in` (snapshot or dump) and writes it atomically to `out` in `format`.
ConvertSummary convert_packing(const std::string& in, const std::string& out, PackingFormat format,
                               const ImportOptions& opt = {}, const io::LammpsWriteOptions& wopt = {});

}  // namespace polyelastic::interop
