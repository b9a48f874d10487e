#pragma once
// Elastic moduli of a sphere packing read from a file (the `moduli` command):
// LAMMPS text dump -> contact network of the overlapping pairs -> microstructure
// (micro::analyze) and static linear response (linear_response.hpp), moduli
// normalized by E* = k_n / d (DESIGN.md conventions; d the mean diameter).
#include <string>

#include "polyelastic/io/lammps_dump.hpp"
#include "polyelastic/micro/microstructure.hpp"
#include "polyelastic/probe/linear_response.hpp"

namespace polyelastic::probe {

enum class ModuliMethod { Linear, Probe, Both };
/// "linear" | "probe" | "both"; throws ConfigError otherwise.
ModuliMethod moduli_method_from_name(const std::string& name);

struct PackingModuliOptions {
  /// Probe and Both need the DEM engine and a project snapshot (dem::
  /// measure_packing); packing_moduli() itself measures the linear response
  /// only and refuses them for a LAMMPS dump (InputError).
  ModuliMethod method = ModuliMethod::Linear;
  io::SphereNetworkOptions contacts;  ///< k_n, alpha_t, frictional (rattler rule)
  LinearResponseOptions linear;
  /// Treat contacts at the Coulomb limit as sliding (no tangential stiffness).
  /// A LAMMPS sphere dump carries no tangential contact state, so this is
  /// rejected for such input (InputError) rather than silently ignored.
  bool sliding = false;

  void validate() const;  ///< throws ConfigError
};

struct PackingModuli {
  std::string source;
  int n_particles = 0;
  double mean_diameter = 1;
  double estar = 1;                 ///< k_n / mean_diameter
  double p_over_estar = 0;          ///< Love-Weber pressure of the contact forces / E*
  Microstructure micro;             ///< Phi, Z, Z_c, a_c, rattlers (rule of micro::analyze)
  LinearResponse response;          ///< raw moduli (stiffness / length) and fields
  Voigt6 voigt = Voigt6::Zero();    ///< over E*
  TIModuli ti;                      ///< over E* (ti_entries), K = ti.K()
  double sym_residual = 0;          ///< Eq. 6 relative to C44
  std::string method = "linear";
};

/// Reads the packing at `path` (LAMMPS text dump of spheres) and measures it.
/// Throws InputError for unreadable input or a packing without contacts,
/// ConfigError for invalid options, NumericalError for a singular network.
PackingModuli packing_moduli(const std::string& path, const PackingModuliOptions& opt);

/// The same measurement for a contact network already built (e.g. by the DEM
/// engine from a snapshot); `source` names it in messages. opt.sliding uses
/// the networks' sliding flags.
PackingModuli network_moduli(const ContactNetwork& net, int n_particles, const std::string& source,
                             const PackingModuliOptions& opt);

}  // namespace polyelastic::probe
