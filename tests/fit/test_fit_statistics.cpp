// Acceptance criteria of issue 2: over repeated noise draws the empirical
// spread of every parameter is within 25 % of the mean reported sigma, the
// estimates lie within 3 reported sigma as often as a normal law says, and the
// mean estimate is unbiased (within 4 standard errors of the mean), and the
// squared Mahalanobis distance to the truth has the chi2 law the full
// covariance implies.
//
// 200 draws: the standard deviation of 200 samples has a relative error of
// 1/sqrt(2 * 199) = 5 %, so the 25 % band is five standard errors wide and a
// wrong covariance (e.g. K counted as data, sigma not rescaled, or the
// cross-stage correlations of the two-stage fit left out) is caught. Seeds are
// fixed (draw d uses seed 1000 + d).
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Dense>
#include <gsl/gsl_cdf.h>
#include <array>
#include <cstdio>

#include "polyelastic/fit/fit.hpp"
#include "synthetic.hpp"

using namespace polyelastic;

namespace {

constexpr int kDraws = 200;

void check_spread(const ModelParameters& truth, const FitOptions& o, int n_free, const char* label) {
  const auto paths = synthetic::campaign_paths(40, 0, 0.0);
  const auto sigma = synthetic::default_sigma_rel();
  Eigen::Matrix<double, kNumModelParameters, 1> sum = Eigen::VectorXd::Zero(kNumModelParameters),
                                                sum2 = sum, sum_sigma = sum;
  std::array<int, kNumModelParameters> beyond3{};
  double sum_d2 = 0, max_d2 = 0;  // draws with |estimate - truth| > 3 sigma
  const ParameterVector t = truth.to_vector();
  for (int d = 0; d < kDraws; ++d) {
    const auto trajs = synthetic::make_campaign(truth, paths, sigma, 1000 + static_cast<std::uint64_t>(d));
    FitSummary s;
    const Calibration c = fit_calibration(trajs, o, &s);
    ASSERT_EQ(s.status, FitStatus::Converged) << s.message;
    const ParameterVector dev = c.params.to_vector() - t;
    sum += dev;
    sum2 += dev.cwiseProduct(dev);
    sum_sigma += c.covariance->diagonal().cwiseSqrt();
    {
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Eigen::MatrixXd(*c.covariance));
      const double top = es.eigenvalues().maxCoeff();
      double d2 = 0;
      for (int k = 0; k < kNumModelParameters; ++k)
        if (es.eigenvalues()[k] > 1e-10 * top)
          d2 += std::pow(es.eigenvectors().col(k).dot(Eigen::VectorXd(dev)), 2) / es.eigenvalues()[k];
      sum_d2 += d2;
      max_d2 = std::max(max_d2, d2);
    }
    for (int k = 0; k < kNumModelParameters; ++k)
      if (std::abs(dev[k]) > 3 * std::sqrt((*c.covariance)(k, k))) ++beyond3[k];
  }
  std::printf("[%s] %d draws: parameter, truth, mean - truth, empirical sd, mean reported sigma, ratio, "
              "draws beyond 3 sigma\n",
              label, kDraws);
  // The whole covariance, correlations included: d2 = (p - t)^T Cov^+ (p - t)
  // is chi2(n_free), mean n_free, sd of the mean sqrt(2 n_free / 200); and no
  // draw beyond the 1 - 1e-5 quantile (false alarm 0.2 % for 200 draws).
  const double mean_d2 = sum_d2 / kDraws;
  const double q = gsl_cdf_chisq_Pinv(1 - 1e-5, n_free);
  std::printf("[%s] Mahalanobis d2: mean %.3f (chi2(%d): %d +- %.3f), max %.2f (1e-5 tail: %.2f)\n", label,
              mean_d2, n_free, n_free, std::sqrt(2.0 * n_free / kDraws), max_d2, q);
  EXPECT_NEAR(mean_d2, n_free, 4 * std::sqrt(2.0 * n_free / kDraws)) << label;
  EXPECT_LT(max_d2, q) << label;
  for (int k = 0; k < kNumModelParameters; ++k) {
    const double mean = sum[k] / kDraws;
    const double sd = std::sqrt((sum2[k] - kDraws * mean * mean) / (kDraws - 1));
    const double reported = sum_sigma[k] / kDraws;
    const double ratio = sd / reported;
    std::printf("[%s] %-6s %9.5f %+10.2e %10.3e %10.3e %6.3f %3d\n", label, parameter_names()[k].c_str(),
                t[k], mean, sd, reported, ratio, beyond3[k]);
    // "Recovered within 3 sigma": expected 0.27 % of draws (0.54 of 200);
    // five or more has probability 2e-4 under a right covariance.
    EXPECT_LE(beyond3[k], 4) << label << " " << parameter_names()[k];
    EXPECT_GT(ratio, 0.75) << label << " " << parameter_names()[k];
    EXPECT_LT(ratio, 1.25) << label << " " << parameter_names()[k];
    EXPECT_LT(std::abs(mean), 4 * sd / std::sqrt(kDraws)) << label << " bias of " << parameter_names()[k];
  }
}

}  // namespace

TEST(FitStatistics, JointSpreadMatchesReportedSigma) {
  // The paper's row as printed (sum_w s != 0), in the gauge sum_w r = 1.
  check_spread(canonical_gauge(synthetic::paper_dodecahedra()), FitOptions{}, 13, "joint");
}

TEST(FitStatistics, ConstrainedJointSpreadMatchesReportedSigma) {
  FitOptions o;
  o.constraints = true;
  check_spread(synthetic::consistent_dodecahedra(), o, 10, "joint+constraints");
}

TEST(FitStatistics, TwoStageSpreadMatchesReportedSigma) {
  FitOptions o;
  o.method = FitMethod::TwoStage;
  check_spread(synthetic::consistent_dodecahedra(), o, 12, "two-stage");
}
