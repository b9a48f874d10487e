#pragma once
// Output of `polyelastic invert`: the CSV of docs/formats.md ("Inversion
// results CSV"), one JSON document, and a human-readable table.
#include <string>
#include <vector>

#include "polyelastic/inverse/inverse.hpp"
#include "polyelastic/inverse/trend.hpp"

namespace polyelastic {

/// The result CSV columns, in this order (scripts rely on them).
const std::vector<std::string>& result_columns();

/// CSV text: header of result_columns(), one row per result. Unavailable
/// numbers (zc without Phi, a_c not identifiable, p-value without dof) are
/// empty cells; flags are ';'-separated, empty when none.
std::string results_to_csv(const std::vector<InverseResult>& results);

/// What the outputs say about the run besides the results.
struct InversionContext {
  std::string calibration_path;
  std::string measurements_source;  ///< file name or "command line"
};

/// One JSON document: schema "polyelastic.inversion/1", the calibration and
/// options used, and the results (null for unavailable numbers).
std::string results_to_json(const Inverter& inv, const InversionContext& ctx,
                            const std::vector<InverseResult>& results,
                            const std::vector<TrendSummary>& trends = {});

/// A readable table with a header saying how the uncertainties were obtained.
std::string results_to_table(const Inverter& inv, const InversionContext& ctx,
                             const std::vector<InverseResult>& results,
                             const std::vector<TrendSummary>& trends = {});

}  // namespace polyelastic
