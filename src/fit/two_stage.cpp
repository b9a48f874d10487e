// The paper's two-stage linear fit (Sect. 6.2): (i) K = n + m Phi Z_c (Eq. 27)
// by ordinary least squares, (ii) per modulus C_ij / K = r_ij + s_ij a_c
// (Eq. 28) by ordinary least squares.
//
// K is computed from the row's C11..C23 by Eq. 23 (not read from the file), so
// sum_w (C_ij / K) = 1 holds in every row and, the regressions being linear in
// their data, sum_w r = 1 and sum_w s = 0 hold exactly for the result: the
// two-stage fit lands in the gauge of DESIGN.md by construction.
//
// Covariance: the estimate is an explicit function of the data, so it is
// propagated linearly from the noise model (relative sigma per modulus, see
// fit.hpp) through both stages, including the correlations that the separate
// regressions do not see (the K of stage (ii) carries the noise of C11..C23,
// and stage (i) uses the same data).
#include <cmath>

#include <Eigen/Dense>

#include "internal.hpp"
#include "polyelastic/common/error.hpp"

namespace polyelastic::fit_detail {

namespace {

// (X^T X)^-1 X^T of a straight-line regression on t: a 2 x N matrix.
Eigen::MatrixXd line_regression_operator(const std::vector<double>& t, const char* what) {
  const Eigen::Index n = static_cast<Eigen::Index>(t.size());
  Eigen::MatrixXd X(n, 2);
  for (Eigen::Index i = 0; i < n; ++i) X.row(i) << 1.0, t[static_cast<std::size_t>(i)];
  const Eigen::Matrix2d XtX = X.transpose() * X;
  // A spread of t that is zero (or at rounding level) leaves the slope
  // undetermined; otherwise the 2 x 2 closed-form inverse is exact. (No LU
  // object: GCC 12 -O3 warns -Wmaybe-uninitialized inside Eigen's FullPivLU.)
  if (!(std::abs(XtX.determinant()) > 1e-12 * XtX(0, 0) * XtX(1, 1)))
    throw NumericalError(std::string("two-stage fit: all selected rows have the same ") + what +
                         "; the slope is not identifiable");
  return XtX.inverse() * X.transpose();
}

}  // namespace

FitResult fit_two_stage(const FitData& data, const FitOptions& o) {
  const auto& w = bulk_weights();
  const std::size_t N = data.rows();
  FitResult res;

  std::vector<double> K(N);
  for (std::size_t i = 0; i < N; ++i) {
    K[i] = 0;
    for (int j = 0; j < 6; ++j) K[i] += w[j] * data.y[i][j];  // Eq. 23
    if (!(K[i] > 0))
      throw InputError(data.where[i], 0, "K by Eq. 23 is not positive; the two-stage fit divides by K");
  }

  // (i) Eq. 27.
  const Eigen::MatrixXd L1 = line_regression_operator(data.x, "Phi Z_c");
  const Eigen::Map<const Eigen::VectorXd> Kv(K.data(), static_cast<Eigen::Index>(N));
  const Eigen::Vector2d nm = L1 * Kv;
  res.p[kIndexN] = nm[0];
  res.p[kIndexM] = nm[1];

  // (ii) Eq. 28, one regression per modulus on the ratios C / K.
  const Eigen::MatrixXd L2 = line_regression_operator(data.a, "a_c");
  Eigen::MatrixXd q(static_cast<Eigen::Index>(N), 6);
  for (std::size_t i = 0; i < N; ++i)
    for (int j = 0; j < 6; ++j) q(static_cast<Eigen::Index>(i), j) = data.y[i][j] / K[i];
  for (int j = 0; j < 6; ++j) {
    const Eigen::Vector2d rs = L2 * q.col(j);
    res.p[r_index(static_cast<Modulus>(j))] = rs[0];
    res.p[s_index(static_cast<Modulus>(j))] = rs[1];
  }

  // Noise per modulus. Each modulus takes two parameters (r, s) of the twelve
  // that are free (fourteen less the two identities above; t = 0, the
  // friction slope, is not fitted here) - the leverage sum.
  if (o.sigma_rel) {
    res.sigma_rel = *o.sigma_rel;
  } else {
    std::array<double, 6> lev;
    lev.fill(2.0);
    res.sigma_rel = estimate_sigma(data, res.p, lev, false);
  }
  res.n_free = kNumEq29Parameters - 2;
  res.leverage.fill(2.0);

  // Linear propagation: d theta / d y_ik for every datum, weighted by its
  // variance (sigma_k mu_ik)^2.
  const ModelParameters mp = ModelParameters::from_vector(res.p);
  res.cov.setZero();
  res.chi2 = 0;
  ParameterVector g;
  for (std::size_t i = 0; i < N; ++i) {
    const auto ii = static_cast<Eigen::Index>(i);
    for (int k = 0; k < 6; ++k) {
      const double mu = mp.modulus(static_cast<Modulus>(k), data.x[i], data.a[i], data.friction[i]);
      const double var = std::pow(res.sigma_rel[k] * mu, 2);
      g.setZero();
      g[kIndexN] = L1(0, ii) * w[k];
      g[kIndexM] = L1(1, ii) * w[k];
      for (int j = 0; j < 6; ++j) {
        const double dq = ((j == k ? 1.0 : 0.0) - q(ii, j) * w[k]) / K[i];
        g[r_index(static_cast<Modulus>(j))] = L2(0, ii) * dq;
        g[s_index(static_cast<Modulus>(j))] = L2(1, ii) * dq;
      }
      res.cov.noalias() += var * g * g.transpose();
      res.chi2 += std::pow((data.y[i][k] - mu) / (res.sigma_rel[k] * mu), 2);
    }
  }
  res.cov = 0.5 * (res.cov + res.cov.transpose()).eval();
  res.converged = true;
  res.message = "two-stage linear fit (paper Sect. 6.2): K = n + m Phi Z_c, then C_ij / K = r_ij + "
                "s_ij a_c, ordinary least squares; covariance by linear propagation through both stages";
  return res;
}

}  // namespace polyelastic::fit_detail
