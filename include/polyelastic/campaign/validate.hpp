#pragma once
// Validation of a calibration against trajectories (issue 6, paper Sect. 6,
// Figs. 4-6): forward, every modulus of every row is predicted by Eq. 29 from
// the row's Phi, Z_c, a_c and compared with the measured one; backward, the
// row's measured C11..C55 are inverted (polyelastic::Inverter, Phi given) and
// the estimates of Z_c and a_c are compared with the row's true values,
// including the coverage of their confidence intervals. Pre-peak and
// post-peak rows (fit's select_rows, RowSelection::PrePeak) are reported
// separately: Eq. 29 is calibrated and expected to hold before the peak only
// (Sect. 6.2). See docs/validate.md.
#include <array>
#include <limits>
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "polyelastic/elasticity/voigt.hpp"
#include "polyelastic/fit/fit.hpp"
#include "polyelastic/inverse/inverse.hpp"
#include "polyelastic/model/calibration.hpp"
#include "polyelastic/model/trajectory.hpp"

namespace polyelastic {

/// Where the relative standard errors of the moduli used by the inversion came from.
enum class SigmaSource {
  kGiven,        ///< ValidateOptions::sigma_rel (--sigma-rel), the same for every modulus
  kCalibration,  ///< the calibration's provenance "sigma_rel" (recorded by `polyelastic fit`)
  kResiduals,    ///< estimated from the forward prediction residuals of the pre-peak rows
  kModelError,   ///< the calibration's model-error covariance (correlated); sigma_rel is then the
                 ///< measurement part on top of it (0 unless --sigma-rel)
};
const char* to_string(SigmaSource s);

struct ValidateOptions {
  /// One relative standard error for every modulus; nullopt = the
  /// calibration's recorded per-modulus sigma_rel, else estimated from the
  /// pre-peak prediction residuals (see docs/validate.md for why this order).
  std::optional<double> sigma_rel;
  /// Add the calibration covariance to the data covariance in the inversion
  /// (InverseOptions::propagate_calibration).
  bool propagate_calibration = true;
  /// Use the calibration's model-error covariance (when it has one) as the
  /// rows' error, correlated across moduli (docs/validate.md); false = the
  /// per-modulus independent sigmas of before.
  bool model_error = true;
  double confidence = 0.95;  ///< two-sided level of the intervals whose coverage is reported
  /// When set, the calibration must hold for this alpha_t (and so must every
  /// trajectory that states one); the calibration's alpha_t is checked against
  /// the trajectories' anyway.
  std::optional<double> alpha_t;
  /// Which rows are pre-peak: FitOptions::peak_tolerance of the fit's rule.
  /// nullopt = the calibration's own (its provenance, inputs[].peak_tolerance,
  /// written by `fit`; 0 when it has none), so that both sides agree.
  std::optional<double> peak_tolerance;

  /// Throws ConfigError for a value out of range.
  void validate() const;
};

/// Relative error (predicted - measured) / measured of one modulus over a set of rows.
struct ErrorStats {
  std::size_t n = 0;
  double mean = 0;     ///< signed mean (bias)
  double max_abs = 0;  ///< largest |error|
  double rms = 0;
};

/// Inversion errors and interval coverage over a set of rows.
struct InversionStats {
  std::size_t n_rows = 0;       ///< rows in the set
  std::size_t n_inverted = 0;   ///< rows with an estimate of Z_c and a_c (status converged)
  std::size_t n_flagged = 0;    ///< of those, rows with any flag (on bound, outside calibration, ...)
  ErrorStats zc;                ///< absolute error Z_c estimate - true (mean, max |.|, RMS)
  ErrorStats ac;                ///< absolute error a_c estimate - true
  std::size_t zc_covered = 0;   ///< rows whose interval contains the true Z_c
  std::size_t ac_covered = 0;
  double zc_coverage = 0;       ///< zc_covered / n_inverted (0 when none)
  double ac_coverage = 0;
  /// Standard error of the coverages over packings: the rows of one packing
  /// share its offset from Eq. 29 and are not independent, so the binomial
  /// error of n rows understates it. Leave-one-packing-out jackknife over the
  /// `coverage_groups` packings of the rows (trajectory "source", else "seed",
  /// else the file); NaN with fewer than 2.
  double zc_coverage_se = std::numeric_limits<double>::quiet_NaN();
  double ac_coverage_se = std::numeric_limits<double>::quiet_NaN();
  int coverage_groups = 0;
  double mean_chi2_over_dof = 0;  ///< mean chi2/dof of the inverted rows with dof > 0
};

/// One row of one trajectory: the truth, the predictions and the inversion.
struct ValidateRow {
  std::size_t file = 0;   ///< index into the trajectories
  std::size_t row = 0;    ///< 0-based row in its file
  std::size_t line = 0;   ///< line in the file (0 if not read from a file)
  bool pre_peak = true;
  double eps_q = 0, q_over_p = 0, phi = 0, zc = 0, ac = 0;
  /// Predicted moduli over E*, C11 C22 C12 C23 C44 C55 by Eq. 29 and K by
  /// Eq. 23 of those (as the rows' K is measured).
  std::array<double, kNumModuli> predicted{};
  /// (predicted - measured) / measured per modulus.
  std::array<double, kNumModuli> rel_error{};
  /// (n + m Phi Z_c - K) / K: Eq. 27 alone (ValidateSummary::eq27_*).
  double eq27_rel_error = 0;
  InverseResult inversion;  ///< of C11..C55 with Phi given
  bool zc_covered = false, ac_covered = false;
};

enum class ValidateStatus { kOk, kNoRows };

struct ValidateSummary {
  ValidateStatus status = ValidateStatus::kNoRows;
  std::string message;
  std::vector<std::string> files;               ///< trajectory paths, in order
  std::vector<std::size_t> peak_rows;           ///< per file: 0-based row of the q/p peak
  std::array<double, kNumTIModuli> sigma_rel{}; ///< sigma used per modulus (C11..C55)
  SigmaSource sigma_source = SigmaSource::kResiduals;
  bool calibration_propagated = false;  ///< calibration covariance entered the intervals
  bool model_error_used = false;        ///< the calibration's model-error covariance entered V
  std::string model_error_method;       ///< its method, when used
  std::array<double, kNumTIModuli> model_error_sd{};  ///< sqrt of its diagonal (relative), at a_c = 0
  double model_error_ac_beta = 0;       ///< its growth with a_c: variance x (1 + beta a_c^2)
  /// Its growth law in words (ModelErrorCovariance::growth_text; "" = none),
  /// and the common mode's own law when it has one (0, 0 and ac_beta otherwise).
  std::string model_error_growth;
  double model_error_ac_beta_common = 0, model_error_k_gamma = 0, model_error_k_ref = 1;
  double confidence = 0.95;
  /// Per modulus (kModulusNames order, K last): forward errors. K is
  /// predicted as it is measured, by Eq. 23 of the predicted C11..C23.
  std::array<ErrorStats, kNumModuli> pre_peak_error{}, post_peak_error{};
  /// Eq. 27 alone, K = E*(n + m Phi Z_c): equal to the K above when the
  /// calibration's s_K = sum_w s is 0 (two-stage fit, --constraints), else
  /// off by s_K a_c, a measure of how far its n, m are from Eq. 27's line.
  double s_K = 0;
  ErrorStats eq27_pre_peak_error, eq27_post_peak_error;
  InversionStats pre_peak, post_peak;
  std::vector<ValidateRow> rows;
  /// Per file: N of its packing (0 when unknown) and its pre-peak inversion.
  std::vector<long> file_particles;
  std::vector<InversionStats> pre_peak_by_file;
  /// The smallest packing the calibration was fitted to (provenance
  /// inputs[].particles), when recorded.
  std::optional<long> calibration_particles;
  /// Warnings about what the figures mean, e.g. rows from packings smaller than
  /// the calibration's, whose scatter its error model underestimates.
  std::vector<std::string> notes;
};

/// Validates `calibration` on `trajectories`. Throws ConfigError (options),
/// InputError (a trajectory with another shape or alpha_t than the
/// calibration, a modulus <= 0 in a row, no rows at all). Rows that cannot be
/// inverted are results (status and message in ValidateRow::inversion), not
/// errors. K is never given to the inversion: the trajectory's K column is
/// Eq. 23 of C11..C23, not an independent measurement (fit.hpp).
ValidateSummary validate(const Calibration& calibration, const std::vector<Trajectory>& trajectories,
                         const ValidateOptions& options);

/// A packing the fit has not seen. Each packing of `training` (packing_key:
/// its "source" snapshot, else its "seed") is left out in turn, Eq. 29 is
/// refitted with `fit` to the training trajectories of the other packings,
/// and that packing's trajectories in `targets` (training and held-out runs)
/// are validated with the refit. The held-out friction of `calibrate` shares
/// its packings with the fit; a user's sample does not (docs/calibrate.md, "A
/// packing the fit has not seen").
/// What a fold leaves out: one packing (packing_key) or one friction (the
/// trajectories' `mu` metadata).
enum class LeftOut { Packing, Friction };

struct LeftOutFold {
  std::string group;           ///< packing_key of the packing, or "mu=0.2"
  std::size_t n_files = 0;     ///< its trajectories validated
  InversionStats pre_peak;     ///< their pre-peak inversion
};
struct LeftOutValidation {
  LeftOut left_out = LeftOut::Packing;
  std::vector<LeftOutFold> folds;
  InversionStats pre_peak;     ///< all folds' pre-peak rows together
  std::string note;            ///< why nothing was validated, when folds is empty
  /// A warning when the pooled coverage of Z_c or a_c is more than 3 binomial
  /// sd below the nominal level: the intervals are too narrow for a new
  /// sample of this size (packings) or of a friction outside the fitted ones
  /// (frictions; docs/calibrate.md).
  std::string warning;
};
using NewPackingValidation = LeftOutValidation;

/// Each group of `training` (its packings, or its frictions) left out in
/// turn: the calibration refitted with `fit` to the training trajectories of
/// the other groups, and that group's trajectories in `targets` validated
/// with the refit. Packings: the held-out friction of `calibrate` shares its
/// packings with the fit; a user's sample does not (docs/calibrate.md, "A
/// packing the fit has not seen"). Frictions: Eq. 29 has no mu, so its model
/// error is pooled over the frictions; a friction inside the fitted range is
/// covered more than nominal and one outside it less, and the folds together
/// give the coverage for a sample of unknown friction. Needs two or more
/// groups in `training`, each with trajectories in `targets`; otherwise
/// returns no folds and a note. Throws what fit_calibration and validate throw.
LeftOutValidation validate_left_out(const std::vector<Trajectory>& training, const std::vector<Trajectory>& targets,
                                    const FitOptions& fit, const ValidateOptions& options, LeftOut what);
/// validate_left_out by packing.
NewPackingValidation validate_new_packings(const std::vector<Trajectory>& training,
                                           const std::vector<Trajectory>& targets, const FitOptions& fit,
                                           const ValidateOptions& options);
/// "new packings (each ... validated with a fit to the others): pre-peak coverage ..." (or "frictions
/// left out ...") and one line per fold.
std::string left_out_table(const LeftOutValidation& v);
inline std::string new_packing_table(const NewPackingValidation& v) { return left_out_table(v); }

/// The pre-peak inversion statistics of s over the files keep(file index)
/// accepts, e.g. those from packings of at least some size (file_particles).
InversionStats pre_peak_stats(const ValidateSummary& s, const std::function<bool(std::size_t)>& keep);

/// The per-row table as CSV (columns documented in docs/formats.md, "Validation CSV").
std::string validate_rows_to_csv(const ValidateSummary& s);
/// Human-readable summary (forward error table, inversion table, the coverage line).
std::string validate_summary_table(const ValidateSummary& s);
/// The summary (no per-row data) as a JSON document, schema "polyelastic.validation/1".
std::string validate_summary_json(const ValidateSummary& s);

}  // namespace polyelastic
