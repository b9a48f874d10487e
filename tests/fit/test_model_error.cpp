// The fit's model-error covariance (fit.hpp, "Model error"): recovered from
// residuals with a known correlated relative scatter; its diagonal is the
// dof-corrected sigma_j^2 exactly; leave-one-friction-out sees a variation
// between frictions that the in-sample residuals hide.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <Eigen/Cholesky>

#include "polyelastic/common/error.hpp"
#include "polyelastic/fit/fit.hpp"
#include "polyelastic/model/calibration.hpp"
#include "synthetic.hpp"

using namespace polyelastic;

namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;

Mat6 known_model_error() {
  const double sd[6] = {0.02, 0.04, 0.08, 0.06, 0.05, 0.04};
  const double l[6] = {0.3, 0.95, -0.8, 0.2, 0.92, 0.95};  // one-factor correlation l_j l_k
  Mat6 R;
  for (int j = 0; j < 6; ++j)
    for (int k = 0; k < 6; ++k) R(j, k) = sd[j] * sd[k] * (j == k ? 1.0 : l[j] * l[k]);
  return R;
}

// Noiseless synthetic paths, then C_j *= 1 + (L xi)_j per row (R = L L^T);
// `tilt` scales the a_c dependence per friction: C_j *= 1 + tilt (mu - 0.3) s_j a_c / (r_j + s_j a_c)
// is a friction-dependent s_ij, the between-friction variation Eq. 29 does not have.
// `beta`: the scatter of a row grows with its anisotropy, covariance (1 + beta a_c^2) R.
// `beta_c` (< 0: = beta) and `gamma`: the common mode's own law, covariance S R S
// with S = ModelErrorCovariance::growth_matrix((1 + beta_c a^2)(k_ref/K)^(2 gamma),
// 1 + beta a^2), K = n + m Phi Z_c, k_ref = kKRef.
constexpr double kKRef = 0.4;
// `independent`: every row's state redrawn, Phi Z_c uniform in [4.2, 7] and a_c
// in [0, 0.4] independently (its moduli Eq. 29's there), so that K and a_c do
// not move together as they do along a path.
std::vector<Trajectory> campaign(const Mat6& R, int n_pre, std::uint64_t seed, double tilt = 0, double beta = 0,
                                 double beta_c = -1, double gamma = 0, bool independent = false) {
  if (beta_c < 0) beta_c = beta;
  const ModelParameters p = synthetic::consistent_dodecahedra();
  std::array<double, 6> zero{};
  auto trajs = synthetic::make_campaign(p, synthetic::campaign_paths(n_pre, 0, 0.0), zero, seed);
  const Mat6 L = Eigen::LLT<Mat6>(R).matrixL();
  synthetic::Rng rng(seed + 17);
  for (auto& t : trajs) {
    const double mu = *t.meta_number("mu");
    for (auto& r : t.rows) {
      if (independent) {
        r.zc = (4.2 + 2.8 * rng.uniform()) / r.phi;
        r.ac = 0.4 * rng.uniform();
        r.C11 = p.modulus(Modulus::C11, r.phi_zc(), r.ac, 0.0);
        r.C22 = p.modulus(Modulus::C22, r.phi_zc(), r.ac, 0.0);
        r.C12 = p.modulus(Modulus::C12, r.phi_zc(), r.ac, 0.0);
        r.C23 = p.modulus(Modulus::C23, r.phi_zc(), r.ac, 0.0);
        r.C44 = p.modulus(Modulus::C44, r.phi_zc(), r.ac, 0.0);
        r.C55 = p.modulus(Modulus::C55, r.phi_zc(), r.ac, 0.0);
      }
      Eigen::Matrix<double, 6, 1> xi;
      for (int j = 0; j < 6; ++j) xi[j] = rng.gauss();
      const double K = p.n + p.m * r.phi_zc();
      const Mat6 S = ModelErrorCovariance::growth_matrix(
          (1 + beta_c * r.ac * r.ac) * std::pow(kKRef / K, 2 * gamma), 1 + beta * r.ac * r.ac,
          {true, true, true, true, true, true});
      const Eigen::Matrix<double, 6, 1> e = S * (L * xi);
      double* c[6] = {&r.C11, &r.C22, &r.C12, &r.C23, &r.C44, &r.C55};
      const auto rr = p.r.as_array(), ss = p.s.as_array();
      for (int j = 0; j < 6; ++j) {
        const double g = rr[static_cast<std::size_t>(j)] + ss[static_cast<std::size_t>(j)] * r.ac;
        *c[j] *= (1 + e[j]) * (1 + tilt * (mu - 0.3) * ss[static_cast<std::size_t>(j)] * r.ac / g);
      }
      r.K = (r.C11 + 2 * r.C22 + 4 * r.C12 + 2 * r.C23) / 9;
    }
  }
  return trajs;
}

}  // namespace

// 4 paths x 100 rows = 400 rows. Sampling sd of a variance estimate:
// sqrt(2/400) = 7 % relative; of a correlation rho: (1 - rho^2)/sqrt(400).
// Bands at 4 sd.
TEST(FitModelError, RecoversKnownCorrelatedResidualCovariance) {
  const Mat6 R = known_model_error();
  FitOptions o;
  FitSummary s;
  const Calibration c = fit_calibration(campaign(R, 100, 4242), o, &s);
  ASSERT_TRUE(c.model_error.has_value());
  EXPECT_EQ(c.model_error->method, "training-residuals");
  EXPECT_EQ(c.model_error->n_rows, 400);
  const Mat6& E = c.model_error->matrix;
  for (int j = 0; j < 6; ++j) {
    EXPECT_NEAR(E(j, j) / R(j, j), 1.0, 4 * std::sqrt(2.0 / 400)) << kModulusNames[j];
    for (int k = j + 1; k < 6; ++k) {
      const double rho = R(j, k) / std::sqrt(R(j, j) * R(k, k));
      const double est = E(j, k) / std::sqrt(E(j, j) * E(k, k));
      EXPECT_NEAR(est, rho, 4 * (1 - rho * rho) / std::sqrt(400.0) + 0.01)
          << kModulusNames[j] << "-" << kModulusNames[k];
    }
  }
}

// The diagonal is the fit's own sigma_j^2: the same residuals and the same
// leverage correction RSS_j / (N - H_j), also with few rows where the
// correction is large (20 rows, 13 free parameters).
TEST(FitModelError, DiagonalIsTheDofCorrectedSigma) {
  FitOptions o;
  o.model_error_ac = false;  // with the growth, R is the covariance at a_c = 0, below the average sigma^2
  FitSummary s;
  const Calibration c = fit_calibration(campaign(known_model_error(), 5, 99), o, &s);
  ASSERT_TRUE(c.model_error.has_value());
  for (int j = 0; j < 6; ++j)
    EXPECT_NEAR(c.model_error->matrix(j, j), s.sigma_rel[static_cast<std::size_t>(j)] *
                                                 s.sigma_rel[static_cast<std::size_t>(j)],
                // sigma_j comes from the last reweighting, whose leverages are one
                // iterate behind the final ones: equal to the loop's convergence
                // bound (|d sigma / sigma| < 1e-7, i.e. 2e-7 on sigma^2).
                3e-7 * c.model_error->matrix(j, j))
        << kModulusNames[j];
}

// Without any friction effect, leave-one-friction-out estimates the same
// scatter (out-of-sample errors less the folds' parameter part); with a
// friction-dependent s_ij, it is larger than the in-sample estimate, whose fit
// absorbs the average. The folds' mean errors show the sign change with mu.
TEST(FitModelError, LeaveOneFrictionOutSeesBetweenFrictionVariation) {
  const Mat6 R = known_model_error();
  FitOptions o;
  o.model_error = ModelErrorMethod::LeaveOneFrictionOut;
  FitSummary s;
  const Calibration c = fit_calibration(campaign(R, 100, 4242), o, &s);
  ASSERT_TRUE(c.model_error.has_value());
  EXPECT_EQ(c.model_error->method, "leave-one-friction-out");
  ASSERT_EQ(s.lofo_frictions.size(), 4u);
  for (int j = 0; j < 6; ++j)
    EXPECT_NEAR(c.model_error->matrix(j, j) / R(j, j), 1.0, 4 * std::sqrt(2.0 / 400) + 0.05) << kModulusNames[j];

  const auto tilted = campaign(R, 100, 4242, 1.0);
  FitOptions in;
  const Calibration ci = fit_calibration(tilted, in);
  FitSummary st;
  const Calibration cl = fit_calibration(tilted, o, &st);
  const int c11 = 0;  // s11 a_c / g11 is the largest tilt
  std::printf("tilted: C11 model-error sd in-sample %.4f, leave-one-friction-out %.4f (noise %.4f)\n",
              std::sqrt(ci.model_error->matrix(c11, c11)), std::sqrt(cl.model_error->matrix(c11, c11)),
              std::sqrt(R(c11, c11)));
  EXPECT_GT(cl.model_error->matrix(c11, c11), 1.2 * ci.model_error->matrix(c11, c11));
  EXPECT_LT(st.fold_mean_error.front()[c11] * st.fold_mean_error.back()[c11], 0.0);
}

TEST(FitModelError, LeaveOneFrictionOutNeedsThreeFrictions) {
  auto trajs = campaign(known_model_error(), 20, 5);
  trajs.resize(2);
  FitOptions o;
  o.model_error = ModelErrorMethod::LeaveOneFrictionOut;
  EXPECT_THROW(fit_calibration(trajs, o), InputError);
}

TEST(FitModelError, RoundTripsThroughTheCalibrationFile) {
  FitOptions o;
  const Calibration c = fit_calibration(campaign(known_model_error(), 20, 5), o);
  const Calibration back = parse_calibration(calibration_to_json(c), "mem");
  ASSERT_TRUE(back.model_error.has_value());
  EXPECT_EQ(back.model_error->n_rows, c.model_error->n_rows);
  EXPECT_TRUE(back.model_error->matrix == c.model_error->matrix);
  o.model_error = ModelErrorMethod::None;
  const Calibration n = fit_calibration(campaign(known_model_error(), 20, 5), o);
  EXPECT_FALSE(n.model_error.has_value());
  EXPECT_EQ(calibration_to_json(n).find("model_error\": {"), std::string::npos);
}

// The growth of the scatter with a_c, (1 + beta a_c^2) R: recovered by maximum
// likelihood within its standard error, and R with it; on data without growth
// the likelihood-ratio test does not see any.
TEST(FitModelError, GrowthWithAnisotropyIsRecoveredAndNotInventedWithoutIt) {
  const Mat6 R = known_model_error();
  const double beta = 20;
  FitSummary s;
  const Calibration c = fit_calibration(campaign(R, 100, 4242, 0, beta), FitOptions{}, &s);
  ASSERT_TRUE(c.model_error.has_value());
  std::printf("growth: beta %.2f +- %.2f (true %.0f), likelihood ratio %.1f, p %.2g\n", c.model_error->ac_beta,
              s.model_error_ac_beta_se, beta, s.model_error_ac_lr, s.model_error_ac_p);
  ASSERT_TRUE(std::isfinite(s.model_error_ac_beta_se));
  EXPECT_NEAR(c.model_error->ac_beta, beta, 4 * s.model_error_ac_beta_se);
  EXPECT_LT(s.model_error_ac_p, 1e-6);
  for (int j = 0; j < 6; ++j)  // 400 rows: variance estimate to 7 % (1 sd), plus beta's own error
    EXPECT_NEAR(c.model_error->matrix(j, j) / R(j, j), 1.0, 4 * std::sqrt(2.0 / 400) + 0.1) << kModulusNames[j];

  FitSummary s0;
  const Calibration c0 = fit_calibration(campaign(R, 100, 4242), FitOptions{}, &s0);
  std::printf("no growth: beta %.3f, likelihood ratio %.2f, p %.2g\n", c0.model_error->ac_beta, s0.model_error_ac_lr,
              s0.model_error_ac_p);
  EXPECT_GT(s0.model_error_ac_p, 1e-3);  // a false alarm at this level has probability 1e-3

  FitOptions off;
  off.model_error_ac = false;
  EXPECT_EQ(fit_calibration(campaign(R, 100, 4242, 0, beta), off).model_error->ac_beta, 0.0);
}

// Leave-one-packing-out on K synthetic packings, each with its own relative
// offset delta_kj of every modulus (common to all its rows; the finite-size
// deviation of a packing) on top of a small row scatter. The pooled fit
// absorbs the mean offset (r_j, s_j scale freely), so its residuals carry
// (delta_k - mean delta) and a state of a packing left out carries
// delta_k - mean_{-k} delta = K/(K - 1) (delta_k - mean delta): the ratio of
// the two estimates is K^2/(K - 1)^2 up to the row scatter, the fold fits'
// parameter part and the leverage correction.
TEST(FitModelError, LeaveOnePackingOutSeesTheOffsetOfANewPacking) {
  const int K = 4;
  const double tau = 0.05;
  const ModelParameters p = synthetic::consistent_dodecahedra();
  std::array<double, 6> noise;
  noise.fill(0.002);
  std::vector<Trajectory> trajs;
  synthetic::Rng rng(2027);
  for (int k = 1; k <= K; ++k) {
    auto pk = synthetic::make_campaign(p, synthetic::campaign_paths(40, 0, 0.0), noise, static_cast<std::uint64_t>(k));
    std::array<double, 6> delta;
    for (auto& d : delta) d = tau * rng.gauss();
    for (auto& t : pk) {
      t.path += "-packing" + std::to_string(k);
      for (auto& r : t.rows) {
        double* c[6] = {&r.C11, &r.C22, &r.C12, &r.C23, &r.C44, &r.C55};
        for (int j = 0; j < 6; ++j) *c[j] *= 1 + delta[static_cast<std::size_t>(j)];
        r.K = (r.C11 + 2 * r.C22 + 4 * r.C12 + 2 * r.C23) / 9;
      }
      trajs.push_back(t);
    }
  }
  FitOptions res, lopo;
  res.model_error_ac = lopo.model_error_ac = false;
  lopo.model_error = ModelErrorMethod::LeaveOnePackingOut;
  FitSummary s;
  const Calibration cr = fit_calibration(trajs, res), cl = fit_calibration(trajs, lopo, &s);
  ASSERT_TRUE(cl.model_error.has_value());
  EXPECT_EQ(cl.model_error->method, "leave-one-packing-out");
  ASSERT_EQ(s.lopo_packings.size(), static_cast<std::size_t>(K));
  EXPECT_EQ(s.lopo_packings.front(), "seed:1");
  const double expected = double(K * K) / ((K - 1) * (K - 1));
  for (int j = 0; j < 6; ++j) {
    const double ratio = cl.model_error->matrix(j, j) / cr.model_error->matrix(j, j);
    std::printf("%s: sd residuals %.4f, leave-one-packing-out %.4f, ratio of variances %.3f (K^2/(K-1)^2 = %.3f)\n",
                kModulusNames[j], std::sqrt(cr.model_error->matrix(j, j)), std::sqrt(cl.model_error->matrix(j, j)),
                ratio, expected);
    EXPECT_NEAR(ratio, expected, 0.15 * expected) << kModulusNames[j];
  }
  // The random-effects estimate (NewPacking): B's variance in modulus j is the
  // sample variance s_j^2 of the K offsets, and R = W + (1 + 1/K) B, against
  // the residuals' W + (K - 1)/K s_j^2: a ratio (K + 1)/(K - 1) = 5/3 when the
  // offsets dominate.
  FitOptions np = res;
  np.model_error = ModelErrorMethod::NewPacking;
  const Calibration cn = fit_calibration(trajs, np);
  EXPECT_EQ(cn.model_error->method, "new-packing");
  for (int j = 0; j < 6; ++j) {
    const double ratio = cn.model_error->matrix(j, j) / cr.model_error->matrix(j, j);
    std::printf("%s: new-packing sd %.4f, ratio to the residuals' variance %.3f ((K+1)/(K-1) = %.3f)\n",
                kModulusNames[j], std::sqrt(cn.model_error->matrix(j, j)), ratio, double(K + 1) / (K - 1));
    EXPECT_NEAR(ratio, double(K + 1) / (K - 1), 0.1 * (K + 1) / (K - 1)) << kModulusNames[j];
  }
  // One packing: nothing to leave out, no spread to estimate.
  std::vector<Trajectory> one(trajs.begin(), trajs.begin() + 4);
  EXPECT_THROW(fit_calibration(one, lopo), InputError);
  EXPECT_THROW(fit_calibration(one, np), InputError);
}

// The common mode's own law (FitOptions::model_error_common; ModelErrorCovariance):
// on rows whose common mode grows as (k_ref/K)^(2 gamma) and whose shape grows
// as 1 + beta a_c^2, the maximum likelihood finds gamma, beta and beta_c = 0 and
// its likelihood-ratio test rejects the scalar law; on rows of the scalar law
// it does not reject it, and model_error_common = false keeps the one law.
// The states are drawn independently (K and a_c uncorrelated): along the
// synthetic paths, where a_c rises as K falls, the two laws are hard to tell
// apart (LR 3.8, 7.8 and 19.6 for three seeds). Bands from six seeds (4242, 77,
// 9001, 1, 2, 3): gamma 0.67-0.90, beta 8.4-13.3, beta_c 0-2.5, LR 60-92; on
// scalar-law rows LR 0.17-1.9, gamma 0-0.13.
TEST(FitModelError, CommonModeGrowthWithFallingKIsRecoveredAndNotInventedWithoutIt) {
  const Mat6 R = known_model_error();
  FitSummary s;
  const Calibration c = fit_calibration(campaign(R, 100, 4242, 0, 10, 0, 0.8, true), FitOptions{}, &s);
  ASSERT_TRUE(c.model_error.has_value());
  ASSERT_TRUE(s.model_error_common);
  EXPECT_TRUE(s.model_error_common_used);
  const ModelErrorCovariance& me = *c.model_error;
  std::printf("common-mode law: beta %.2f, beta_c %.2f, gamma %.3f, k_ref %.3f (true 10, 0, 0.8); LR against the "
              "scalar law %.1f, p %.2g\n", me.ac_beta, me.beta_common(), me.k_gamma, me.k_ref,
              s.model_error_common_lr, s.model_error_common_p);
  EXPECT_NEAR(me.k_gamma, 0.8, 0.3);  // sd ~0.08 over the six seeds
  EXPECT_NEAR(me.ac_beta, 10, 7);     // sd ~1.8
  EXPECT_LT(me.beta_common(), 8.0);   // true 0; at most 2.5 over the six seeds
  EXPECT_GT(me.k_ref, 0.35);          // the geometric mean of K over the rows
  EXPECT_LT(me.k_ref, 0.5);
  // The fitted K range: Phi Z_c in [4.2, 7] gives K = n + m Phi Z_c in [K(4.2), K(7)].
  const ModelParameters p = synthetic::consistent_dodecahedra();
  EXPECT_GE(me.k_min, p.n + p.m * 4.2 - 1e-9);
  EXPECT_LT(me.k_min, p.n + p.m * 4.3);
  EXPECT_LE(me.k_max, p.n + p.m * 7.0 + 1e-9);
  EXPECT_GT(me.k_max, p.n + p.m * 6.9);
  EXPECT_LT(s.model_error_common_p, 1e-6);
  EXPECT_FALSE(me.scalar_growth());

  FitSummary s0;
  const Calibration c0 = fit_calibration(campaign(R, 100, 4242, 0, 20, -1, 0, true), FitOptions{}, &s0);
  std::printf("scalar law: beta %.2f, beta_c %.2f, gamma %.3f; LR %.2f, p %.2g\n", c0.model_error->ac_beta,
              c0.model_error->beta_common(), c0.model_error->k_gamma, s0.model_error_common_lr,
              s0.model_error_common_p);
  EXPECT_GT(s0.model_error_common_p, 1e-3);  // a false alarm at this level has probability 1e-3
  EXPECT_LT(s0.model_error_common_lr, 4.0);  // at most 1.9 over the six seeds
  EXPECT_FALSE(s0.model_error_common_used);
  EXPECT_TRUE(c0.model_error->scalar_growth());  // not kept: the calibration has the scalar law
  EXPECT_EQ(c0.model_error->ac_beta, s0.model_error_scalar_beta);

  FitOptions one_law;
  one_law.model_error_common = false;
  FitSummary s1;
  const Calibration c1 = fit_calibration(campaign(R, 100, 4242, 0, 10, 0, 0.8, true), one_law, &s1);
  EXPECT_FALSE(s1.model_error_common);
  EXPECT_TRUE(c1.model_error->scalar_growth());
  EXPECT_EQ(c1.model_error->ac_beta, s1.model_error_scalar_beta);
}
