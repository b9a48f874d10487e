#pragma once
// The whole `polyelastic invert` job as one library call: read the
// calibration and the measurements, check them, convert laboratory quantities
// (units, wave speeds, void ratio), invert every row, summarize the trend of
// each specimen. The command file only parses options into an InvertRequest
// and prints the InvertRun.
#include <optional>
#include <string>
#include <vector>

#include "polyelastic/inverse/inverse.hpp"
#include "polyelastic/inverse/output.hpp"
#include "polyelastic/inverse/trend.hpp"

namespace polyelastic {

struct InvertRequest {
  std::string calibration_path;
  /// Measured-moduli CSV; empty when `single` is given instead.
  std::string measurements_path;
  /// One measurement given on the command line.
  std::optional<Measurement> single;
  /// When set, the calibration must hold for this alpha_t = k_t/k_n.
  std::optional<double> alpha_t;
  /// Options with every stress-like value (estar, sigma_abs, hertz.E and
  /// sigma_E) in `unit`; run_invert converts them to Pa when unit is set.
  InverseOptions options;
  /// Unit of moduli, pressures, E, estar and sigma_abs ("Pa", "kPa", "MPa",
  /// "GPa"); empty = moduli over E*. Required for wave speeds and Hertz.
  std::string unit;
  /// Linear contacts: E* = k_n / d (k_n in N/m, d in m), instead of estar.
  std::optional<double> kn, d;
  /// Confining pressure (and sigma) in `unit` for rows that give none.
  double default_pressure = kNotGiven, default_sigma_pressure = kNotGiven;
  /// Interparticle friction mu for rows that give none (column mu); needed
  /// only by a calibration with a friction slope (Eq. 29').
  double default_friction = kNotGiven;
};

struct InvertRun {
  Inverter inverter;
  InversionContext context;
  std::vector<Measurement> measurements;  ///< as inverted: Pa (when physical), Phi from e, moduli from speeds
  std::vector<InverseResult> results;
  std::vector<TrendSummary> trends;        ///< specimens with >= 2 inverted rows
};

/// Throws InputError (file and line) for bad files or values, ConfigError for
/// inconsistent options (wave speeds or Hertz without a unit, moduli in a unit
/// without a way to E*, Hertz without E or nu, Hertz together with estar or
/// k_n/d), InputError for a Hertz row without p or, with a friction-slope
/// calibration, a row without mu, NumericalError when a row
/// could not be inverted (so that no output is written for a partly failed
/// run). Rows whose unknowns are not identifiable are results, not errors.
InvertRun run_invert(const InvertRequest& request);

}  // namespace polyelastic
