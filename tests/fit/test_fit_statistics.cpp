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
#include <random>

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
    // Eq. 29's 14 parameters: these fits hold the friction slope t at 0 (exact, zero variance).
    for (int k = 0; k < kNumEq29Parameters; ++k)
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
  for (int k = 0; k < kNumEq29Parameters; ++k) {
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

TEST(FitStatistics, JointWithSKZeroSpreadMatchesReportedSigma) {
  // sum_w s = 0 imposed (Eq. 27) on a model that has it.
  FitOptions o;
  o.s_K_zero = true;
  check_spread(synthetic::consistent_dodecahedra(), o, 12, "joint, s_K = 0");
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

namespace {

// Relative misfit correlated across the moduli of a state, as the DEM rows'
// is (C22, C44, C55 together, C12 against them; docs/calibrate.md, "Model
// error"), with C12 the noisiest: the case correlated weights are for.
Eigen::Matrix<double, 6, 6> correlated_misfit() {
  const std::array<double, 6> sd = {0.01, 0.02, 0.06, 0.03, 0.03, 0.025};
  Eigen::Matrix<double, 6, 6> rho = Eigen::Matrix<double, 6, 6>::Identity();
  auto set = [&](int a, int b, double v) { rho(a, b) = rho(b, a) = v; };
  set(1, 4, 0.8);   // C22 - C44
  set(1, 5, 0.5);   // C22 - C55
  set(4, 5, 0.5);   // C44 - C55
  set(2, 1, -0.7);  // C12 against C22
  set(2, 4, -0.6);  // and C44
  set(0, 1, 0.4);
  set(3, 2, 0.3);
  Eigen::Matrix<double, 6, 6> R;
  for (int a = 0; a < 6; ++a)
    for (int b = 0; b < 6; ++b) R(a, b) = rho(a, b) * sd[a] * sd[b];
  return R;
}

}  // namespace

TEST(FitStatistics, CorrelatedWeightsAreHonestAndTighterUnderCorrelatedMisfit) {
  // 100 draws of the consistent model (sum_w s = 0) with the misfit above.
  // Correlated weights must (a) recover R, (b) report a covariance whose
  // Mahalanobis distances have the chi2(12) law, and (c) scatter less than
  // the independent fit does (GLS is the efficient estimator; the independent
  // fit is unbiased but not efficient).
  constexpr int kN = 100;
  const ModelParameters truth = synthetic::consistent_dodecahedra();
  const ParameterVector t = truth.to_vector();
  const auto base = synthetic::make_campaign(truth, synthetic::campaign_paths(40, 0, 0.0),
                                             std::array<double, 6>{0, 0, 0, 0, 0, 0}, 1);
  const Eigen::Matrix<double, 6, 6> R = correlated_misfit();
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(R);
  ASSERT_EQ(llt.info(), Eigen::Success);  // a valid covariance
  const Eigen::Matrix<double, 6, 6> L = llt.matrixL();
  FitOptions ind, cor;
  ind.s_K_zero = cor.s_K_zero = true;
  ind.packing_jackknife = cor.packing_jackknife = false;
  ind.model_error = cor.model_error = ModelErrorMethod::None;
  cor.weights = FitWeights::Correlated;
  std::mt19937_64 rng(4242);
  std::normal_distribution<double> normal;
  double sum_d2 = 0, sum_n_ind = 0, sum2_n_ind = 0, sum_n_cor = 0, sum2_n_cor = 0;
  Eigen::Matrix<double, 6, 6> mean_R = Eigen::Matrix<double, 6, 6>::Zero();
  for (int d = 0; d < kN; ++d) {
    auto trajs = base;
    for (auto& tr : trajs)
      for (auto& r : tr.rows) {
        Eigen::Matrix<double, 6, 1> z;
        for (int j = 0; j < 6; ++j) z[j] = normal(rng);
        const Eigen::Matrix<double, 6, 1> e = L * z;
        double* c[6] = {&r.C11, &r.C22, &r.C12, &r.C23, &r.C44, &r.C55};
        for (int j = 0; j < 6; ++j) *c[j] *= 1 + e[j];
        r.K = (r.C11 + 2 * r.C22 + 4 * r.C12 + 2 * r.C23) / 9;
      }
    FitSummary si, sc;
    const Calibration ci = fit_calibration(trajs, ind, &si);
    const Calibration cc = fit_calibration(trajs, cor, &sc);
    ASSERT_EQ(sc.status, FitStatus::Converged) << sc.message;
    mean_R += sc.weight_covariance / kN;
    const ParameterVector dev = cc.params.to_vector() - t;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(*cc.covariance);
    const double top = es.eigenvalues().maxCoeff();
    for (int k = 0; k < kNumModelParameters; ++k)
      if (es.eigenvalues()[k] > 1e-10 * top)
        sum_d2 += std::pow(es.eigenvectors().col(k).dot(Eigen::VectorXd(dev)), 2) / es.eigenvalues()[k];
    const double ni = ci.params.n - truth.n, nc = cc.params.n - truth.n;
    sum_n_ind += ni;
    sum2_n_ind += ni * ni;
    sum_n_cor += nc;
    sum2_n_cor += nc * nc;
  }
  for (int a = 0; a < 6; ++a) {
    EXPECT_NEAR(std::sqrt(mean_R(a, a) / R(a, a)), 1.0, 0.1) << kModulusNames[a];
    for (int b = 0; b < a; ++b)
      EXPECT_NEAR(mean_R(a, b) / std::sqrt(mean_R(a, a) * mean_R(b, b)), R(a, b) / std::sqrt(R(a, a) * R(b, b)),
                  0.05)
          << kModulusNames[a] << "-" << kModulusNames[b];
  }
  const double mean_d2 = sum_d2 / kN;
  // 12 free parameters; the sd of the mean of chi2(12) over 100 draws is 0.49.
  std::printf("[correlated] mean d2 %.2f (chi2(12): 12 +- %.2f); sd of n: independent %.4f, correlated %.4f\n",
              mean_d2, std::sqrt(24.0 / kN), std::sqrt(sum2_n_ind / kN), std::sqrt(sum2_n_cor / kN));
  EXPECT_NEAR(mean_d2, 12, 4 * std::sqrt(24.0 / kN));
  EXPECT_LT(std::sqrt(sum2_n_cor / kN), std::sqrt(sum2_n_ind / kN));
  EXPECT_LT(std::abs(sum_n_cor / kN), 4 * std::sqrt(sum2_n_cor / kN) / std::sqrt(kN));  // unbiased
}
