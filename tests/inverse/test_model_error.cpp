// Model error of Eq. 29 as a correlated covariance in the inverter
// (V = D_meas + R_model + J_p Sigma_p J_p^T, docs/inverse.md): a synthetic
// case whose moduli scatter about Eq. 29 with a known, strongly correlated
// relative covariance R (shaped like the residuals of the quick sphere
// campaign: C22, C44, C55 moving together, C12 against them). The intervals
// computed with R cover the truth at the nominal rate; with only the diagonal
// of R (the same marginal sigmas, treated as independent) they do not.
#include <cmath>
#include <memory>

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <gtest/gtest.h>

#include <Eigen/Cholesky>

#include "polyelastic/inverse/inverse.hpp"
#include "test_support.hpp"

using namespace polyelastic;

namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;

// One-factor correlation: corr_jk = l_j l_k (j != k), positive definite for
// |l_j| < 1. Loadings give C22-C44 0.87, C22-C55 0.90, C44-C55 0.87,
// C12-C22 -0.76, C12-C44 -0.74, close to the quick campaign's residuals.
Mat6 correlated_model_error(double scale) {
  const double sd[6] = {0.03, 0.06, 0.15, 0.12, 0.10, 0.07};
  const double l[6] = {0.3, 0.95, -0.8, 0.2, 0.92, 0.95};
  Mat6 R;
  for (int j = 0; j < 6; ++j)
    for (int k = 0; k < 6; ++k) R(j, k) = scale * scale * sd[j] * sd[k] * (j == k ? 1.0 : l[j] * l[k]);
  return R;
}

// A calibration's model error: R, from n_rows states, scalar growth beta.
ModelErrorCovariance model_error(const Mat6& R, int n_rows, double beta = 0) {
  ModelErrorCovariance me;
  me.matrix = R;
  me.method = "training-residuals";
  me.n_rows = n_rows;
  me.ac_beta = beta;
  return me;
}

struct Coverage {
  int n = 0, zc = 0, ac = 0, failed = 0;
  double chi2 = 0;
  int n_hi = 0, zc_hi = 0;  // the states with a_c >= 0.2
  int n_klo = 0, zc_klo = 0;  // the states with K = n + m Phi Z_c below k_split
};

bool covers(const Estimate& e, double truth) { return e.available && e.lower <= truth && truth <= e.upper; }

// States (x, a_c, Phi) drawn uniformly; moduli C_j = f_j (1 + e_j) with e the
// model error of `truth` (its matrix R = L L^T and growth law: e = S L xi, S
// at the state's a_c and K = n + m x), inverted with the calibration's `used`.
Coverage run_states(const Calibration& truth_cal, const ModelErrorCovariance& truth, const ModelErrorCovariance& used,
                    int N, unsigned long seed, int mc_samples = 0, double k_split = 0) {
  Calibration cal = truth_cal;
  cal.published = false;
  cal.model_error = used;
  InverseOptions opt;
  opt.monte_carlo_samples = mc_samples;
  const Inverter inv(cal, opt);
  EXPECT_TRUE(inv.uses_model_error());
  const Mat6 L = Eigen::LLT<Mat6>(truth.matrix).matrixL();
  std::unique_ptr<gsl_rng, void (*)(gsl_rng*)> rng(gsl_rng_alloc(gsl_rng_mt19937), gsl_rng_free);
  gsl_rng_set(rng.get(), seed);
  Coverage c;
  for (int t = 0; t < N; ++t) {
    const double x = gsl_ran_flat(rng.get(), 4.0, 8.0);
    const double a = gsl_ran_flat(rng.get(), 0.0, 0.4);
    const double phi = gsl_ran_flat(rng.get(), 0.55, 0.65);
    Eigen::Matrix<double, 6, 1> xi;
    for (int j = 0; j < 6; ++j) xi[j] = gsl_ran_gaussian(rng.get(), 1.0);
    const double K = cal.params.n + cal.params.m * x;
    const Eigen::Matrix<double, 6, 1> e = truth.growth(a, K) * (L * xi);
    Measurement m;
    m.id = "t" + std::to_string(t);
    m.phi = phi;
    for (int j = 0; j < 6; ++j) {
      const auto id = static_cast<Modulus>(j);
      m.set(id, cal.params.modulus(id, x, a, 0.0) * (1 + e[j]), 0.0);  // no error beyond the model's
    }
    const InverseResult r = inv.invert(m, static_cast<std::uint64_t>(t));
    if (r.status != InverseStatus::kConverged) {
      ++c.failed;
      continue;
    }
    ++c.n;
    const bool zc_in = covers(r.zc, x / phi);
    c.zc += zc_in;
    c.ac += covers(r.ac, a);
    if (a >= 0.2) {
      ++c.n_hi;
      c.zc_hi += zc_in;
    }
    if (K < k_split) {
      ++c.n_klo;
      c.zc_klo += zc_in;
    }
    c.chi2 += r.chi2;
  }
  return c;
}

// The same with the scalar law: the draws' covariance is (1 + beta_true a^2)
// R_true at a_c = a; the calibration's is R_used with ac_beta = beta_used.
Coverage run(const Calibration& truth_cal, const Mat6& R_true, const Mat6& R_used, int N, unsigned long seed,
             int mc_samples = 0, double beta_true = 0, double beta_used = 0) {
  return run_states(truth_cal, model_error(R_true, 1000, beta_true), model_error(R_used, 1000, beta_used), N, seed,
                    mc_samples);
}

}  // namespace

// Binomial spread of a 95 % coverage over N = 2000 states: sd = sqrt(0.95 *
// 0.05 / 2000) = 0.49 %; the band [92.8 %, 97.2 %] is +-4.5 sd (the linearized
// interval itself is exact only to first order in the 3-15 % errors).
TEST(ModelError, FullCovarianceCoversAtNominalRateAndDiagonalDoesNot) {
  const Calibration cal = test::dodecahedra_calibration();
  const Mat6 R = correlated_model_error(1.0);
  const int N = 2000;
  const Coverage full = run(cal, R, R, N, 20261213);
  const Mat6 D = Mat6(R.diagonal().asDiagonal());
  const Coverage diag = run(cal, R, D, N, 20261213);  // the same states and draws
  std::printf("correlated model error, %d states: full R coverage Z_c %.3f a_c %.3f mean chi2 %.2f (dof 4); "
              "diagonal of R: Z_c %.3f a_c %.3f mean chi2 %.2f\n",
              N, double(full.zc) / full.n, double(full.ac) / full.n, full.chi2 / full.n, double(diag.zc) / diag.n,
              double(diag.ac) / diag.n, diag.chi2 / diag.n);
  ASSERT_EQ(full.failed, 0);
  ASSERT_EQ(diag.failed, 0);
  EXPECT_NEAR(double(full.zc) / full.n, 0.95, 0.022);
  EXPECT_NEAR(double(full.ac) / full.n, 0.95, 0.022);
  // chi2 ~ chi2_4 when V is right: mean 4, sd of the mean sqrt(8/2000) = 0.063.
  EXPECT_NEAR(full.chi2 / full.n, 4.0, 0.3);
  // The diagonal treatment is wrong in shape, not scale: both are covered
  // below 95 % (Z_c 82 %, a_c 90 % with this seed), far outside the binomial
  // spread of a right interval (Z_c more than 10 sd, a_c more than 6 sd below).
  EXPECT_LT(double(diag.zc) / diag.n, 0.95 - 10 * 0.0049);
  EXPECT_LT(double(diag.ac) / diag.n, 0.95 - 6 * 0.0049);
}

// The same with errors a tenth as large: the first-order (linearized)
// intervals are then exact to well within the binomial spread.
TEST(ModelError, SmallCorrelatedErrorCoversWithinBinomialSpread) {
  const Calibration cal = test::dodecahedra_calibration();
  const Mat6 R = correlated_model_error(0.1);
  const Coverage full = run(cal, R, R, 2000, 777);
  const Coverage diag = run(cal, R, Mat6(R.diagonal().asDiagonal()), 2000, 777);
  EXPECT_NEAR(double(full.zc) / full.n, 0.95, 0.016);  // +-3.3 sd
  EXPECT_NEAR(double(full.ac) / full.n, 0.95, 0.016);
  EXPECT_LT(double(diag.zc) / diag.n, 0.95 - 10 * 0.0049);
  EXPECT_LT(double(diag.ac) / diag.n, 0.95 - 6 * 0.0049);
}

// Monte-Carlo intervals draw the model error from R too.
TEST(ModelError, MonteCarloDrawsTheModelError) {
  const Calibration cal = test::dodecahedra_calibration();
  const Mat6 R = correlated_model_error(0.5);
  const Coverage mc = run(cal, R, R, 300, 99, 400);
  ASSERT_EQ(mc.failed, 0);
  // 300 states: sd of a 95 % coverage 1.26 %; +-4 sd.
  EXPECT_NEAR(double(mc.zc) / mc.n, 0.95, 0.05);
  EXPECT_NEAR(double(mc.ac) / mc.n, 0.95, 0.05);
}

// A model error that grows with the anisotropy, (1 + beta a_c^2) R
// (ModelErrorCovariance::ac_beta): with the growth the intervals cover at the
// nominal rate at small and at large a_c; one R of the same average size
// (the mean of 1 + beta a^2 over a in [0, 0.4]) covers too much at small a_c
// and too little at large a_c, with the total close to 95 %.
TEST(ModelError, GrowthWithAnisotropyCoversAtSmallAndLargeAc) {
  const Calibration cal = test::dodecahedra_calibration();
  const double beta = 25;  // sd x 2.2 at a_c = 0.4; measured: 7-35 (docs/calibrate.md)
  const Mat6 R = correlated_model_error(0.3);
  const double mean_w = 1 + beta * 0.16 / 3;  // E[1 + beta a^2], a uniform on [0, 0.4]
  const int N = 2000;
  const Coverage grow = run(cal, R, R, N, 515, 0, beta, beta);
  const Coverage flat = run(cal, R, mean_w * R, N, 515, 0, beta, 0);  // same states and draws
  ASSERT_EQ(grow.failed, 0);
  ASSERT_EQ(flat.failed, 0);
  const int n_lo = grow.n - grow.n_hi;
  const double g_lo = double(grow.zc - grow.zc_hi) / n_lo, g_hi = double(grow.zc_hi) / grow.n_hi;
  const double f_lo = double(flat.zc - flat.zc_hi) / n_lo, f_hi = double(flat.zc_hi) / flat.n_hi;
  std::printf("Z_c coverage, a_c < 0.2 (%d states) / a_c >= 0.2 (%d): with the growth %.3f / %.3f, "
              "one R %.3f / %.3f\n", n_lo, grow.n_hi, g_lo, g_hi, f_lo, f_hi);
  // ~1000 states per half: binomial sd 0.69 %; +-4 sd.
  EXPECT_NEAR(g_lo, 0.95, 0.028);
  EXPECT_NEAR(g_hi, 0.95, 0.028);
  EXPECT_GT(f_lo, 0.95 + 4 * 0.0069);
  EXPECT_LT(f_hi, 0.95 - 4 * 0.0069);
}

// Exact data, model error only: the covariance of the estimate is that of the
// data, so the sigmas scale by exactly sqrt(1 + beta a_c^2).
TEST(ModelError, GrowthScalesTheSigmasBySqrtOfItsFactor) {
  Calibration cal = test::dodecahedra_calibration();
  cal.covariance.reset();
  cal.model_error = model_error(correlated_model_error(1.0), 100);
  Calibration grown = cal;
  grown.model_error->ac_beta = 30;
  const Inverter flat(cal, InverseOptions{}), grow(grown, InverseOptions{});
  Measurement m = test::exact_measurement(cal.params, 6.0, 0.35);
  for (int j = 0; j < 6; ++j) m.sigma[static_cast<std::size_t>(j)] = 0.0;
  const InverseResult a = flat.invert(m), b = grow.invert(m);
  ASSERT_EQ(a.status, InverseStatus::kConverged) << a.message;
  ASSERT_EQ(b.status, InverseStatus::kConverged) << b.message;
  const double f = std::sqrt(1 + 30 * 0.35 * 0.35);
  EXPECT_NEAR(b.ac.value, 0.35, 1e-9);
  EXPECT_NEAR(b.phi_zc.sigma / a.phi_zc.sigma, f, 1e-6 * f);
  EXPECT_NEAR(b.ac.sigma / a.ac.sigma, f, 1e-6 * f);
}

// Zero measurement sigma needs the model error: without it the row is refused.
TEST(ModelError, ZeroSigmaWithoutModelErrorIsRefused) {
  const Calibration cal = test::dodecahedra_calibration();
  const Inverter inv(cal, InverseOptions{});
  Measurement m = test::exact_measurement(cal.params, 6.0, 0.2);
  for (int j = 0; j < 6; ++j) m.sigma[static_cast<std::size_t>(j)] = 0.0;
  const InverseResult r = inv.invert(m);
  EXPECT_EQ(r.status, InverseStatus::kFailed);
  EXPECT_NE(r.message.find("invalid value or sigma"), std::string::npos) << r.message;
}

// K given with C11..C23: its model error is the Eq. 23 combination of theirs,
// so V is singular without measurement noise on K; with it the row inverts.
TEST(ModelError, KIsCoveredThroughEq23) {
  Calibration cal = test::dodecahedra_calibration();
  cal.model_error = model_error(correlated_model_error(1.0), 100);
  const Inverter inv(cal, InverseOptions{});
  Measurement m = test::exact_measurement(cal.params, 6.0, 0.2, true);
  for (int j = 0; j < 6; ++j) m.sigma[static_cast<std::size_t>(j)] = 0.0;
  m.sigma[static_cast<std::size_t>(Modulus::K)] = 0.01 * m.value[static_cast<std::size_t>(Modulus::K)];
  const InverseResult r = inv.invert(m);
  ASSERT_EQ(r.status, InverseStatus::kConverged) << r.message;
  EXPECT_NEAR(r.phi_zc.value, 6.0, 1e-6);
  EXPECT_NEAR(r.ac.value, 0.2, 1e-6);
  EXPECT_EQ(r.dof, 5);
}

// The common mode's own growth as K falls (ModelErrorCovariance: s_c^2 =
// (k_ref/K)^(2 gamma), gamma = 1, a constant absolute misfit; no growth with
// a_c): with that law the Z_c intervals cover at the nominal rate below and
// above k_ref; with one R of the same average size (the mean of the factor over
// the states) they cover too little at small K and too much at large K.
TEST(ModelError, CommonModeGrowthWithFallingKCoversAtSmallAndLargeK) {
  const Calibration cal = test::dodecahedra_calibration();
  ModelErrorCovariance law = model_error(correlated_model_error(0.3), 1000);
  law.ac_beta_common = 0.0;
  law.k_gamma = 1.0;
  law.k_ref = 0.4;  // K = n + m x runs from 0.20 (x = 4) to 0.78 (x = 8)
  // E[(k_ref/K)^2] for x uniform on [4, 8]: k_ref^2 / (K(4) K(8)).
  const double K4 = cal.params.n + 4 * cal.params.m, K8 = cal.params.n + 8 * cal.params.m;
  const double mean_w = law.k_ref * law.k_ref / (K4 * K8);
  const ModelErrorCovariance flat = model_error(mean_w * law.matrix, 1000);
  const int N = 2000;
  const Coverage grow = run_states(cal, law, law, N, 616, 0, law.k_ref);
  const Coverage one = run_states(cal, law, flat, N, 616, 0, law.k_ref);  // same states and draws
  ASSERT_EQ(grow.failed, 0);
  ASSERT_EQ(one.failed, 0);
  const int n_khi = grow.n - grow.n_klo;
  const double g_lo = double(grow.zc_klo) / grow.n_klo, g_hi = double(grow.zc - grow.zc_klo) / n_khi;
  const double f_lo = double(one.zc_klo) / one.n_klo, f_hi = double(one.zc - one.zc_klo) / n_khi;
  std::printf("Z_c coverage, K < %.2f (%d states) / K >= %.2f (%d): with the law %.3f / %.3f, one R %.3f / %.3f\n",
              law.k_ref, grow.n_klo, law.k_ref, n_khi, g_lo, g_hi, f_lo, f_hi);
  // 700-1300 states per part: binomial sd 0.6-0.8 %; +-4 sd of the larger.
  EXPECT_NEAR(g_lo, 0.95, 0.033);
  EXPECT_NEAR(g_hi, 0.95, 0.033);
  EXPECT_LT(f_lo, 0.95 - 4 * 0.0082);
  EXPECT_GT(f_hi, 0.95 + 4 * 0.0061);
}

// Monte-Carlo intervals draw the model error with the common mode's own law
// (S R S at the estimate): at a small-K state with the law of the test above,
// their Phi Z_c sigma matches the linearized one (400 draws: sd of a sigma
// estimate 3.5 %; the band 15 % also takes the nonlinearity of a 10 % error),
// and both exceed the sigma without the law by its factor's square root.
TEST(ModelError, MonteCarloDrawsTheCommonModeLaw) {
  Calibration cal = test::dodecahedra_calibration();
  cal.published = false;
  cal.covariance.reset();
  ModelErrorCovariance law = model_error(correlated_model_error(0.3), 1000);
  law.ac_beta_common = 0.0;
  law.k_gamma = 1.0;
  law.k_ref = 0.4;
  Calibration none = cal;
  none.model_error = model_error(law.matrix, 1000);
  cal.model_error = law;
  Measurement m = test::exact_measurement(cal.params, 4.5, 0.25);  // K = 0.2745
  for (int j = 0; j < 6; ++j) m.sigma[static_cast<std::size_t>(j)] = 0.0;
  InverseOptions mc_opt;
  mc_opt.monte_carlo_samples = 400;
  const InverseResult lin = Inverter(cal, InverseOptions{}).invert(m);
  const InverseResult mc = Inverter(cal, mc_opt).invert(m, 7);
  const InverseResult flat = Inverter(none, InverseOptions{}).invert(m);
  ASSERT_EQ(lin.status, InverseStatus::kConverged) << lin.message;
  ASSERT_EQ(mc.status, InverseStatus::kConverged) << mc.message;
  ASSERT_EQ(flat.status, InverseStatus::kConverged) << flat.message;
  std::printf("Phi Z_c sigma at K = 0.27: linearized %.4f, Monte Carlo %.4f, without the law %.4f (factor %.3f)\n",
              lin.phi_zc.sigma, mc.phi_zc.sigma, flat.phi_zc.sigma, 0.4 / 0.2745);
  EXPECT_NEAR(mc.phi_zc.sigma / lin.phi_zc.sigma, 1.0, 0.15);
  EXPECT_GT(lin.phi_zc.sigma, 1.2 * flat.phi_zc.sigma);  // the common mode's sd x 0.4/0.2745 = 1.46
}
