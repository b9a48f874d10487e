#pragma once
// Internals of the fit module shared by the joint and the two-stage fits.
#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "polyelastic/fit/fit.hpp"

namespace polyelastic::fit_detail {

using Matrix14 = Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>;

/// The selected rows of all files, as the fits see them.
struct FitData {
  std::vector<double> x;                    ///< Phi Z_c per row
  std::vector<double> a;                    ///< a_c per row
  std::vector<double> friction;             ///< interparticle friction mu per row (the file's mu)
  std::vector<std::array<double, 6>> y;     ///< C11..C55 / E* per row
  std::vector<std::string> where;           ///< "file:line" per row, for messages
  std::vector<std::string> packing;         ///< packing_key of the row's trajectory
  std::array<bool, 6> use{};                ///< moduli that enter the fit
  std::size_t rows() const { return x.size(); }
  int points() const;
};

struct FitResult {
  ParameterVector p = ParameterVector::Zero();
  Matrix14 cov = Matrix14::Zero();
  std::array<double, 6> sigma_rel{};
  /// Leverage sum per modulus at the optimum (trace of the hat matrix over
  /// that modulus' data): the fit's degrees of freedom taken from it.
  std::array<double, 6> leverage{};
  /// Correlated weights: the residual covariance R they used (relative, C11..C55).
  Eigen::Matrix<double, 6, 6> correlation = Eigen::Matrix<double, 6, 6>::Zero();
  int n_free = 0;
  double chi2 = 0;
  int iterations = 0;
  int reweightings = 0;
  bool converged = false;
  std::string message;
};

/// sum_w s = 0 holds exactly: imposed (s_K_zero, constraints) or by
/// construction (two-stage).
bool s_K_imposed(const FitOptions& o);

/// Linear relations C p = d imposed exactly (gauge, and with constraints the
/// consistency relations), one per row of C.
void relations(const FitOptions& o, Eigen::MatrixXd* C, Eigen::VectorXd* d);

/// Relative noise sigma_j per modulus from relative residuals (y - mu) / mu
/// with the given leverage sums per modulus (RSS / (N - H)).
std::array<double, 6> estimate_sigma(const FitData& data, const ParameterVector& p,
                                     const std::array<double, 6>& leverage, bool robust);

FitResult fit_two_stage(const FitData& data, const FitOptions& o);
FitResult fit_joint(const FitData& data, const FitOptions& o, const ParameterVector& start);

/// Smallest relative error the noise model accepts: noiseless synthetic data
/// give residuals at rounding level, which must not become infinite weights.
inline constexpr double kSigmaFloor = 1e-12;

}  // namespace polyelastic::fit_detail
