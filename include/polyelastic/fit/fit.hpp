#pragma once
// Calibration of the macro-elasticity model, paper Eq. 29,
//   C_ij / E* = (n + m Phi Z_c)(r_ij + s_ij a_c),
// from trajectories (one row per probe instance, model/trajectory.hpp).
//
// Gauge. Eq. 29 is invariant under (n, m) -> c (n, m), (r, s) -> (r, s) / c, so
// one condition must fix c. DESIGN.md fixes it by K = E*(n + m Phi Z_c) with K
// of Eq. 23, K = sum_w C = (C11 + 2 C22 + 4 C12 + 2 C23) / 9. The K column of a
// trajectory is itself computed from C11..C23 by Eq. 23, so it is not data: a
// residual on K would count the noise of those four moduli twice and make the
// covariance wrong. Its exact counterpart is a condition on the parameters:
//   sum_w r = 1  (gauge: K at a_c = 0 is n + m Phi Z_c; always imposed),
//   sum_w s = 0  (K does not depend on a_c, as Eq. 27 states; FitOptions::s_K_zero).
// Together they are DESIGN.md's gauge r_K = 1, s_K = 0: K = E*(n + m Phi Z_c)
// at every state, the paper's Eq. 27, which its two-stage fit satisfies by
// construction. So the data are C11..C55 only, the gauge sum_w r = 1 is
// always exact, s_K_zero makes sum_w s = 0 exact, and FitOptions::constraints
// adds the Eq. 6 relations r22 - r23 = 2 r44, s22 - s23 = 2 s44. Otherwise
// s_K = sum_w s and the Eq. 6 residuals are estimated with their errors and
// reported (a test of the model: FitSummary::s_K, ti_r, ti_s).
// Why s_K stays free by default (measured 2026-12-15, docs/calibrate.md,
// "s_K and the weighting of the joint fit"): with sum_w r = 1 and sum_w s = 0
// both imposed, C12 = (9 K - C11 - 2 C22 - 2 C23) / 4 has no parameter of its
// own, and with independent per-modulus weights the noisiest modulus (C12,
// ~20 %) becomes the sink of the misfit: on the paper-preset spheres the
// held-out C12 error is 47 % RMS and K's 8 % (s_K free: 16 %, 3.4 %; the
// two-stage fit: 11 %, 2.0 %). The free s_K (+2.09 quick spheres) is not a
// property of K, whose own regression on a_c at fixed Phi Z_c gives
// -0.06 +- 0.05 there, but of that weighting.
//
// Noise model. Each modulus has a relative error, C_obs = C (1 + sigma_ij e),
// e ~ N(0, 1), independent between moduli and rows, with one sigma_ij per
// modulus (C12 and C23 are small differences and much noisier than C11).
// Weights are 1 / (sigma_ij C_model) with C_model from the previous iterate
// (iteratively reweighted least squares, so the weights do not correlate with
// the noise and the estimate is unbiased to first order). sigma_ij is either
// given (FitOptions::sigma_rel) or estimated from the residuals of its modulus,
//   sigma_ij^2 = RSS_ij / (N_ij - sum_rows h),
// h the leverages (diagonal of the hat matrix), i.e. with the degrees of
// freedom the parameters take from that modulus; then chi2 = dof by
// construction and the covariance is the Gauss-Newton inverse with the
// estimated sigmas, which is what "scaled by the residual variance" means for
// a fit with several variance components.
//
// Weights (FitOptions::weights). The misfit of Eq. 29 is correlated across the
// moduli of one state (see "Model error" below: C22, C44, C55 move together,
// C12 against them), so K = sum_w C is far better determined than its four
// terms one by one. Independent weights ignore that and fit K loosely (the
// noisiest term, C12, takes the misfit; with s_K = 0 imposed, C12 has no
// parameter of its own). Correlated weights use, for each row, the 6 x 6
// covariance R of the relative residuals, estimated from them in the outer
// loop as the model error is, R_jk = sum_i e_ij e_ik / sqrt((N - H_j)(N - H_k))
// with H_j the modulus' share of the trace of the hat matrix: the iterated
// feasible GLS of seemingly unrelated regressions (Zellner), the Gaussian
// maximum likelihood of the rows' correlated misfit. It minimises det R, and
// with few rows it can trade small residuals for collinear ones, so it needs
// kMinRowsPerModulusCorrelated rows per fitted modulus (src/fit/joint.cpp).
//
// Model error. The misfit of Eq. 29 is not measurement noise: the residuals
// of one row are strongly correlated across the moduli (one state's fabric
// beyond a_c moves all of them), and the states of a friction the fit has
// not seen differ systematically. The calibration therefore carries the 6 x 6
// covariance of the relative residual of one state, R (ModelErrorCovariance),
// which the inverter adds to the data covariance. TrainingResiduals estimates
//   R_jk = sum_i e_ij e_ik / sqrt((N - H_j)(N - H_k)),
// e_ij = (C_obs - C_model)/C_model, H_j the leverage sums above: the diagonal
// is exactly sigma_j^2, the off-diagonal the same degrees-of-freedom
// correction (the seemingly-unrelated-regressions estimator of the
// cross-equation covariance). LeaveOneFrictionOut refits without each friction
// in turn and takes the second moment (about 0, so that a bias counts) of the
// relative errors of the predictions for the rows left out: an out-of-sample
// estimate that contains the variation between frictions, the situation of
// inverting a state of a friction outside the fit. The fold fit's parameter
// uncertainty G Sigma_fold G^T (G the relative gradients) is subtracted from
// each row's e e^T, as its counterpart of the leverage correction.
// LeaveOnePackingOut does the same with one packing (trajectory "source", else
// "seed") left out at a time: a state of a packing the fit has not seen,
// whose finite-size offset from Eq. 29 is common to all its states. Measured:
// the residuals' R covered the states of a new N = 150 dodecahedra packing at
// 53-97 % (Z_c), because R holds the spread between the fitted packings only
// as far as the pooled fit does not absorb it.
// The misfit grows with the fabric anisotropy of the state (the fabric beyond
// a_c that Eq. 29 does not see grows with it): with model_error_ac the
// estimates take e_i ~ N(0, (1 + beta a_i^2) R), beta >= 0 by maximum of the
// profile likelihood, R the sums above with each row divided by its factor.
// Measured on N = 150 dodecahedra (3 packings, 248 pre-peak rows): the RMS
// relative misfit is 6 % at a_c < 0.15 and 14 % at a_c > 0.3; one R for all
// states gave intervals of Z_c twice too wide at mu = 0.1 and too narrow at 0.4.
// Its common mode (the mean over the moduli, which sets Z_c in the inverter)
// grows as K = n + m Phi Z_c falls, at any a_c (8 packings: RMS 0.028 at
// K > 0.5, 0.061 at K < 0.27): with model_error_common it has its own law,
// e_i ~ N(0, S_i R S_i), S_i = s_c P + s_d (I - P) (ModelErrorCovariance),
// and every estimate sums S_i^-1 e_i instead.
#include <array>
#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "polyelastic/model/calibration.hpp"
#include "polyelastic/model/model.hpp"
#include "polyelastic/model/trajectory.hpp"

namespace polyelastic {

enum class FitMethod { Joint, TwoStage };
/// How the model-error covariance of Eq. 29 (Calibration::model_error) is estimated.
enum class ModelErrorMethod {
  None,                 ///< not estimated (the calibration carries none)
  TrainingResiduals,    ///< from the fit's own residuals, dof-corrected (default)
  LeaveOneFrictionOut,  ///< from predictions of each friction by a fit to the others
  /// From predictions of each packing by a fit to the others: the error of a
  /// state of a NEW packing of the calibration's size, its finite-size offset
  /// from Eq. 29 included (needs >= 2 packings).
  LeaveOnePackingOut,
  /// Random effects over packings: the rows' misfit within a packing (W) plus
  /// the spread between packings (B, variances from the packing means,
  /// correlations from W, so of full rank), R = W + (1 + 1/K) B: the error of a
  /// state of a new packing of the calibration's size (needs >= 2 packings).
  NewPacking,
};
enum class FitLoss { None, Huber, Cauchy };
/// How the joint fit weights the moduli of one row (see "Weights" above).
enum class FitWeights {
  Independent,  ///< 1 / (sigma_j C_model) per modulus, as if the misfits were independent (default)
  Correlated    ///< the 6 x 6 covariance of the rows' relative residuals, estimated iteratively (SUR)
};
enum class RowSelection {
  PrePeak,    ///< rows up to and including the maximum of q_over_p, per file (default)
  MaxStrain,  ///< rows with eps_q <= max_strain
  All         ///< every row
};

const char* to_string(FitMethod m);
const char* to_string(FitLoss l);
const char* to_string(FitWeights w);
const char* to_string(RowSelection s);
const char* to_string(ModelErrorMethod m);
/// "none" | "residuals" | "lofo" | "lopo" | "new-packing"; ConfigError otherwise.
ModelErrorMethod model_error_method_from_string(const std::string& s);
/// "joint" | "two-stage", "none" | "huber" | "cauchy"; ConfigError otherwise.
FitMethod fit_method_from_string(const std::string& s);
FitLoss fit_loss_from_string(const std::string& s);
/// "independent" | "correlated"; ConfigError otherwise.
FitWeights fit_weights_from_string(const std::string& s);

/// Rows per fitted modulus that correlated weights need (FitWeights::Correlated):
/// 25 rows of one packing (4 per modulus) gave a degenerate fit, 157 (26) and
/// 504 (84) did not; 10 is a round bound between, not a tuned one.
inline constexpr int kMinRowsPerModulusCorrelated = 10;

struct FitOptions {
  FitMethod method = FitMethod::Joint;
  /// Impose sum_w s = 0 exactly: K = E*(n + m Phi Z_c) at every a_c (Eq. 27;
  /// the gauge sum_w r = 1 is always imposed). Off (default, see "Why s_K
  /// stays free" above) = s_K estimated. The two-stage fit has s_K = 0 by
  /// construction, whatever this says.
  bool s_K_zero = false;
  /// Impose Eq. 6 (r22 - r23 = 2 r44, s22 - s23 = 2 s44) exactly, together
  /// with sum_w s = 0 (joint only).
  bool constraints = false;
  /// Fit the friction slope t_ij of the anisotropic part, Eq. 29' (model.hpp):
  /// s_ij + t_ij mu, mu the files' friction (joint only; needs rows of at
  /// least two frictions, three with leave-one-friction-out). Off (default) =
  /// the paper's Eq. 29, t = 0 exactly. With s_K_zero or constraints the
  /// relations on s are imposed on t too, so that they hold at every mu.
  bool friction_slope = false;
  /// Weights of the joint fit: independent per modulus, or correlated within
  /// a row (estimated; needs sigma estimated and no robust loss).
  FitWeights weights = FitWeights::Independent;
  /// Robust loss on the normalized residuals (C_model - C_obs) / (sigma C_model).
  FitLoss loss = FitLoss::None;
  /// Loss scale in units of sigma; 0 = the usual 95 %-efficiency value
  /// (Huber 1.345, Cauchy 2.385).
  double loss_scale = 0;
  RowSelection selection = RowSelection::PrePeak;
  double max_strain = 0;  ///< bound on eps_q for RowSelection::MaxStrain (> 0)
  /// RowSelection::PrePeak: the peak is the last row whose q/p is within this
  /// relative tolerance of the largest, in [0, 0.5); 0 = the largest itself.
  /// Dense frictional packings reach a plateau of q/p at eps_q ~ 1e-3 and hold
  /// it to eps_q ~ 0.05 before they soften; on the plateau the largest value is
  /// whichever row the finite-size noise (~1-2 % at N = 1000) lifts highest,
  /// often the second or third instance, and the rule "up to the largest"
  /// then drops most pre-peak rows. A tolerance of the order of the noise puts
  /// the peak at the end of the plateau instead.
  double peak_tolerance = 0;
  /// Moduli that enter the fit (order C11 C22 C12 C23 C44 C55). C11, C22, C12,
  /// C23 fix the gauge (Eq. 23) and C55 has no other source, so only C44 may
  /// be left out, and only with constraints (then r44, s44 follow from Eq. 6).
  std::array<bool, 6> use_modulus = {true, true, true, true, true, true};
  /// Given relative errors per modulus; nullopt = estimated from the residuals.
  std::optional<std::array<double, 6>> sigma_rel;
  /// alpha_t the calibration is for; nullopt = taken from the files' metadata.
  /// When both are present they must agree (1e-9).
  std::optional<double> alpha_t;
  /// Model-error covariance carried in the calibration (see "Model error" above).
  ModelErrorMethod model_error = ModelErrorMethod::TrainingResiduals;
  /// Let the model-error covariance grow with the anisotropy of the state,
  /// (1 + beta a_c^2) R (ModelErrorCovariance::ac_beta), beta >= 0 by maximum
  /// likelihood (see "Model error" above); false = one R for every state.
  bool model_error_ac = true;
  /// With model_error_ac: let the common mode of the misfit (the part a change
  /// of Phi Z_c absorbs) have its own law, (1 + beta_c a_c^2)(k_ref/K)^(2 gamma)
  /// with K = n + m Phi Z_c, beside the shape's 1 + beta a_c^2
  /// (ModelErrorCovariance; docs/calibrate.md, "Growth as K falls"), kept
  /// when its likelihood ratio against the scalar law exceeds 4 (Akaike's 2
  /// per added parameter); false = the scalar law (1 + beta a_c^2) R for both.
  bool model_error_common = true;
  /// With trajectories from two or more packings (their "source" snapshot, or
  /// else their "seed"), refit once without each packing and report the
  /// jackknife standard error of every parameter (FitSummary::packing_se).
  /// The fit's own sigma counts rows as independent, but the rows of one
  /// packing share its finite-size deviation from Eq. 29, so it does not see
  /// the spread between packings (dodecahedra, N = 150: n of three packings
  /// fitted alone -0.441, -0.287, -0.330, each with sigma ~0.01).
  bool packing_jackknife = true;
  int max_iterations = 200;   ///< Ceres iterations per solve
  /// Outer IRLS / variance-estimation iterations. The fixed point is reached
  /// linearly; a dodecahedra quick-poly campaign (N = 150, 3 frictions)
  /// needed 51, one more than the old cap of 50, so the cap is generous.
  int max_reweightings = 500;
  /// Which particles Z_c counts: the rows' zc (non-rattlers, default) or their
  /// zc_all (all particles; with_zc_count). Non-rattlers is the paper's count:
  /// its two-stage fit (Eq. 27, then Eq. 28) reproduces Table 1's n and m on
  /// our rows only in this count, and its isotropic sphere Z_c of 6.03 is a
  /// non-rattler value (ours 6.022; 5.94 over all particles; docs/calibrate.md,
  /// "Which particles Z_c counts"). All particles makes
  /// Phi Z_c / (2 V_p) exactly the contact density of Eq. 24, and K is linear
  /// in it with less scatter; files written before 2026-12-14 have no zc_all.
  /// Recorded in Calibration::zc_count, and validate then reads the
  /// trajectories in the same count.
  ZcCount zc_count = ZcCount::NonRattlers;
  /// Recorded in the calibration's provenance (the command that ran the fit).
  std::string command_line;

  /// Throws ConfigError for an invalid combination or value.
  void validate() const;
};

/// How the rows of one file were selected.
struct FileSelection {
  std::string path;
  std::size_t n_rows = 0;      ///< rows in the file
  std::size_t n_used = 0;      ///< rows that entered the fit
  std::vector<bool> used;      ///< per row: entered the fit
  std::size_t peak_row = 0;    ///< 0-based row of the q_over_p maximum (PrePeak)
  std::size_t peak_line = 0;   ///< its line in the file
  double peak_q_over_p = 0;
  double peak_eps_q = 0;
  std::string reason;          ///< why rows were excluded, in words
};

enum class FitStatus { Converged, NotConverged };

struct FitSummary {
  FitStatus status = FitStatus::NotConverged;
  std::string message;
  FitMethod method = FitMethod::Joint;
  std::vector<FileSelection> files;
  int n_instances = 0;    ///< rows used
  int n_points = 0;       ///< moduli values used
  int n_free = 0;         ///< free parameters (20 minus imposed relations; t = 0 is six of them)
  double chi2 = 0;        ///< sum of squared normalized residuals
  int dof = 0;            ///< n_points - n_free
  double rms = 0;         ///< RMS relative residual (C_obs - C_model) / C_model
  int iterations = 0;     ///< Ceres iterations, all solves
  int reweightings = 0;   ///< outer iterations (weights and sigma updates)
  std::array<double, 6> sigma_rel{};  ///< relative error per modulus (given or estimated)
  FitWeights weights = FitWeights::Independent;
  /// Correlated weights: the covariance of the rows' relative residuals the
  /// final solve weighted with (C11..C55; sigma_rel is the root of its diagonal).
  Eigen::Matrix<double, 6, 6> weight_covariance = Eigen::Matrix<double, 6, 6>::Zero();
  bool sigma_estimated = true;
  std::array<double, 6> rms_rel{};    ///< RMS relative residual per modulus
  /// sum_w s (K's dependence on a_c; exactly 0 when imposed) and
  /// the Eq. 6 residuals r22 - r23 - 2 r44, s22 - s23 - 2 s44 (exactly 0 with
  /// constraints), each with its standard error.
  double s_K = 0, s_K_sigma = 0;
  double ti_r = 0, ti_r_sigma = 0;
  double ti_s = 0, ti_s_sigma = 0;
  /// Largest |K_file - K_Eq23(C)| / K_Eq23 over the used rows: K is never
  /// fitted (see above), this only tells whether the file's K is Eq. 23's.
  double k_column_max_rel_dev = 0;
  /// The model-error covariance written to the calibration (relative, C11..C55),
  /// when estimated; for leave-one-friction-out also the folds' frictions.
  std::optional<ModelErrorCovariance> model_error;
  /// Growth of the model error with a_c (FitOptions::model_error_ac): the
  /// estimate of beta is model_error->ac_beta; here its standard error (from
  /// the curvature of the profile log-likelihood; NaN when beta is on its
  /// bound 0) and the likelihood-ratio statistic 2 (l(beta) - l(0)) against
  /// one R for every state, with its chi^2_1 p-value.
  double model_error_ac_beta_se = std::numeric_limits<double>::quiet_NaN();
  double model_error_ac_lr = 0;
  double model_error_ac_p = 1;
  /// The common mode's own law (FitOptions::model_error_common): estimated
  /// (false when off, or when some row has K <= 0), and its likelihood-ratio
  /// statistic against the scalar law with the p-value of the 50:50 mixture
  /// of chi^2_1 and chi^2_2 (gamma on its bound 0). The estimates are
  /// model_error->ac_beta, ac_beta_common, k_gamma, k_ref.
  bool model_error_common = false;
  /// The law is kept only when its LR exceeds 4 (Akaike's 2 per added
  /// parameter); otherwise the calibration carries the scalar law.
  bool model_error_common_used = false;
  double model_error_scalar_beta = 0;  ///< beta of the scalar law, which the LR compares with
  double model_error_common_lr = 0;
  double model_error_common_p = 1;
  std::vector<double> lofo_frictions;
  /// Leave-one-packing-out: the folds' packings ("source:<file>" or "seed:<k>").
  std::vector<std::string> lopo_packings;
  /// Leave-one-friction-out / -packing-out: mean relative prediction error per
  /// fold and modulus (the between-friction or between-packing bias), in the
  /// order of lofo_frictions or lopo_packings.
  std::vector<std::array<double, 6>> fold_mean_error;
  /// Packings among the trajectories (distinct "source", else "seed"
  /// metadata); 0 when some trajectory names neither.
  int n_packings = 0;
  /// Leave-one-packing-out jackknife standard error per parameter
  /// (parameter_names() order, gauge sum_w r = 1), when n_packings >= 2 and
  /// FitOptions::packing_jackknife; packing_note says why not otherwise.
  std::optional<ParameterVector> packing_se;
  std::string packing_note;
};

/// Fits Eq. 29 to the selected rows of all trajectories jointly (Ceres, or the
/// paper's two-stage linear fit). The calibration carries the parameters in the
/// gauge sum_w r = 1, their covariance in parameter_names() order, the fit
/// diagnostics and the provenance. Throws ConfigError (invalid options),
/// InputError (no trajectories, files for different shapes or alpha_t, missing
/// alpha_t, a used modulus <= 0, too few rows), NumericalError (parameters not
/// identifiable, e.g. all rows at one a_c).
Calibration fit_calibration(const std::vector<Trajectory>& trajectories, const FitOptions& options,
                            FitSummary* summary = nullptr);

/// The packing a trajectory comes from: "source:<snapshot>" (its "source"
/// metadata), else "seed:<k>", else "" (unknown). Trajectories with the same
/// key share a packing (jackknife, leave-one-packing-out).
std::string packing_key(const Trajectory& t);

/// Row selection of one file (exposed for reporting and tests).
FileSelection select_rows(const Trajectory& t, const FitOptions& options);

/// The same model in the gauge sum_w r = 1 (Eq. 23 weights): (n, m) * c,
/// (r, s) / c with c = sum_w r. Predictions are unchanged.
ModelParameters canonical_gauge(const ModelParameters& p);

/// Eq. 23 weights of C11 C22 C12 C23 C44 C55 in K: (1, 2, 4, 2, 0, 0) / 9.
const std::array<double, 6>& bulk_weights();

}  // namespace polyelastic
