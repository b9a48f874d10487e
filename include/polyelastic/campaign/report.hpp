#pragma once
// Error against run time of calibration campaigns (issue 6, `polyelastic
// report`): for campaigns of one shape at several fidelity levels (particles,
// seeds, loading, moduli method), the wall time each took and how far its
// calibration is from the highest-fidelity one: the parameters of Eq. 29
// (n, m, r_ij, s_ij; all in the gauge sum_w r = 1 of fit.hpp), the moduli they
// predict, and what matters to a user, Z_c and a_c inverted from a common
// held-out trajectory (campaign/validate.hpp) against their true values.
#include <string>
#include <vector>

#include "polyelastic/campaign/validate.hpp"
#include "polyelastic/model/calibration.hpp"

namespace polyelastic {

struct ReportOptions {
  /// Campaign folders (`polyelastic calibrate --out`), any order.
  std::vector<std::string> campaigns;
  /// The highest-fidelity campaign the others are compared with; "" = the one
  /// with the largest particles x seeds x instances (ties: the later one).
  std::string reference;
  /// Trajectories every calibration is validated on; empty = the reference's
  /// held-out runs (then the reference is also tested out of sample).
  std::vector<std::string> trajectories;
  void validate() const;  ///< throws ConfigError
};

/// One campaign of the table.
struct ReportRow {
  std::string folder;
  std::string preset, shape, moduli;
  int particles = 0, seeds = 0, instances = 0, runs = 0, jobs = 0;
  double pressure = 0, inertial_number = 0, max_strain = 0;
  double wall_seconds = 0;        ///< all calls on the folder (campaign.json, cumulative)
  double cpu_seconds = -1;        ///< process CPU time of those calls; < 0: not recorded
  bool is_reference = false;
  Calibration calibration;
  /// Against the reference: |n - n_ref| / |n_ref|, |m - m_ref| / m_ref,
  /// max_ij |r_ij - r_ref|, max_ij |s_ij - s_ref|.
  double n_rel = 0, m_rel = 0, r_max_abs = 0, s_max_abs = 0;
  /// RMS over the common pre-peak rows and C11..C55 of the relative difference
  /// between this calibration's Eq. 29 and the reference's.
  double moduli_rms_vs_reference = 0;
  /// validate() on the common trajectories (pre-peak rows).
  InversionStats inversion;
  /// The same inversion over the common trajectories from packings at least
  /// as large as this campaign's: the rows its error model is for
  /// (docs/validate.md, "Packing size"); n_inverted = 0 when no common
  /// trajectory is that large.
  InversionStats inversion_own_size;
  std::array<ErrorStats, kNumModuli> forward{};  ///< Eq. 29 against the measured moduli
};

struct ReportSummary {
  std::vector<ReportRow> rows;    ///< in order of increasing particles x seeds x instances
  std::string reference;
  std::vector<std::string> trajectories;
  /// Which particles Z_c counts: the calibrations' (all the same; Eq. 12).
  ZcCount zc_count = ZcCount::NonRattlers;
};

/// Reads the campaigns and computes the table. Throws InputError (a folder
/// without calibration.json / campaign.json, shapes that differ, no held-out
/// trajectory when none is given) and ConfigError.
ReportSummary error_vs_runtime(const ReportOptions& options);

/// The markdown table with the command that made it (docs/).
std::string report_markdown(const ReportSummary& s, const std::string& command);

}  // namespace polyelastic
