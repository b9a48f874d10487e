#pragma once
// The whole `polyelastic invert` job as one library call: read the
// calibration and the measurements, check them, invert every row. The command
// file only parses options into an InvertRequest and prints the InvertRun.
#include <optional>
#include <string>
#include <vector>

#include "polyelastic/inverse/inverse.hpp"
#include "polyelastic/inverse/output.hpp"

namespace polyelastic {

struct InvertRequest {
  std::string calibration_path;
  /// Measured-moduli CSV; empty when `single` is given instead.
  std::string measurements_path;
  /// One measurement given on the command line.
  std::optional<Measurement> single;
  /// When set, the calibration must hold for this alpha_t = k_t/k_n.
  std::optional<double> alpha_t;
  InverseOptions options;
};

struct InvertRun {
  Inverter inverter;
  InversionContext context;
  std::vector<InverseResult> results;
};

/// Throws InputError (file and line) for bad files or values, ConfigError for
/// inconsistent options, NumericalError when a row could not be inverted (so
/// that no output is written for a partly failed run). Rows whose unknowns are
/// not identifiable are results, not errors: they carry flags.
InvertRun run_invert(const InvertRequest& request);

}  // namespace polyelastic
