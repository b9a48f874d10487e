#pragma once
// Trend of the estimates over the rows of one specimen (e.g. a pressure
// series): weighted mean and a chi2 test of constancy, and the weighted
// least-squares slope against the confining pressure (or the row order when
// some row has no pressure).
#include <string>
#include <vector>

#include "polyelastic/inverse/inverse.hpp"

namespace polyelastic {

struct TrendSummary {
  std::string specimen;
  std::string quantity;   ///< "zc" (Phi given in every row), "phi_zc" otherwise, or "ac"
  std::string variable;   ///< "p" (in the unit of the moduli as inverted, Pa when physical) or "row"
  int n = 0;              ///< rows with this quantity available
  double first = kNotGiven, last = kNotGiven;  ///< estimates of the first and last row
  double mean = kNotGiven, mean_sigma = kNotGiven;  ///< inverse-variance weighted mean
  double chi2_constant = kNotGiven;  ///< sum w (y - mean)^2: is the quantity constant?
  int dof = 0;                       ///< n - 1
  double p_constant = kNotGiven;     ///< P(chi2_dof >= chi2_constant)
  double slope = kNotGiven, slope_sigma = kNotGiven;  ///< d quantity / d variable
};

/// One summary per specimen and quantity with >= 2 converged rows. The rows
/// are treated as independent: errors common to the rows (calibration, E and
/// nu of Hertz contacts) are in each row's sigma, which makes the constancy
/// test conservative; they shift the rows together and hardly affect the slope.
std::vector<TrendSummary> summarize_trends(const std::vector<Measurement>& measurements,
                                           const std::vector<InverseResult>& results);

}  // namespace polyelastic
