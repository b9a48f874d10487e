#pragma once
// Inversion of the macro-elasticity model, paper Eq. 29:
//
//   C_ij / E* = (n + m x)(r_ij + s_ij a_c),   K / E* = n + m x  (Eq. 27),
//
// for the two unknowns x = Phi Z_c and a_c of one measured state, from any
// subset of the moduli C11 C22 C12 C23 C44 C55 K with their standard errors.
// The model is bilinear in (n + m x) and a_c, so the weighted least-squares
// problem has a closed-form solution when the weights are diagonal (variable
// projection, see inverse.cpp); a small projected Levenberg-Marquardt solver
// refines it with box bounds and with the calibration covariance in the
// weights. Uncertainties are linearized by default, Monte-Carlo (GSL's
// MT19937) on request.
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "polyelastic/elasticity/voigt.hpp"
#include "polyelastic/model/calibration.hpp"

namespace polyelastic {

inline constexpr double kNotGiven = std::numeric_limits<double>::quiet_NaN();

/// One measured state (a specimen at one stress/strain instance).
struct Measurement {
  std::string id;
  std::size_t line = 0;  ///< line in the source file, 0 when not read from a file
  /// Measured moduli in the input unit (divided by InverseOptions::estar before
  /// use), in kModulusNames order C11 C22 C12 C23 C44 C55 K; NaN = not measured.
  std::array<double, kNumModuli> value = filled(kNotGiven);
  /// Standard error of each modulus, same unit; NaN = use the options' default.
  std::array<double, kNumModuli> sigma = filled(kNotGiven);
  double phi = kNotGiven;        ///< packing fraction Phi; NaN = not given
  /// Interparticle friction mu of the state; needed only by a calibration
  /// with a friction slope (Eq. 29', model/model.hpp), ignored otherwise.
  double friction = kNotGiven;
  double sigma_phi = kNotGiven;  ///< standard error of Phi; NaN = 0 (exact)
  /// Confining pressure p and its standard error, in the unit of the moduli;
  /// used by Hertz-Mindlin contacts (E* depends on p), NaN = not given.
  double pressure = kNotGiven, sigma_pressure = kNotGiven;
  std::string specimen;  ///< rows of one specimen (e.g. a pressure series); empty = none

  // Laboratory quantities, turned into moduli and Phi by resolve_lab_quantities():
  double rho = kNotGiven, sigma_rho = kNotGiven;  ///< bulk density, kg/m^3
  /// Wave speeds in m/s, in kVelocityNames order vp_z vp_x vs_zx vs_xy; NaN = not given.
  std::array<double, 4> velocity = {kNotGiven, kNotGiven, kNotGiven, kNotGiven};
  std::array<double, 4> sigma_velocity = {kNotGiven, kNotGiven, kNotGiven, kNotGiven};
  double void_ratio = kNotGiven, sigma_void_ratio = kNotGiven;  ///< e, Phi = 1/(1 + e)
  /// Set by resolve_lab_quantities: which moduli came from wave speeds (they
  /// share the relative error of rho, density_rel_sigma).
  std::array<bool, kNumModuli> from_velocity{};
  double density_rel_sigma = 0;

  bool has(Modulus m) const { return value[static_cast<std::size_t>(m)] == value[static_cast<std::size_t>(m)]; }
  int count() const;
  void set(Modulus m, double v, double s = kNotGiven) {
    value[static_cast<std::size_t>(m)] = v;
    sigma[static_cast<std::size_t>(m)] = s;
  }
  static std::array<double, kNumModuli> filled(double v) {
    std::array<double, kNumModuli> a{};
    a.fill(v);
    return a;
  }
};

/// Wave speeds and the moduli they give with the bulk density rho:
/// C11 = rho V_P,z^2, C22 = rho V_P,x^2, C55 = rho V_S,zx^2, C44 = rho V_S,xy^2
/// (axis 1 = z, the symmetry axis; V_S,zx propagates along z polarized along x
/// or the reverse, V_S,xy in the transverse plane).
inline constexpr std::array<const char*, 4> kVelocityNames = {"vp_z", "vp_x", "vs_zx", "vs_xy"};
inline constexpr std::array<Modulus, 4> kVelocityModulus = {Modulus::C11, Modulus::C22, Modulus::C55,
                                                            Modulus::C44};

/// Units of a measurement's stress-like values (moduli, sigmas, pressure).
struct LabUnits {
  /// Pascals per unit of the moduli and pressure values (e.g. 1e6 for MPa);
  /// NaN = the moduli are already over E* (no physical unit).
  double pascal_per_unit = kNotGiven;
  bool physical() const { return pascal_per_unit == pascal_per_unit; }
};
/// Pascals per unit for "Pa", "kPa", "MPa", "GPa"; throws ConfigError otherwise.
double pascal_per_unit(const std::string& unit);

/// Converts the laboratory quantities of a validated measurement: moduli,
/// sigmas and pressure to Pa (when units.physical()), wave speeds to moduli
/// with rho (Pa), the void ratio to Phi = 1/(1 + e) with sigma_Phi =
/// sigma_e/(1 + e)^2. Throws InputError (source, m.line) for wave speeds
/// without physical units. Returns the converted measurement (lab fields
/// cleared, from_velocity and density_rel_sigma set).
Measurement resolve_lab_quantities(const Measurement& m, const LabUnits& units, const std::string& source);

/// Checks one measurement; throws InputError naming `source` and m.line for:
/// no modulus (or wave speed), a modulus <= 0 or not finite, a sigma <= 0 or
/// without its modulus, Phi outside (0, 1], sigma_phi < 0 or without Phi, an
/// empty id, a wave speed without rho or <= 0, a modulus given both directly
/// and by its wave speed, a void ratio <= 0 or given with Phi, a sigma of any
/// quantity without the quantity, a pressure <= 0.
void validate_measurement(const Measurement& m, const std::string& source);

struct InverseOptions {
  /// Relative standard error of a modulus whose sigma the input does not give
  /// (sigma = sigma_rel * measured value). Ignored when sigma_abs > 0.
  double sigma_rel = 0.01;
  /// Absolute standard error (input unit, divided by estar like the moduli)
  /// for a modulus without its own sigma; 0 = use sigma_rel.
  double sigma_abs = 0.0;
  /// Measured moduli and their sigmas are divided by this (the E* of Eq. 29 in
  /// the input unit, e.g. k_n/d). 1 when the input is already over E*.
  double estar = 1.0;
  /// Relative standard error of estar, common to all moduli of a row.
  double sigma_estar_rel = 0.0;
  /// Hertz-Mindlin contacts (paper Sect. 7): E* = prefactor Etilde
  /// (p / (Etilde Phi Z_c))^(1/3), Etilde = E / (1 - nu^2), p the confining
  /// pressure of the row (Measurement::pressure). E* then depends on the
  /// unknown Phi Z_c and is solved with it; the standard errors of E, nu and p
  /// are propagated. E and p in the unit of the moduli. Excludes estar != 1.
  struct Hertz {
    bool enabled = false;
    double E = kNotGiven, sigma_E = 0.0;    ///< grain Young's modulus
    double nu = kNotGiven, sigma_nu = 0.0;  ///< grain Poisson's ratio
    double prefactor = 1.0;  ///< the paper gives E* up to a constant; 1 as written there
  } hertz;
  /// Add the calibration covariance to the data covariance (linearized,
  /// V = D + J_p Sigma_p J_p^T); has no effect when the calibration has none.
  bool propagate_calibration = true;
  /// Add the calibration's model-error covariance (Calibration::model_error,
  /// the correlated misfit of Eq. 29 estimated by the fit) to the data
  /// covariance: V = D_meas + R_model + J_p Sigma_p J_p^T, R_model =
  /// diag(f) R diag(f) with f the model moduli. No effect when the
  /// calibration has none. With it, a modulus' sigma may be 0 (a measurement
  /// whose only error is the model's, as in validation on simulations).
  bool model_error = true;
  /// 0: linearized uncertainty. N > 0: N Monte-Carlo resamples of the data
  /// (and of the calibration parameters when propagated) per measurement.
  int monte_carlo_samples = 0;
  std::uint64_t seed = 1;   ///< seed of gsl_rng_mt19937 (sample i of measurement j: seed + j)
  double confidence = 0.95; ///< two-sided level of the reported intervals
  /// Box bounds of a_c: the 2nd-order P(Omega) of Eq. 10 is non-negative only
  /// for -1/2 <= a_c <= 1; a narrower box may be asked, not a wider one.
  double ac_lower = -0.5, ac_upper = 1.0;
  int max_iterations = 100;     ///< Levenberg-Marquardt iterations per fit
  double tolerance = 1e-12;     ///< relative step size at convergence

  /// Throws ConfigError for any value out of range.
  void validate() const;
};

/// Flags of one result (bit mask), with their names in the output files.
enum InverseFlag : unsigned {
  kFlagPhiZcOutsideCalibration = 1u << 0,  ///< "phi_zc_outside_calibration"
  kFlagAcOutsideCalibration = 1u << 1,     ///< "ac_outside_calibration"
  kFlagAcOnBound = 1u << 2,                ///< "ac_on_bound": a_c at -1/2 or 1 (or the box asked)
  kFlagPhiZcOnBound = 1u << 3,             ///< "phi_zc_on_bound": K = 0, Phi Z_c = -n/m
  kFlagAcNotIdentifiable = 1u << 4,        ///< "ac_not_identifiable"
  kFlagPhiZcNotIdentifiable = 1u << 5,     ///< "phi_zc_not_identifiable"
  kFlagNoDof = 1u << 6,                    ///< "no_dof": as many unknowns as data, chi2 = 0, no p-value
  kFlagNotConverged = 1u << 7,             ///< "not_converged"
  kFlagMonteCarloFailures = 1u << 8,       ///< "monte_carlo_failures": some resamples had no solution
  kFlagDiagonalWeights = 1u << 9,          ///< "diagonal_weights": the effective-variance iteration did not
                                           ///< settle; diagonal-weight estimate, sandwich covariance with V
  /// "friction_outside_calibration": the state's mu lies outside the frictions
  /// a friction-slope calibration was fitted to (Eq. 29' extrapolated in mu)
  kFlagFrictionOutsideCalibration = 1u << 10,
};
inline constexpr int kNumInverseFlags = 11;
/// Name of a single flag bit.
const char* flag_name(InverseFlag f);

enum class InverseStatus {
  kConverged,        ///< estimates reported (some may still be flagged)
  kNotIdentifiable,  ///< neither Phi Z_c nor a_c can be determined from the data
  kFailed,           ///< numerical failure (message says why)
};
const char* status_name(InverseStatus s);

/// An estimated quantity; `available` is false when it cannot be determined
/// (then every number is NaN and is never printed).
struct Estimate {
  bool available = false;
  double value = kNotGiven;
  double sigma = kNotGiven;  ///< standard error
  double lower = kNotGiven;  ///< confidence interval (InverseOptions::confidence)
  double upper = kNotGiven;
};

struct InverseResult {
  std::string id;
  InverseStatus status = InverseStatus::kFailed;
  std::string message;
  Estimate phi_zc;   ///< Phi Z_c
  Estimate zc;       ///< Z_c = Phi Z_c / Phi, when Phi is given (sigma_Phi propagated)
  Estimate ac;       ///< a_c
  double corr_phi_zc_ac = kNotGiven;
  double chi2 = kNotGiven;  ///< r^T V^-1 r at the estimate (V includes the calibration part when propagated)
  int dof = 0;              ///< moduli used minus unknowns determined
  double p_value = kNotGiven;  ///< P(chi2_dof >= chi2), GSL gsl_cdf_chisq_Q
  int n_moduli = 0;
  int iterations = 0;
  int mc_samples_used = 0;     ///< Monte-Carlo resamples that gave a solution
  /// E* used for this row in the unit of the moduli (Hertz: at the estimate of Phi Z_c).
  double estar = kNotGiven;
  unsigned flags = 0;

  bool has(InverseFlag f) const { return (flags & f) != 0; }
  /// ';'-separated flag names, empty when none.
  std::string flags_string() const;
};

/// Inverts measurements against one calibration. Construction validates the
/// options (ConfigError); invert() never throws: a measurement that cannot be
/// inverted gives a result with status kFailed or kNotIdentifiable.
class Inverter {
 public:
  Inverter(const Calibration& calibration, const InverseOptions& options);

  /// `index` seeds the Monte-Carlo stream of this measurement (seed + index),
  /// so a result does not depend on which other rows are inverted.
  InverseResult invert(const Measurement& m, std::uint64_t index = 0) const;
  std::vector<InverseResult> invert(const std::vector<Measurement>& ms) const;

  /// True when the calibration covariance enters the uncertainties.
  bool propagates_calibration() const { return use_cov_; }
  /// True when the calibration's model-error covariance enters V.
  bool uses_model_error() const { return use_model_error_; }
  const Calibration& calibration() const { return cal_; }
  const InverseOptions& options() const { return opt_; }
  /// Lower bound of Phi Z_c: where K = E*(n + m x) vanishes (-n/m), or 0.
  double phi_zc_lower_bound() const { return x_lo_; }

 private:
  Calibration cal_;
  InverseOptions opt_;
  bool use_cov_ = false;
  bool use_model_error_ = false;
  Eigen::Matrix<double, 6, 6> model_error_sqrt_ = Eigen::Matrix<double, 6, 6>::Zero();
  double x_lo_ = 0;
  double z_ = 1.96;  ///< two-sided normal quantile of the confidence level
  Eigen::Matrix<double, kNumModelParameters, kNumModelParameters> cov_;
  /// cov_ = cov_sqrt_ cov_sqrt_^T (eigen-decomposition; the covariance may be
  /// only semi-definite when some parameters were held fixed in the fit).
  Eigen::Matrix<double, kNumModelParameters, kNumModelParameters> cov_sqrt_;
  /// Parameters with variance: 14 (Eq. 29) unless the covariance has a friction slope's.
  int n_varied_ = kNumEq29Parameters;
};

/// Throws InputError(calibration_path, 0, ...) when the calibration holds for
/// another stiffness ratio than `alpha_t` (compared to 1e-9).
void check_alpha_t(const Calibration& c, const std::string& calibration_path, double alpha_t);

}  // namespace polyelastic
