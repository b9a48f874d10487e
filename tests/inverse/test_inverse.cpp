// Inverter: exactness, identifiability, bounds, flags, uncertainty (round-trip
// coverage with and without calibration covariance, Monte-Carlo vs linearized).
#include <cmath>
#include <memory>

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <gtest/gtest.h>

#include <Eigen/Cholesky>

#include "polyelastic/common/error.hpp"
#include "polyelastic/inverse/inverse.hpp"
#include "test_support.hpp"

using namespace polyelastic;
using polyelastic::test::dodecahedra_calibration;
using polyelastic::test::exact_measurement;

namespace {

using Rng = std::unique_ptr<gsl_rng, void (*)(gsl_rng*)>;
Rng make_rng(unsigned long seed) {
  Rng r(gsl_rng_alloc(gsl_rng_mt19937), gsl_rng_free);
  gsl_rng_set(r.get(), seed);
  return r;
}

bool covers(const Estimate& e, double truth) { return e.available && e.lower <= truth && truth <= e.upper; }

// A plausible calibration covariance: relative standard errors of 2 % on n,
// 1 % on m (strongly anti-correlated, as from a straight-line fit of K), 1 % on
// r_ij and 3 % on s_ij (absolute floor 0.01).
Eigen::Matrix<double, kNumModelParameters, kNumModelParameters> plausible_covariance(const ModelParameters& p) {
  const ParameterVector v = p.to_vector();
  ParameterVector sd = ParameterVector::Zero();  // no friction slope: t held at 0, zero variance
  sd[kIndexN] = 0.02 * std::abs(v[kIndexN]);
  sd[kIndexM] = 0.01 * v[kIndexM];
  for (int i = 2; i < 8; ++i) sd[i] = 0.01 * std::abs(v[i]);
  for (int i = 8; i < 14; ++i) sd[i] = std::max(0.03 * std::abs(v[i]), 0.01);
  Eigen::Matrix<double, kNumModelParameters, kNumModelParameters> R =
      Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>::Identity();
  R(kIndexN, kIndexM) = R(kIndexM, kIndexN) = -0.9;
  return sd.asDiagonal() * R * sd.asDiagonal();
}

}  // namespace

TEST(InverseOptions, ValidateRejectsBadValues) {
  InverseOptions o;
  EXPECT_NO_THROW(o.validate());
  auto bad = [](auto mutate) {
    InverseOptions b;
    mutate(b);
    EXPECT_THROW(b.validate(), ConfigError);
  };
  bad([](InverseOptions& b) { b.sigma_rel = 0; });
  bad([](InverseOptions& b) { b.sigma_abs = -1; });
  bad([](InverseOptions& b) { b.estar = 0; });
  bad([](InverseOptions& b) { b.confidence = 1.0; });
  bad([](InverseOptions& b) { b.ac_lower = -0.6; });   // P(Omega) of Eq. 10 negative
  bad([](InverseOptions& b) { b.ac_upper = 1.1; });
  bad([](InverseOptions& b) { b.monte_carlo_samples = 5; });
  bad([](InverseOptions& b) { b.monte_carlo_samples = -1; });
  EXPECT_THROW(Inverter(dodecahedra_calibration(), [] {
                 InverseOptions b;
                 b.sigma_rel = -0.1;
                 return b;
               }()),
               ConfigError);
}

TEST(Inverter, RecoversExactStateFromAllModuli) {
  const Calibration cal = dodecahedra_calibration();
  const Inverter inv(cal, InverseOptions{});
  for (double x : {3.0, 4.5, 6.0, 8.0, 10.0})
    for (double a : {-0.4, 0.0, 0.2, 0.5}) {
      const InverseResult r = inv.invert(exact_measurement(cal.params, x, a, true));
      ASSERT_EQ(r.status, InverseStatus::kConverged) << r.message;
      EXPECT_NEAR(r.phi_zc.value, x, 1e-9 * x);
      EXPECT_NEAR(r.ac.value, a, 1e-9);
      EXPECT_NEAR(r.chi2, 0.0, 1e-12);
      EXPECT_EQ(r.dof, 5);
      EXPECT_FALSE(r.zc.available);  // no Phi given
    }
}

// Eq. 29' (model.hpp): a calibration whose anisotropic part grows with the
// friction, s_ij + t_ij mu, inverts a state only with its friction, and then
// exactly; the friction it was not fitted for is flagged.
TEST(Inverter, FrictionSlopeCalibrationNeedsTheStatesFrictionAndUsesIt) {
  Calibration cal = test::dodecahedra_calibration();
  cal.published = false;
  cal.params.t = TIModuli{4.4, -3.7, 1.7, -0.03, -1.7, -1.1};  // the N = 150 dodecahedra fit's, docs/calibrate.md
  cal.fit.frictions = {0.1, 0.3, 0.4};
  cal.fit.phi_zc_min = 3.5;
  cal.fit.phi_zc_max = 8.0;
  cal.fit.ac_min = -0.1;
  cal.fit.ac_max = 0.7;
  const Inverter inv(cal, InverseOptions{});
  const double x = 6.0, a = 0.25, mu = 0.2;
  Measurement m = test::exact_measurement(cal.params, x, a, false, mu);
  m.friction = mu;
  const InverseResult r = inv.invert(m);
  ASSERT_EQ(r.status, InverseStatus::kConverged) << r.message;
  EXPECT_NEAR(r.phi_zc.value, x, 1e-8);
  EXPECT_NEAR(r.ac.value, a, 1e-8);
  EXPECT_FALSE(r.has(kFlagFrictionOutsideCalibration));
  // Without the friction the state's moduli are not defined: a failure that says why.
  Measurement none = m;
  none.friction = kNotGiven;
  const InverseResult f = inv.invert(none);
  EXPECT_EQ(f.status, InverseStatus::kFailed);
  EXPECT_NE(f.message.find("friction"), std::string::npos) << f.message;
  // Another friction reads the same moduli as another anisotropy.
  Measurement other = m;
  other.friction = 0.4;
  const InverseResult o = inv.invert(other);
  ASSERT_EQ(o.status, InverseStatus::kConverged) << o.message;
  EXPECT_GT(std::abs(o.ac.value - a), 0.02);
  // Outside the fitted frictions [0.1, 0.4]: inverted, and flagged.
  Measurement far = m;
  far.friction = 0.8;
  EXPECT_TRUE(inv.invert(far).has(kFlagFrictionOutsideCalibration));
  // A calibration without a slope ignores the friction, also an unknown one.
  const Inverter plain(test::dodecahedra_calibration(), InverseOptions{});
  Measurement pm = test::exact_measurement(plain.calibration().params, x, a);
  const InverseResult p0 = plain.invert(pm);
  pm.friction = 0.3;
  const InverseResult p1 = plain.invert(pm);
  ASSERT_EQ(p0.status, InverseStatus::kConverged);
  EXPECT_EQ(p0.ac.value, p1.ac.value);
  EXPECT_EQ(p0.phi_zc.sigma, p1.phi_zc.sigma);
}

TEST(Inverter, EstimateIsTheWeightedLeastSquaresMinimum) {
  // Noisy data: chi2 at the estimate must not exceed chi2 at nearby points.
  const Calibration cal = dodecahedra_calibration();
  InverseOptions opt;
  const Inverter inv(cal, opt);
  auto rng = make_rng(7);
  Measurement m = exact_measurement(cal.params, 6.0, 0.2, true);
  for (double& v : m.value) v *= 1 + 0.02 * gsl_ran_gaussian(rng.get(), 1.0);
  const InverseResult r = inv.invert(m);
  ASSERT_EQ(r.status, InverseStatus::kConverged);
  auto chi2 = [&](double x, double a) {
    double c = 0;
    for (std::size_t i = 0; i < kNumModuli; ++i) {
      const double s = opt.sigma_rel * m.value[i];
      const double d = (m.value[i] - cal.params.modulus(static_cast<Modulus>(i), x, a, 0.0)) / s;
      c += d * d;
    }
    return c;
  };
  EXPECT_NEAR(chi2(r.phi_zc.value, r.ac.value), r.chi2, 1e-9 * (1 + r.chi2));
  for (double dx : {-1e-4, 0.0, 1e-4})
    for (double da : {-1e-5, 0.0, 1e-5})
      EXPECT_GE(chi2(r.phi_zc.value + dx, r.ac.value + da), r.chi2 - 1e-10);
}

TEST(Inverter, OnlyKGivesPhiZcButNeverAc) {
  const Calibration cal = dodecahedra_calibration();
  const Inverter inv(cal, InverseOptions{});
  Measurement m;
  m.id = "k-only";
  m.set(Modulus::K, 0.5);
  m.phi = 0.6;
  const InverseResult r = inv.invert(m);
  ASSERT_EQ(r.status, InverseStatus::kConverged);
  EXPECT_NEAR(r.phi_zc.value, (0.5 + 0.378) / 0.145, 1e-10);  // Eq. 27 solved for Phi Z_c
  EXPECT_NEAR(r.phi_zc.sigma, 0.01 * 0.5 / 0.145, 1e-10);
  EXPECT_NEAR(r.zc.value, r.phi_zc.value / 0.6, 1e-10);
  EXPECT_FALSE(r.ac.available);
  EXPECT_TRUE(std::isnan(r.ac.value));
  EXPECT_TRUE(std::isnan(r.corr_phi_zc_ac));
  EXPECT_TRUE(r.has(kFlagAcNotIdentifiable));
  EXPECT_FALSE(r.has(kFlagPhiZcNotIdentifiable));
  EXPECT_TRUE(r.has(kFlagNoDof));
  EXPECT_EQ(r.dof, 0);
  EXPECT_TRUE(std::isnan(r.p_value));
  EXPECT_EQ(r.flags_string(), "ac_not_identifiable;no_dof");
}

TEST(Inverter, OneModulusAloneIdentifiesNothing) {
  const Calibration cal = dodecahedra_calibration();
  const Inverter inv(cal, InverseOptions{});
  Measurement m;
  m.id = "c11";
  m.set(Modulus::C11, 1.8);
  const InverseResult r = inv.invert(m);
  EXPECT_EQ(r.status, InverseStatus::kNotIdentifiable);
  EXPECT_TRUE(r.has(kFlagAcNotIdentifiable));
  EXPECT_TRUE(r.has(kFlagPhiZcNotIdentifiable));
  EXPECT_FALSE(r.phi_zc.available);
  EXPECT_FALSE(r.ac.available);
  EXPECT_NE(r.message.find("C11"), std::string::npos);
}

TEST(Inverter, ModuliWithoutFabricDependenceLeaveAcUnidentified) {
  Calibration cal = dodecahedra_calibration();
  cal.params.s.C11 = 0;
  cal.params.s.C22 = 0;
  const Inverter inv(cal, InverseOptions{});
  Measurement m;
  m.id = "s0";
  m.set(Modulus::C11, cal.params.modulus(Modulus::C11, 6.0, 0.3, 0.0) * 1.01);
  m.set(Modulus::C22, cal.params.modulus(Modulus::C22, 6.0, 0.3, 0.0) * 0.99);
  const InverseResult r = inv.invert(m);
  ASSERT_EQ(r.status, InverseStatus::kConverged);
  EXPECT_TRUE(r.has(kFlagAcNotIdentifiable));
  EXPECT_FALSE(r.ac.available);
  EXPECT_EQ(r.dof, 1);
  EXPECT_NEAR(r.phi_zc.value, 6.0, 0.1);
}

TEST(Inverter, ParallelRowsIdentifyOnlyACombination) {
  // C22 with r/s equal to that of C11: (r + s a) the same up to a factor, so
  // only (n + m x)(r11 + s11 a) is determined.
  Calibration cal = dodecahedra_calibration();
  cal.params.r.C22 = 2.0 * cal.params.r.C11;
  cal.params.s.C22 = 2.0 * cal.params.s.C11;
  const Inverter inv(cal, InverseOptions{});
  Measurement m;
  m.id = "parallel";
  m.set(Modulus::C11, cal.params.modulus(Modulus::C11, 6.0, 0.2, 0.0));
  m.set(Modulus::C22, cal.params.modulus(Modulus::C22, 6.0, 0.2, 0.0) * 1.005);
  const InverseResult r = inv.invert(m);
  EXPECT_EQ(r.status, InverseStatus::kNotIdentifiable);
  EXPECT_TRUE(r.has(kFlagAcNotIdentifiable));
  EXPECT_TRUE(r.has(kFlagPhiZcNotIdentifiable));
  EXPECT_FALSE(r.ac.available);
}

TEST(Inverter, KAndOneModulusAreExactlyDetermined) {
  const Calibration cal = dodecahedra_calibration();
  const Inverter inv(cal, InverseOptions{});
  Measurement m;
  m.id = "k+c55";
  m.set(Modulus::K, cal.params.bulk(5.0));
  m.set(Modulus::C55, cal.params.modulus(Modulus::C55, 5.0, 0.25, 0.0));
  const InverseResult r = inv.invert(m);
  ASSERT_EQ(r.status, InverseStatus::kConverged);
  EXPECT_NEAR(r.phi_zc.value, 5.0, 1e-9);
  EXPECT_NEAR(r.ac.value, 0.25, 1e-9);
  EXPECT_EQ(r.dof, 0);
  EXPECT_TRUE(r.has(kFlagNoDof));
}

TEST(Inverter, AcLowerBoundIsEnforcedAndFlagged) {
  // a_c = -0.6 lies outside Eq. 10's range; the moduli are still positive.
  const Calibration cal = dodecahedra_calibration();
  const Inverter inv(cal, InverseOptions{});
  Measurement m;
  m.id = "low";
  for (Modulus id : {Modulus::C11, Modulus::C22, Modulus::C55}) m.set(id, cal.params.modulus(id, 6.0, -0.6, 0.0));
  const InverseResult r = inv.invert(m);
  ASSERT_EQ(r.status, InverseStatus::kConverged);
  EXPECT_DOUBLE_EQ(r.ac.value, -0.5);
  EXPECT_TRUE(r.has(kFlagAcOnBound));
  EXPECT_GE(r.ac.lower, -0.5);
  EXPECT_GT(r.chi2, 1.0);  // the bound costs misfit
}

TEST(Inverter, NarrowerAcBoxIsHonoured) {
  const Calibration cal = dodecahedra_calibration();
  InverseOptions o;
  o.ac_upper = 0.5;
  const Inverter inv(cal, o);
  const InverseResult r = inv.invert(exact_measurement(cal.params, 6.0, 0.6));
  ASSERT_EQ(r.status, InverseStatus::kConverged);
  EXPECT_DOUBLE_EQ(r.ac.value, 0.5);
  EXPECT_TRUE(r.has(kFlagAcOnBound));
  EXPECT_LE(r.ac.upper, 0.5);
}

TEST(Inverter, PhiZcLowerBoundIsEnforcedAndFlagged) {
  // With n > 0 the bound is Phi Z_c >= 0; K < n would need Phi Z_c < 0.
  Calibration cal = dodecahedra_calibration();
  cal.params.n = 0.05;
  cal.params.m = 0.1;
  const Inverter inv(cal, InverseOptions{});
  EXPECT_DOUBLE_EQ(inv.phi_zc_lower_bound(), 0.0);
  Measurement m;
  m.id = "neg";
  m.set(Modulus::K, 0.02);
  const InverseResult r = inv.invert(m);
  ASSERT_EQ(r.status, InverseStatus::kConverged);
  EXPECT_NEAR(r.phi_zc.value, 0.0, 1e-6);
  EXPECT_TRUE(r.has(kFlagPhiZcOnBound));
  EXPECT_GE(r.phi_zc.lower, 0.0);
  // Paper calibration: the bound is the unjamming point -n/m (K = 0).
  const Inverter paper(dodecahedra_calibration(), InverseOptions{});
  EXPECT_NEAR(paper.phi_zc_lower_bound(), 0.378 / 0.145, 1e-12);
}

TEST(Inverter, FlagsOutsideCalibratedRange) {
  Calibration cal = dodecahedra_calibration();
  cal.fit.phi_zc_min = 4;
  cal.fit.phi_zc_max = 8;
  cal.fit.ac_min = 0;
  cal.fit.ac_max = 0.4;
  const Inverter inv(cal, InverseOptions{});
  EXPECT_EQ(inv.invert(exact_measurement(cal.params, 6, 0.2)).flags, 0u);
  const InverseResult hi = inv.invert(exact_measurement(cal.params, 9, 0.2));
  EXPECT_TRUE(hi.has(kFlagPhiZcOutsideCalibration));
  EXPECT_FALSE(hi.has(kFlagAcOutsideCalibration));
  const InverseResult ha = inv.invert(exact_measurement(cal.params, 6, 0.5));
  EXPECT_TRUE(ha.has(kFlagAcOutsideCalibration));
  EXPECT_FALSE(ha.has(kFlagPhiZcOutsideCalibration));
  // Unknown ranges (published values: 0, 0) never flag.
  const Inverter pub(dodecahedra_calibration(), InverseOptions{});
  EXPECT_EQ(pub.invert(exact_measurement(cal.params, 9, 0.5)).flags, 0u);
}

TEST(Inverter, EstarAndAbsoluteSigmaScaleConsistently) {
  const Calibration cal = dodecahedra_calibration();
  auto rng = make_rng(11);
  Measurement m = exact_measurement(cal.params, 6.5, 0.15, true);
  for (double& v : m.value) v *= 1 + 0.01 * gsl_ran_gaussian(rng.get(), 1.0);
  InverseOptions o1;
  o1.sigma_abs = 0.004;
  const InverseResult r1 = Inverter(cal, o1).invert(m);
  const double E = 3.5e8;  // Pa
  Measurement mp = m;
  for (double& v : mp.value) v *= E;
  InverseOptions o2;
  o2.sigma_abs = 0.004 * E;
  o2.estar = E;
  const InverseResult r2 = Inverter(cal, o2).invert(mp);
  EXPECT_NEAR(r1.phi_zc.value, r2.phi_zc.value, 1e-9);
  EXPECT_NEAR(r1.ac.value, r2.ac.value, 1e-9);
  EXPECT_NEAR(r1.phi_zc.sigma, r2.phi_zc.sigma, 1e-9);
  EXPECT_NEAR(r1.chi2, r2.chi2, 1e-7);
  // Per-modulus sigmas from the input override the default.
  Measurement ms = m;
  for (double& s : ms.sigma) s = 0.004;
  const InverseResult r3 = Inverter(cal, InverseOptions{}).invert(ms);
  EXPECT_NEAR(r1.phi_zc.sigma, r3.phi_zc.sigma, 1e-12);
}

TEST(Inverter, ZcUncertaintyIncludesSigmaPhi) {
  const Calibration cal = dodecahedra_calibration();
  const Inverter inv(cal, InverseOptions{});
  Measurement m = exact_measurement(cal.params, 6.0, 0.2);
  m.phi = 0.6;
  const InverseResult r0 = inv.invert(m);
  m.sigma_phi = 0.01;
  const InverseResult r1 = inv.invert(m);
  EXPECT_NEAR(r0.zc.sigma, r0.phi_zc.sigma / 0.6, 1e-12);
  const double expect = std::hypot(r0.phi_zc.sigma / 0.6, 10.0 * 0.01 / 0.6);
  EXPECT_NEAR(r1.zc.sigma, expect, 1e-12);
  EXPECT_NEAR(r1.zc.value, 10.0, 1e-9);
}

// Acceptance (issue 2): moduli from the dodecahedra parameters at 1000 random
// states in the calibrated range, 1 % Gaussian noise, Phi measured to 0.005:
// the 95 % intervals of Z_c and of a_c each cover the truth in 93-97 % of cases.
TEST(RoundTrip, IntervalsCoverTruthAtNominalRate) {
  const Calibration cal = dodecahedra_calibration();
  InverseOptions opt;  // sigma_rel = 1 % of the measured value, as the noise
  const Inverter inv(cal, opt);
  auto rng = make_rng(20260001);
  const int N = 1000;
  int cover_zc = 0, cover_ac = 0, cover_x = 0, low_p = 0;
  double chi2_sum = 0;
  for (int t = 0; t < N; ++t) {
    const double x = gsl_ran_flat(rng.get(), 4.0, 8.0);
    const double a = gsl_ran_flat(rng.get(), 0.0, 0.4);
    const double phi = gsl_ran_flat(rng.get(), 0.55, 0.65);
    Measurement m = exact_measurement(cal.params, x, a);
    m.id = "t" + std::to_string(t);
    for (std::size_t i = 0; i < kNumTIModuli; ++i) m.value[i] *= 1 + 0.01 * gsl_ran_gaussian(rng.get(), 1.0);
    m.phi = phi + 0.005 * gsl_ran_gaussian(rng.get(), 1.0);
    m.sigma_phi = 0.005;
    const InverseResult r = inv.invert(m, t);
    ASSERT_EQ(r.status, InverseStatus::kConverged) << r.message;
    ASSERT_EQ(r.dof, 4);
    cover_zc += covers(r.zc, x / phi);
    cover_ac += covers(r.ac, a);
    cover_x += covers(r.phi_zc, x);
    chi2_sum += r.chi2;
    low_p += r.p_value < 0.05;
  }
  const double fz = double(cover_zc) / N, fa = double(cover_ac) / N, fx = double(cover_x) / N;
  RecordProperty("coverage_zc", std::to_string(fz));
  RecordProperty("coverage_ac", std::to_string(fa));
  std::printf("round trip: coverage Z_c %.3f, a_c %.3f, Phi Z_c %.3f; mean chi2 %.3f (dof 4); "
              "p < 0.05 in %.3f\n",
              fz, fa, fx, chi2_sum / N, double(low_p) / N);
  EXPECT_GE(fz, 0.93);
  EXPECT_LE(fz, 0.97);
  EXPECT_GE(fa, 0.93);
  EXPECT_LE(fa, 0.97);
  EXPECT_GE(fx, 0.93);
  EXPECT_LE(fx, 0.97);
  // chi2 follows chi2_4: mean 4 (sd of the mean 0.09), 5 % below p = 0.05.
  EXPECT_NEAR(chi2_sum / N, 4.0, 0.3);
  EXPECT_NEAR(double(low_p) / N, 0.05, 0.02);
}

// The calibration covariance propagated by V = D + J_p Sigma_p J_p^T: when
// each synthetic specimen comes from parameters drawn from N(p, Sigma_p), the
// intervals computed with p and Sigma_p still cover at the nominal rate, and
// those computed without Sigma_p do not.
TEST(RoundTrip, CalibrationCovarianceIsPropagated) {
  Calibration cal = dodecahedra_calibration();
  cal.covariance = plausible_covariance(cal.params);
  cal.published = false;
  const Inverter with(cal, InverseOptions{});
  InverseOptions off;
  off.propagate_calibration = false;
  const Inverter without(cal, off);
  ASSERT_TRUE(with.propagates_calibration());
  ASSERT_FALSE(without.propagates_calibration());
  // Cholesky factor of Eq. 29's 14 parameters (t has zero variance here).
  Eigen::Matrix<double, kNumModelParameters, kNumModelParameters> L =
      Eigen::Matrix<double, kNumModelParameters, kNumModelParameters>::Zero();
  L.topLeftCorner(kNumEq29Parameters, kNumEq29Parameters) =
      cal.covariance->topLeftCorner(kNumEq29Parameters, kNumEq29Parameters).llt().matrixL();
  auto rng = make_rng(20260002);
  const int N = 1000;
  int cz = 0, ca = 0, cz0 = 0, ca0 = 0, wider = 0;
  for (int t = 0; t < N; ++t) {
    const double x = gsl_ran_flat(rng.get(), 4.0, 8.0);
    const double a = gsl_ran_flat(rng.get(), 0.0, 0.4);
    const double phi = gsl_ran_flat(rng.get(), 0.55, 0.65);
    ParameterVector xi = ParameterVector::Zero();
    for (int j = 0; j < kNumEq29Parameters; ++j) xi[j] = gsl_ran_gaussian(rng.get(), 1.0);
    const ModelParameters truth = ModelParameters::from_vector(cal.params.to_vector() + L * xi);
    Measurement m = exact_measurement(truth, x, a);
    m.id = "c" + std::to_string(t);
    for (std::size_t i = 0; i < kNumTIModuli; ++i) m.value[i] *= 1 + 0.01 * gsl_ran_gaussian(rng.get(), 1.0);
    m.phi = phi;
    const InverseResult r = with.invert(m);
    const InverseResult r0 = without.invert(m);
    ASSERT_EQ(r.status, InverseStatus::kConverged) << r.message;
    cz += covers(r.zc, x / phi);
    ca += covers(r.ac, a);
    cz0 += covers(r0.zc, x / phi);
    ca0 += covers(r0.ac, a);
    wider += (r.zc.sigma > r0.zc.sigma && r.ac.sigma > r0.ac.sigma);
  }
  std::printf("calibration covariance: coverage Z_c %.3f a_c %.3f (without propagation %.3f %.3f)\n",
              double(cz) / N, double(ca) / N, double(cz0) / N, double(ca0) / N);
  EXPECT_EQ(wider, N);  // propagation always widens both intervals
  EXPECT_GE(double(cz) / N, 0.93);
  EXPECT_LE(double(cz) / N, 0.97);
  EXPECT_GE(double(ca) / N, 0.93);
  EXPECT_LE(double(ca) / N, 0.97);
  EXPECT_LT(double(cz0) / N, 0.85);  // ignoring Sigma_p gives overconfident intervals
}

TEST(MonteCarlo, AgreesWithLinearizedOnWellConditionedCase) {
  for (bool with_cov : {false, true}) {
    Calibration cal = dodecahedra_calibration();
    if (with_cov) cal.covariance = plausible_covariance(cal.params);
    Measurement m = exact_measurement(cal.params, 6.0, 0.2, true);
    m.id = "mc";
    m.phi = 0.6;
    m.sigma_phi = 0.004;
    auto rng = make_rng(99);
    for (double& v : m.value) v *= 1 + 0.01 * gsl_ran_gaussian(rng.get(), 1.0);
    const InverseResult lin = Inverter(cal, InverseOptions{}).invert(m);
    InverseOptions mo;
    mo.monte_carlo_samples = 4000;
    mo.seed = 5;
    const InverseResult mc = Inverter(cal, mo).invert(m);
    ASSERT_EQ(mc.status, InverseStatus::kConverged);
    EXPECT_EQ(mc.mc_samples_used, 4000);
    EXPECT_FALSE(mc.has(kFlagMonteCarloFailures));
    // Same point estimate; spreads agree to the sampling error of 4000 draws.
    EXPECT_DOUBLE_EQ(mc.phi_zc.value, lin.phi_zc.value);
    for (auto [l, c] : {std::pair{lin.phi_zc, mc.phi_zc}, std::pair{lin.ac, mc.ac}, std::pair{lin.zc, mc.zc}}) {
      EXPECT_NEAR(c.sigma / l.sigma, 1.0, 0.05) << "with_cov " << with_cov;
      EXPECT_NEAR(c.lower, l.lower, 0.15 * l.sigma);
      EXPECT_NEAR(c.upper, l.upper, 0.15 * l.sigma);
    }
    EXPECT_NEAR(mc.corr_phi_zc_ac, lin.corr_phi_zc_ac, 0.05);
    // Reproducible for a seed, different for another.
    const InverseResult again = Inverter(cal, mo).invert(m);
    EXPECT_DOUBLE_EQ(again.ac.sigma, mc.ac.sigma);
    mo.seed = 6;
    EXPECT_NE(Inverter(cal, mo).invert(m).ac.sigma, mc.ac.sigma);
  }
}

TEST(MonteCarlo, OnlyKStillReportsNoAc) {
  InverseOptions mo;
  mo.monte_carlo_samples = 200;
  const Inverter inv(dodecahedra_calibration(), mo);
  Measurement m;
  m.id = "k";
  m.set(Modulus::K, 0.4);
  const InverseResult r = inv.invert(m);
  ASSERT_EQ(r.status, InverseStatus::kConverged);
  EXPECT_FALSE(r.ac.available);
  EXPECT_TRUE(std::isnan(r.ac.sigma));
  EXPECT_NEAR(r.phi_zc.sigma, 0.01 * 0.4 / 0.145, 0.15 * 0.01 * 0.4 / 0.145);
}

TEST(Inverter, AlphaTMismatchIsAnInputError) {
  const Calibration cal = dodecahedra_calibration();
  EXPECT_NO_THROW(check_alpha_t(cal, "cal.json", 0.8));
  try {
    check_alpha_t(cal, "cal.json", 0.5);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "cal.json");
    EXPECT_NE(std::string(e.what()).find("alpha_t"), std::string::npos);
  }
}
