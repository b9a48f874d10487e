// Numerical stability suite, inverse and fit side (issue 6; docs/stability.md).
// Extreme but legal inputs must end in a finite result or in a clear,
// specific status/flag/error - never in NaN, never silently.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "../fit/synthetic.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/elasticity/emt.hpp"
#include "polyelastic/fit/fit.hpp"
#include "polyelastic/inverse/inverse.hpp"

using namespace polyelastic;

namespace {

const std::string kSrc = POLYELASTIC_SOURCE_DIR;

Calibration emt_calibration(double alpha_t) {
  const EmtRow row = emt_row(alpha_t);
  Calibration c;
  c.shape = "any";
  c.alpha_t = alpha_t;
  c.params.n = row.n;
  c.params.m = row.m;
  c.params.r = row.r;
  c.params.s = row.s;
  c.fit.method = "emt";
  return c;
}

struct NamedCal {
  std::string name;
  Calibration cal;
};

// Fitted to a synthetic campaign, so that it has a covariance (propagated in
// the inversion by the effective-variance iteration, docs/inverse.md).
Calibration fitted_with_covariance() {
  const auto trajs = synthetic::make_campaign(synthetic::paper_dodecahedra(), synthetic::campaign_paths(40, 0, 0.0),
                                              synthetic::default_sigma_rel(), 314);
  return fit_calibration(trajs, FitOptions{});
}

std::vector<NamedCal> calibrations() {
  return {{"paper dodecahedra", read_calibration(kSrc + "/data/calibrations/paper-table1-dodecahedra.json")},
          {"fitted dodecahedra (covariance)", fitted_with_covariance()},
          {"paper spheres", read_calibration(kSrc + "/data/calibrations/paper-table1-spheres.json")},
          {"EMT alpha_t=0", emt_calibration(0.0)},
          {"EMT alpha_t=0.8", emt_calibration(0.8)},
          {"EMT alpha_t=1", emt_calibration(1.0)}};
}

bool finite_estimate(const Estimate& e) {
  return e.available && std::isfinite(e.value) && std::isfinite(e.sigma) && e.sigma >= 0 &&
         std::isfinite(e.lower) && std::isfinite(e.upper) && e.lower <= e.value && e.value <= e.upper;
}

// Every result is either a complete set of finite numbers or a status with a
// message; an unavailable estimate carries no number.
void check_result(const InverseResult& r, bool phi_given, const std::string& where) {
  SCOPED_TRACE(where);
  if (r.status != InverseStatus::kConverged) {
    EXPECT_FALSE(r.message.empty());
    EXPECT_FALSE(r.phi_zc.available);
    EXPECT_FALSE(r.ac.available);
    return;
  }
  EXPECT_TRUE(finite_estimate(r.phi_zc));
  EXPECT_EQ(r.zc.available, phi_given);
  if (phi_given) {
    EXPECT_TRUE(finite_estimate(r.zc));
  }
  if (r.has(kFlagAcNotIdentifiable)) {
    EXPECT_FALSE(r.ac.available);
    EXPECT_TRUE(std::isnan(r.ac.value));
  } else {
    EXPECT_TRUE(finite_estimate(r.ac));
    EXPECT_TRUE(std::isfinite(r.corr_phi_zc_ac));
  }
  EXPECT_TRUE(std::isfinite(r.chi2));
  EXPECT_GE(r.chi2, 0);
  if (r.dof > 0) {
    EXPECT_TRUE(std::isfinite(r.p_value));
  } else {
    EXPECT_TRUE(r.has(kFlagNoDof));
  }
}

// Eq. 29 moduli of the state with relative Gaussian noise; non-positive
// model values are returned as they are (the caller decides).
Measurement measure(const ModelParameters& p, double x, double a, double noise, synthetic::Rng& rng,
                    double estar = 1.0) {
  Measurement m;
  m.id = "s";
  m.phi = 0.6;
  for (std::size_t j = 0; j < kNumTIModuli; ++j) {
    const double c = p.modulus(static_cast<Modulus>(j), x, a, 0.0);
    m.set(static_cast<Modulus>(j), estar * c * (1 + noise * rng.gauss()), estar * std::max(noise, 1e-3) * std::abs(c));
  }
  return m;
}

// a_c at and near both ends of Eq. 10's range, Phi Z_c from just above the
// unjamming value -n/m to dense, noise 0, 0.1 % and 20 %.
TEST(Stability, ExtremeStatesGiveFiniteResultsOrSpecificFailures) {
  int n_conv = 0, n_invalid = 0, n_not_converged = 0, n_diagonal = 0, n_on_bound_x = 0, n_on_bound_a = 0, n_total = 0;
  for (const auto& nc : calibrations()) {
    const ModelParameters& p = nc.cal.params;
    InverseOptions io;
    const Inverter inv(nc.cal, io);
    const double xu = std::max(p.unjamming_phi_zc(), 0.0);
    const std::vector<double> xs = {xu + 1e-8 * std::max(1.0, xu), xu + 1e-4, xu + 0.01, xu + 1, 5.5, 8.0};
    const std::vector<double> as = {-0.5, -0.4999, -0.45, 0.0, 0.3, 0.95, 0.9999, 1.0};
    synthetic::Rng rng(42);
    for (double x : xs)
      for (double a : as)
        for (double noise : {0.0, 0.001, 0.2}) {
          if (x <= xu) continue;
          ++n_total;
          const Measurement m = measure(p, x, a, noise, rng);
          char where[160];
          std::snprintf(where, sizeof where, "%s x=%.10g a=%g noise=%g", nc.name.c_str(), x, a, noise);
          const InverseResult r = inv.invert(m);
          std::string bad;
          for (std::size_t j = 0; j < kNumTIModuli; ++j)
            if (!(m.value[j] > 0)) bad += std::string(bad.empty() ? "" : " ") + kModulusNames[j];
          if (!bad.empty()) {
            // The calibration predicts a modulus <= 0 here (C22 of the printed
            // dodecahedra row at a_c > 0.78, of the spheres row at a_c > 0.885;
            // C12 = C23 = 0 of EMT at alpha_t = 1): no measurement looks like
            // this; the inverter fails naming that modulus...
            ++n_invalid;
            EXPECT_EQ(r.status, InverseStatus::kFailed) << where;
            bool named = false;
            for (std::size_t j = 0; j < kNumTIModuli; ++j)
              named = named || (!(m.value[j] > 0) && r.message.find(kModulusNames[j]) != std::string::npos);
            EXPECT_TRUE(named) << where << ": " << r.message;
            check_result(r, true, where);
            // ... and the remaining moduli are inverted as usual.
            Measurement rest = m;
            for (std::size_t j = 0; j < kNumTIModuli; ++j)
              if (!(m.value[j] > 0)) rest.set(static_cast<Modulus>(j), kNotGiven);
            const InverseResult q = inv.invert(rest);
            check_result(q, true, std::string(where) + " without " + bad);
            ASSERT_EQ(q.status, InverseStatus::kConverged) << where << ": " << q.message;
            if (noise == 0.0) {
              EXPECT_NEAR(q.phi_zc.value, x, 1e-7 * std::max(1.0, x)) << where;
              EXPECT_NEAR(q.ac.value, a, 1e-7) << where;
            }
            continue;
          }
          check_result(r, true, where);
          ASSERT_EQ(r.status, InverseStatus::kConverged) << where << ": " << r.message;
          ++n_conv;
          n_on_bound_x += r.has(kFlagPhiZcOnBound);
          n_on_bound_a += r.has(kFlagAcOnBound);
          n_not_converged += r.has(kFlagNotConverged);
          n_diagonal += r.has(kFlagDiagonalWeights);
          if (r.has(kFlagDiagonalWeights) || r.has(kFlagNotConverged))
            std::printf("%s%s: %s -> Phi Z_c - x_u %.3g +- %.2g, a_c %.4g +- %.2g\n",
                        r.has(kFlagDiagonalWeights) ? "diagonal weights" : "",
                        r.has(kFlagNotConverged) ? " not converged" : "", where, r.phi_zc.value - xu,
                        r.phi_zc.sigma, r.ac.value, r.ac.sigma);
          // Every case converges; where the effective-variance iteration does
          // not settle (near unjamming with a calibration covariance) the
          // diagonal-weight estimate is used, and is checked below like any other.
          EXPECT_FALSE(r.has(kFlagNotConverged)) << where;
          if (!inv.propagates_calibration()) {
            EXPECT_FALSE(r.has(kFlagDiagonalWeights)) << where;
          }
          if (noise == 0.0) {
            // Exact data: the truth is the least-squares solution (chi2 = 0).
            EXPECT_NEAR(r.phi_zc.value, x, 1e-7 * std::max(1.0, x)) << where;
            EXPECT_NEAR(r.ac.value, a, 1e-7) << where;
          } else if (noise == 0.001 && !r.has(kFlagAcOnBound) && !r.has(kFlagPhiZcOnBound)) {
            EXPECT_LT(std::abs(r.phi_zc.value - x), 5 * r.phi_zc.sigma + 1e-12) << where;
            EXPECT_LT(std::abs(r.ac.value - a), 5 * r.ac.sigma + 1e-12) << where;
          }
          if (noise == 0.2) {
            // 20 % noise: a wide but finite interval, inside the physical box.
            EXPECT_GE(r.ac.lower, -0.5) << where;
            EXPECT_LE(r.ac.upper, 1.0) << where;
            EXPECT_GE(r.phi_zc.lower, xu) << where;
          }
        }
  }
  std::printf("extreme states: %d cases, %d converged (%d with Phi Z_c on the K = 0 bound, %d with a_c on a "
              "bound, %d not converged, %d from diagonal weights), %d with a model modulus <= 0 rejected\n",
              n_total, n_conv, n_on_bound_x, n_on_bound_a, n_not_converged, n_diagonal, n_invalid);
  EXPECT_GT(n_conv, 0);
}

// Regression: a fitted calibration (with covariance) at K ~ 1e-9 E*. The
// calibration part of the data covariance (d f/d n = O(1)) then exceeds the
// data part (O(K^2)) by ~20 orders of magnitude; the Cholesky factor of V used
// before failed ("the fit did not produce finite values"). The whitening by
// the SVD of D^(-1/2) F (inverse.cpp, Whitener) keeps the data part exactly.
TEST(Stability, NearUnjammingWithCalibrationCovariance) {
  const Calibration cal = fitted_with_covariance();
  ASSERT_TRUE(cal.covariance.has_value());
  const Inverter inv(cal, InverseOptions{});
  ASSERT_TRUE(inv.propagates_calibration());
  const double xu = cal.params.unjamming_phi_zc();
  for (double a : {-0.5, 0.0, 0.4}) {
    Measurement m;
    m.id = "near-unjamming";
    m.phi = 0.6;
    for (std::size_t j = 0; j < kNumTIModuli; ++j) {
      const double c = cal.params.modulus(static_cast<Modulus>(j), xu * (1 + 1e-8), a, 0.0);
      m.set(static_cast<Modulus>(j), c, 1e-3 * c);
    }
    const InverseResult r = inv.invert(m);
    check_result(r, true, "a = " + std::to_string(a));
    ASSERT_EQ(r.status, InverseStatus::kConverged) << r.message;
    // Exact data: the truth has zero residual, and the intervals hold it.
    EXPECT_NEAR(r.ac.value, a, 1e-6);
    EXPECT_LE(r.phi_zc.lower, xu * (1 + 1e-8));
    EXPECT_GE(r.phi_zc.upper, xu * (1 + 1e-8));
    // Phi Z_c is known only as well as the calibration knows -n/m.
    EXPECT_GT(r.phi_zc.sigma, 1e-3);
  }
}

// Regression: at x_u (1 + 1e-8) with 0.1 % noise the effective-variance
// iteration did not settle (a_c went from 0 to 0.91 +- 0.006, flagged
// not_converged): V's calibration part along the model values (from n and m)
// leaves K free, its frozen-V step reaches K = 0, where a_c no longer enters
// the model, and a_c wandered. Now the diagonal-weight estimate is kept
// (flag diagonal_weights) with its sandwich covariance, so a_c is found and
// Phi Z_c carries the calibration's uncertainty of -n/m: by the delta method
// var(x) = var(n + m x) / m^2 at the state, the data part being ~1e-6 of it.
TEST(Stability, NearUnjammingUnsettledIterationKeepsAcAndTheCalibrationError) {
  const Calibration cal = fitted_with_covariance();
  const Inverter inv(cal, InverseOptions{});
  const ModelParameters& p = cal.params;
  const double xu = p.unjamming_phi_zc();
  const auto& S = *cal.covariance;
  synthetic::Rng rng(42);
  int n_diag = 0;
  for (double a : {-0.45, 0.0, 0.3}) {
    const double x = xu * (1 + 1e-8);
    const Measurement m = measure(p, x, a, 0.001, rng);
    const InverseResult r = inv.invert(m);
    const std::string where = "a = " + std::to_string(a);
    check_result(r, true, where);
    ASSERT_EQ(r.status, InverseStatus::kConverged) << where << ": " << r.message;
    EXPECT_FALSE(r.has(kFlagNotConverged)) << where;
    n_diag += r.has(kFlagDiagonalWeights);
    EXPECT_LT(std::abs(r.ac.value - a), 5 * r.ac.sigma) << where;
    EXPECT_LT(r.ac.sigma, 0.01) << where;
    const double sd_x = std::sqrt(S(kIndexN, kIndexN) + 2 * x * S(kIndexN, kIndexM) + x * x * S(kIndexM, kIndexM)) / p.m;
    EXPECT_NEAR(r.phi_zc.sigma / sd_x, 1.0, 0.01) << where;
    EXPECT_LE(r.phi_zc.lower, x) << where;
    EXPECT_GE(r.phi_zc.upper, x) << where;
  }
  // The case of the regression does go through the fallback.
  EXPECT_GT(n_diag, 0);
}

// Monte-Carlo intervals at the corners (K -> 0, a_c at both ends): resamples
// pushed through the bounds must still give finite quantiles.
TEST(Stability, MonteCarloAtTheBounds) {
  for (const auto& nc : calibrations()) {
    if (nc.name == "EMT alpha_t=1") continue;  // C12 = C23 = 0 there (own test)
    const ModelParameters& p = nc.cal.params;
    InverseOptions io;
    io.monte_carlo_samples = 200;
    const Inverter inv(nc.cal, io);
    const double xu = std::max(p.unjamming_phi_zc(), 0.0);
    synthetic::Rng rng(3);
    for (double x : {xu + 1e-6 * std::max(1.0, xu), 6.0})
      for (double a : {-0.5, 0.0, 0.7})
        for (double noise : {0.001, 0.2}) {
          char where[160];
          std::snprintf(where, sizeof where, "MC %s x=%.10g a=%g noise=%g", nc.name.c_str(), x, a, noise);
          Measurement m = measure(p, x, a, noise, rng);
          for (std::size_t j = 0; j < kNumTIModuli; ++j)  // model moduli <= 0 (C44 of Table 1 at a_c = 0.7)
            if (!(m.value[j] > 0)) m.set(static_cast<Modulus>(j), kNotGiven);
          const InverseResult r = inv.invert(m);
          check_result(r, true, where);
          EXPECT_EQ(r.status, InverseStatus::kConverged) << where << ": " << r.message;
          if (r.status == InverseStatus::kConverged) {
            EXPECT_GE(r.mc_samples_used, 20) << where;
          }
        }
  }
}

// One modulus alone: K fixes Phi Z_c (Eq. 27) but not a_c; any other modulus
// fixes only the product (n + m x)(r + s a) - unless the calibration's s of
// that modulus is 0, then a_c is simply absent from it.
TEST(Stability, SingleModulusEachOfSeven) {
  for (const auto& nc : calibrations()) {
    const ModelParameters& p = nc.cal.params;
    const Inverter inv(nc.cal, InverseOptions{});
    for (std::size_t j = 0; j < kNumModuli; ++j) {
      const auto id = static_cast<Modulus>(j);
      const double c = p.modulus(id, 6.0, 0.2, 0.0);
      const std::string where = nc.name + " " + kModulusNames[j] + " alone";
      if (!(c > 0)) {
        // EMT at alpha_t = 1: C12 = C23 = 0 for every state.
        continue;
      }
      Measurement m;
      m.id = "one";
      m.phi = 0.6;
      m.set(id, c);
      const InverseResult r = inv.invert(m);
      check_result(r, true, where);
      const bool depends_on_ac = id != Modulus::K && p.s.get(id) != 0.0;
      if (depends_on_ac) {
        EXPECT_EQ(r.status, InverseStatus::kNotIdentifiable) << where;
        EXPECT_TRUE(r.has(kFlagPhiZcNotIdentifiable) && r.has(kFlagAcNotIdentifiable)) << where;
        EXPECT_NE(r.message.find(kModulusNames[j]), std::string::npos) << r.message;
      } else {
        // K alone (or a modulus without a_c dependence): Phi Z_c is exact.
        ASSERT_EQ(r.status, InverseStatus::kConverged) << where << ": " << r.message;
        EXPECT_TRUE(r.has(kFlagAcNotIdentifiable)) << where;
        EXPECT_TRUE(r.has(kFlagNoDof)) << where;
        if (id == Modulus::K) {
          EXPECT_NEAR(r.phi_zc.value, 6.0, 1e-9) << where;
        }
      }
    }
  }
}

// A modulus the calibration predicts identically zero (r = s = 0: C12 and C23
// of EMT at alpha_t = 1) cannot be fitted; giving it must be a specific failure.
TEST(Stability, ModulusPredictedZeroEverywhereIsRejected) {
  const Calibration cal = emt_calibration(1.0);
  ASSERT_EQ(cal.params.r.C12, 0.0);
  ASSERT_EQ(cal.params.s.C12, 0.0);
  const Inverter inv(cal, InverseOptions{});
  Measurement m;
  m.id = "c12";
  m.phi = 0.6;
  for (Modulus id : {Modulus::C11, Modulus::C22, Modulus::C44, Modulus::C55})
    m.set(id, cal.params.modulus(id, 6.0, 0.2, 0.0));
  const InverseResult ok = inv.invert(m);
  ASSERT_EQ(ok.status, InverseStatus::kConverged) << ok.message;
  EXPECT_NEAR(ok.phi_zc.value, 6.0, 1e-8);
  EXPECT_NEAR(ok.ac.value, 0.2, 1e-8);
  m.set(Modulus::C12, 1e-3);  // a small positive C12 measured at alpha_t = 1
  const InverseResult r = inv.invert(m);
  EXPECT_EQ(r.status, InverseStatus::kFailed);
  EXPECT_NE(r.message.find("C12"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("0"), std::string::npos) << r.message;
  check_result(r, true, "C12 at alpha_t = 1");
}

// Moduli in Pa with E* from 1e3 to 1e12 Pa: dividing by --estar gives the same
// problem, so the results must agree to rounding. (Stiff, p/E* = 1e-7, and soft,
// p/E* = 1e-2, packings have moduli/E* of the same order; p/E* enters Eq. 29
// only through Phi Z_c and a_c, which the grid above covers.)
TEST(Stability, EstarScalingFrom1e3To1e12) {
  for (const auto& nc : calibrations()) {
    if (nc.name == "EMT alpha_t=1") continue;  // C12 = C23 = 0 there (test above)
    synthetic::Rng rng0(5);
    InverseOptions base;
    const InverseResult ref = Inverter(nc.cal, base).invert(measure(nc.cal.params, 6.0, 0.25, 0.01, rng0));
    ASSERT_EQ(ref.status, InverseStatus::kConverged) << nc.name;
    for (double estar : {1e3, 1e6, 1e9, 1e12}) {
      synthetic::Rng rng(5);  // same noise draws
      InverseOptions o;
      o.estar = estar;
      const InverseResult r = Inverter(nc.cal, o).invert(measure(nc.cal.params, 6.0, 0.25, 0.01, rng, estar));
      const std::string where = nc.name + " estar=" + std::to_string(estar);
      check_result(r, true, where);
      ASSERT_EQ(r.status, InverseStatus::kConverged) << where;
      EXPECT_NEAR(r.phi_zc.value, ref.phi_zc.value, 1e-9 * ref.phi_zc.value) << where;
      EXPECT_NEAR(r.ac.value, ref.ac.value, 1e-9) << where;
      EXPECT_NEAR(r.phi_zc.sigma, ref.phi_zc.sigma, 1e-7 * ref.phi_zc.sigma) << where;
      EXPECT_NEAR(r.chi2, ref.chi2, 1e-7 * std::max(1.0, ref.chi2)) << where;
      EXPECT_EQ(r.flags, ref.flags) << where;
      // Forgetting --estar (moduli in Pa read as moduli/E*): a finite result,
      // flagged as far outside the calibrated range when the calibration has one.
      synthetic::Rng rng2(5);
      const InverseResult f = Inverter(nc.cal, base).invert(measure(nc.cal.params, 6.0, 0.25, 0.01, rng2, estar));
      check_result(f, true, where + " without estar");
      if (nc.cal.fit.phi_zc_max > nc.cal.fit.phi_zc_min) {
        EXPECT_TRUE(f.has(kFlagPhiZcOutsideCalibration)) << where;
      }
    }
  }
}

// Fit side: trajectories generated from the EMT rows at alpha_t = 0, 0.8, 1
// and from the dodecahedra row with 0.1 % and 20 % noise.
TEST(Stability, FitOnEmtRowsAndExtremeNoise) {
  for (double at : {0.0, 0.8, 1.0}) {
    const Calibration emt = emt_calibration(at);
    std::vector<Trajectory> trajs;
    synthetic::Rng rng(11);
    for (const auto& path : synthetic::campaign_paths(30, 0, 0.0))
      trajs.push_back(synthetic::make_trajectory(emt.params, path, synthetic::default_sigma_rel(), rng,
                                                 "any", at));
    const std::string where = "EMT alpha_t=" + std::to_string(at);
    if (at == 1.0) {
      // C12 = C23 = 0 exactly plus relative noise = 0: the relative-error model
      // cannot use them; the fit says so, naming the modulus and the line.
      try {
        fit_calibration(trajs, FitOptions{});
        FAIL() << where << ": no error";
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("C12"), std::string::npos) << e.what();
      }
      continue;
    }
    FitSummary sum;
    const Calibration c = fit_calibration(trajs, FitOptions{}, &sum);
    EXPECT_EQ(sum.status, FitStatus::Converged) << where << ": " << sum.message;
    ASSERT_TRUE(c.covariance.has_value());
    const ParameterVector truth = canonical_gauge(emt.params).to_vector(), got = c.params.to_vector();
    for (int k = 0; k < kNumEq29Parameters; ++k) {  // t = 0 is held, not fitted
      const double sd = std::sqrt((*c.covariance)(k, k));
      ASSERT_TRUE(std::isfinite(got[k]) && std::isfinite(sd)) << where << " " << parameter_names()[k];
      EXPECT_LT(std::abs(got[k] - truth[k]), 5 * sd + 1e-9) << where << " " << parameter_names()[k];
    }
  }
  for (double noise : {0.001, 0.2}) {
    std::array<double, 6> sig;
    sig.fill(noise);
    const auto trajs = synthetic::make_campaign(synthetic::paper_dodecahedra(),
                                                synthetic::campaign_paths(40, 0, 0.0), sig, 99);
    FitSummary sum;
    const Calibration c = fit_calibration(trajs, FitOptions{}, &sum);
    const std::string where = "noise " + std::to_string(noise);
    EXPECT_EQ(sum.status, FitStatus::Converged) << where << ": " << sum.message;
    ASSERT_TRUE(c.covariance.has_value());
    const ParameterVector truth = canonical_gauge(synthetic::paper_dodecahedra()).to_vector();
    const ParameterVector got = c.params.to_vector();
    for (int k = 0; k < kNumEq29Parameters; ++k) {  // t = 0 is held, not fitted
      const double sd = std::sqrt((*c.covariance)(k, k));
      ASSERT_TRUE(std::isfinite(got[k]) && std::isfinite(sd)) << where << " " << parameter_names()[k];
      EXPECT_LT(std::abs(got[k] - truth[k]), 5 * sd) << where << " " << parameter_names()[k];
    }
    for (double s : sum.sigma_rel) EXPECT_NEAR(s / noise, 1.0, 0.15) << where;
  }
}

}  // namespace
