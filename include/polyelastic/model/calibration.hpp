#pragma once
// A calibration: the parameters of Eq. 29 for one particle shape and stiffness
// ratio, with their covariance and how they were obtained. Stored as JSON
// (schema "polyelastic.calibration/1", documented in docs/formats.md).
#include <array>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "polyelastic/model/model.hpp"
#include "polyelastic/model/trajectory.hpp"

namespace polyelastic {

inline constexpr const char* kCalibrationSchema = "polyelastic.calibration/1";

struct FitDiagnostics {
  std::string method;        ///< "ceres-joint", "two-stage", "published", "emt"
  double chi2 = 0;           ///< weighted sum of squares at the optimum (0: unknown)
  int dof = 0;               ///< data points minus free parameters (0: unknown)
  double rms = 0;            ///< RMS relative residual of the moduli (0: unknown)
  int n_points = 0;          ///< moduli values used; 0 = no data (published, EMT)
  int n_instances = 0;       ///< trajectory rows used
  double phi_zc_min = 0, phi_zc_max = 0;  ///< calibrated range of Phi Z_c (required in files)
  double ac_min = 0, ac_max = 0;          ///< calibrated range of a_c, within [-5/4, 5/2] (required)
  std::vector<double> frictions;          ///< interparticle frictions in the fit
  bool constraints = false;               ///< Eq. 6 relations (and sum_w s = 0) imposed
  /// sum_w s = 0 held exactly (imposed, or by construction of the two-stage fit):
  /// K = E*(n + m Phi Z_c) at every a_c, Eq. 27. Files without the key: true
  /// for two-stage or constraints, else false (joint fits before 2026-12-15).
  bool s_K_zero = false;
  std::string loss = "none";              ///< robust loss used
};

/// Model-error covariance of Eq. 29 (optional "model_error" in the file): the
/// covariance of the relative misfit e_j = (C_j - C_j,model) / C_j,model of
/// one state, C11 C22 C12 C23 C44 C55 in that order, between moduli of the
/// SAME state (states are independent). The fit estimates it from its
/// residuals (docs/calibrate.md, "Model error"); the inverter adds
/// diag(f) matrix diag(f) to the data covariance (docs/inverse.md).
struct ModelErrorCovariance {
  Eigen::Matrix<double, 6, 6> matrix = Eigen::Matrix<double, 6, 6>::Zero();
  /// "training-residuals" (in-sample, dof-corrected), "leave-one-friction-out"
  /// (out-of-sample predictions of each friction from the others) or
  /// "leave-one-packing-out" (of each packing from the others) or "new-packing"
  /// (within-packing misfit plus the spread between packings).
  std::string method = "training-residuals";
  int n_rows = 0;  ///< states it was estimated from (0 = unknown)
  /// Growth of the misfit with the state (docs/calibrate.md, "Model error",
  /// "Growth as K falls"). The covariance of a state with anisotropy a_c and
  /// K/E* = n + m Phi Z_c (Eq. 27, the calibration's n, m) is S R S, with
  /// R = `matrix` and
  ///   S = s_c P + s_d (I - P),  P = u u^T, u = the unit vector of equal
  ///   weights on the moduli R has (its common mode: a change of Phi Z_c
  ///   scales every modulus alike),
  ///   s_d^2 = 1 + ac_beta a_c^2                         (the shape of the misfit),
  ///   s_c^2 = (1 + ac_beta_common a_c^2) (k_ref / K)^(2 k_gamma)  (its common mode).
  /// With ac_beta_common = ac_beta and k_gamma = 0, S = sqrt(1 + ac_beta a_c^2) I:
  /// the scalar law (1 + ac_beta a_c^2) R of files without the new keys.
  /// All 0: one R for every state. The fit estimates them by maximum
  /// likelihood; N = 150 dodecahedra: the relative misfit is 6 % at
  /// a_c < 0.15 and 14 % at a_c > 0.3, and its common mode doubles from
  /// K = 0.6 to 0.2 at any a_c.
  double ac_beta = 0;
  /// Key "ac_beta_common"; nullopt (files without the key, and code that sets
  /// ac_beta alone) = ac_beta, the scalar law.
  std::optional<double> ac_beta_common;
  double beta_common() const { return ac_beta_common.value_or(ac_beta); }
  /// In [0, 1]: at most a constant absolute misfit, so that the variance of
  /// the moduli stays bounded as K -> 0 (unjamming) in the inverter.
  double k_gamma = 0;
  double k_ref = 1;  ///< K/E* at which `matrix` holds (the fit: geometric mean over its rows); > 0
  /// The K/E* range of the rows the law was fitted to (keys "k_min", "k_max";
  /// the fit's smallest and largest K). The factor is evaluated at K clamped
  /// to it: outside the calibrated states the law is not extrapolated, so
  /// that near unjamming (K -> 0) the common mode's relative variance stays
  /// that of the softest fitted state instead of growing without bound, and
  /// a state stiffer than any fitted one gets no narrower interval.
  double k_min = 0, k_max = std::numeric_limits<double>::infinity();
  /// The largest k_gamma (see above).
  static constexpr double kMaxKGamma = 1.0;
  /// True when S is a multiple of the identity (ac_beta_common = ac_beta, k_gamma = 0).
  bool scalar_growth() const { return beta_common() == ac_beta && k_gamma == 0; }
  /// s_d^2 and s_c^2 of a state (K clamped to [k_min, k_max], and to at least 1e-12 k_ref).
  double shape_factor(double ac) const { return 1.0 + ac_beta * ac * ac; }
  double common_factor(double ac, double k) const;
  /// S of a state, 6 x 6 over C11 C22 C12 C23 C44 C55 (zero rows and columns
  /// where R has no variance).
  Eigen::Matrix<double, 6, 6> growth(double ac, double k) const;
  /// S = sqrt(s_c2) P + sqrt(s_d2) (I - P) with P the common mode of the
  /// moduli in `use` (zero elsewhere): growth() with an explicit set of moduli,
  /// for the fit, which whitens its rows before R is known.
  static Eigen::Matrix<double, 6, 6> growth_matrix(double s_c2, double s_d2, const std::array<bool, 6>& use);
  /// The covariance S R S of a state.
  Eigen::Matrix<double, 6, 6> covariance_at(double ac, double k) const;
  /// ", variance x (1 + <beta> a_c^2)" (and the common mode's law when it
  /// differs) for output lines; "" when there is no growth.
  std::string growth_text() const;
};

struct Calibration {
  std::string shape;                    ///< "sphere", "dodecahedron", ...
  double alpha_t = 0.8;                 ///< k_t / k_n the parameters hold for
  std::string estar_definition = "k_n/d, d = diameter of the sphere of equal volume";
  ModelParameters params;
  /// Covariance of the parameters in parameter_names() order; nullopt when
  /// unknown (published values, EMT).
  std::optional<Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>> covariance;
  FitDiagnostics fit;
  /// Correlated model error of Eq. 29; nullopt when unknown (files without the
  /// key, published values, EMT).
  std::optional<ModelErrorCovariance> model_error;
  /// Which particles the Phi Z_c of the parameters counts (key "zc_count";
  /// fits write it; nullopt = not stated: published rows, files before
  /// 2026-12-14, read as non-rattlers by validate).
  std::optional<ZcCount> zc_count;
  bool published = false;               ///< values copied from a publication
  std::string provenance_json = "{}";   ///< free-form JSON object (source, command, date, ...)
};

/// The calibration has a friction slope (Eq. 29', model.hpp): some t_ij != 0,
/// or a covariance with variance in t. Such a calibration is written with
/// "t" and the 20 x 20 covariance, and its parameter tables list t.
bool has_friction_slope(const Calibration& c);

/// Reads and validates a calibration file (schema in docs/formats.md).
/// Throws InputError naming the file (and the line, for JSON syntax errors)
/// and the key path (e.g. "r.C44", "fit.ac_range[1]") for: unreadable file,
/// invalid JSON, a number that overflows a double (1e999), a duplicate key,
/// a missing or unknown schema, a missing required key, an unknown key, wrong
/// types, non-finite numbers, alpha_t outside [0, 1], m <= 0, ranges that are
/// not [min <= max] (a_c within [-5/4, 5/2], the values 5 (F1 - F2)/2 can take), and a covariance that is not
/// 14 x 14 in a permutation of parameter_names(), not symmetric, or not
/// positive SEMI-definite. Semi-definite is accepted on purpose: a fit with
/// the consistency constraints or with parameters held fixed has an exactly
/// singular covariance (see check_covariance in calibration.cpp). The optional
/// "model_error" must be 6 x 6 over C11..C55 (any order), symmetric, positive
/// semi-definite, with a known method; files without it read as before.
Calibration read_calibration(const std::string& path);
/// Same from JSON text (path used in messages).
Calibration parse_calibration(const std::string& text, const std::string& path);
/// Serializes (pretty JSON, 17 significant digits so that doubles round-trip
/// exactly). The text is validated by parse_calibration before it is returned;
/// an invalid calibration (NaN, bad covariance, ...) throws NumericalError,
/// so nothing unreadable is ever written. chi2, dof, rms, n_points and
/// n_instances are written as null when fit.n_points == 0 (no data behind the
/// values: published or EMT rows).
std::string calibration_to_json(const Calibration& c);
/// calibration_to_json, then write_file_atomic: nothing partial is written.
void write_calibration(const std::string& path, const Calibration& c);

}  // namespace polyelastic
