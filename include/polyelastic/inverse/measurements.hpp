#pragma once
// The measured-moduli CSV (docs/formats.md, "Measured moduli CSV"):
//   '#' metadata lines, a header, one row per measured state with the columns
//   id, any of C11 C22 C12 C23 C44 C55 K, optional sigma_<modulus>, phi, sigma_phi.
// An empty cell means "not measured" (or "no sigma": the options' default).
#include <string>
#include <vector>

#include "polyelastic/inverse/inverse.hpp"

namespace polyelastic {

/// Reads and validates a measured-moduli file. Throws InputError naming the
/// file and line for: an unreadable or empty file, a header without id or
/// without any modulus, an unknown or duplicated column, sigma_X without X, a
/// row with a bad number (NaN, inf, text), a modulus <= 0, a sigma <= 0, a
/// sigma without its modulus in that row, Phi outside (0, 1], sigma_phi < 0 or
/// without Phi, a row with no modulus, an empty or repeated id, no data rows.
std::vector<Measurement> read_measurements(const std::string& path);
/// Same, from text in memory (path used in messages).
std::vector<Measurement> parse_measurements(const std::string& text, const std::string& path);

/// Column names the reader accepts, in canonical order.
const std::vector<std::string>& measurement_columns();

}  // namespace polyelastic
