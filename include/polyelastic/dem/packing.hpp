#pragma once
// Moduli of a packing file of either kind (the `moduli` command): a project
// snapshot (first line 'polyelastic-snapshot', docs/formats.md) or a LAMMPS
// text dump of spheres. A snapshot is loaded into the DEM engine, whose frozen
// contact network (with the tangential stiffness and sliding state of each
// contact) goes to the static linear response; --method probe|both also runs
// the dynamic strain probes (strain_probe.hpp) on it. A LAMMPS dump supports
// the linear response only.
#include <optional>
#include <string>

#include "polyelastic/dem/strain_probe.hpp"
#include "polyelastic/probe/packing_moduli.hpp"

namespace polyelastic::dem {

/// True if the file starts with the snapshot magic line.
bool is_snapshot_file(const std::string& path);

struct MeasuredPacking {
  probe::PackingModuli moduli;             ///< linear response (method linear, both)
  std::optional<StrainProbeResult> probe;  ///< dynamic probes (method probe, both)
  bool snapshot = false;
};

/// Measures the packing. For a snapshot, k_n and alpha_t are taken from its
/// metadata unless given (> 0 / >= 0 in opt.contacts when `override_contacts`),
/// mu from the metadata unless mu >= 0 is given (friction decides the
/// tangential stiffness, rotations and the rattler rule; switching it on in a
/// frictionless snapshot makes every contact stick with zero history).
/// Throws InputError / ConfigError / NumericalError as packing_moduli().
MeasuredPacking measure_packing(const std::string& path, const probe::PackingModuliOptions& opt,
                                const StrainProbeOptions& probe_opt, bool override_contacts,
                                double mu = -1);

}  // namespace polyelastic::dem
