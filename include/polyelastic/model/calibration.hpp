#pragma once
// A calibration: the parameters of Eq. 29 for one particle shape and stiffness
// ratio, with their covariance and how they were obtained. Stored as JSON
// (schema "polyelastic.calibration/1", documented in docs/formats.md).
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "polyelastic/model/model.hpp"

namespace polyelastic {

inline constexpr const char* kCalibrationSchema = "polyelastic.calibration/1";

struct FitDiagnostics {
  std::string method;        ///< "ceres-joint", "two-stage", "published", "emt"
  double chi2 = 0;           ///< weighted sum of squares at the optimum
  int dof = 0;               ///< data points minus free parameters
  double rms = 0;            ///< RMS relative residual of the moduli
  int n_points = 0;          ///< moduli values used
  int n_instances = 0;       ///< trajectory rows used
  double phi_zc_min = 0, phi_zc_max = 0;  ///< calibrated range of Phi Z_c
  double ac_min = 0, ac_max = 0;          ///< calibrated range of a_c
  std::vector<double> frictions;          ///< interparticle frictions in the fit
  bool constraints = false;               ///< consistency relations imposed
  std::string loss = "none";              ///< robust loss used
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
  bool published = false;               ///< values copied from a publication
  std::string provenance_json = "{}";   ///< free-form JSON object (source, command, date, ...)
};

/// Reads and validates a calibration file. Throws InputError naming the file
/// and the key for: unreadable file, invalid JSON, wrong schema, missing keys,
/// wrong types, non-finite numbers, m <= 0, a covariance that is not square of
/// the right order or not symmetric positive definite.
Calibration read_calibration(const std::string& path);
/// Same from JSON text (path used in messages).
Calibration parse_calibration(const std::string& text, const std::string& path);
/// Serializes (pretty JSON) and writes atomically.
std::string calibration_to_json(const Calibration& c);
void write_calibration(const std::string& path, const Calibration& c);

}  // namespace polyelastic
