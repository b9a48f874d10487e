// `validate` (library and command): forward errors of Eq. 29 and the coverage
// of the inverted Z_c, a_c intervals on synthetic trajectories, where the truth
// is known (tests/fit/synthetic.hpp; Eq. 29 + Gaussian relative noise).
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/run_exe.hpp"
#include "support/temp_path.hpp"

#include "../fit/synthetic.hpp"
#include "polyelastic/campaign/validate.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/fit/fit.hpp"

using namespace polyelastic;

namespace {

const std::string kSrc = POLYELASTIC_SOURCE_DIR;
const std::string kExe = POLYELASTIC_EXE;
std::string example(const std::string& mu) {
  return kSrc + "/data/examples/synthetic-dodecahedra-mu" + mu + ".csv";
}

std::string tmp(const std::string& name) { return polyelastic::test::temp_path("polyelastic_validate_", name); }

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The shipped example: fit on mu = 0.1, 0.4, 0.8 (pre-peak rows, joint fit,
// sigma per modulus estimated), validate on the held-out mu = 0.2.
Calibration fitted_on_shipped() {
  std::vector<Trajectory> tr{read_trajectory(example("0.1")), read_trajectory(example("0.4")),
                             read_trajectory(example("0.8"))};
  return fit_calibration(tr, FitOptions{});
}

TEST(Validate, HeldOutShippedFrictionForwardAndCoverage) {
  const Calibration cal = fitted_on_shipped();
  const ValidateSummary s = validate(cal, {read_trajectory(example("0.2"))}, ValidateOptions{});
  ASSERT_EQ(s.status, ValidateStatus::kOk);
  // The fit writes its model-error covariance by default; validate uses it.
  EXPECT_EQ(s.sigma_source, SigmaSource::kModelError);
  EXPECT_TRUE(s.model_error_used);
  EXPECT_TRUE(s.calibration_propagated);
  {
    // Without it: the per-modulus sigma recorded by the fit, as before.
    ValidateOptions vo;
    vo.model_error = false;
    const ValidateSummary d = validate(cal, {read_trajectory(example("0.2"))}, vo);
    EXPECT_EQ(d.sigma_source, SigmaSource::kCalibration);
    EXPECT_FALSE(d.model_error_used);
  }
  // 40 pre-peak rows (peak = row 39), 15 post-peak rows, as generated.
  EXPECT_EQ(s.pre_peak.n_rows, 40u);
  EXPECT_EQ(s.post_peak.n_rows, 15u);
  ASSERT_EQ(s.peak_rows.size(), 1u);
  EXPECT_EQ(s.peak_rows[0], 39u);
  // Forward: pre-peak RMS relative error = the generator's noise (1 % on
  // C11 C22 C44 C55, 2 % on C12 C23) plus a small calibration error.
  for (int j : {0, 1, 4, 5}) {
    EXPECT_GT(s.pre_peak_error[j].rms, 0.006) << kModulusNames[j];
    EXPECT_LT(s.pre_peak_error[j].rms, 0.015) << kModulusNames[j];
  }
  for (int j : {2, 3}) {
    EXPECT_GT(s.pre_peak_error[j].rms, 0.012) << kModulusNames[j];
    EXPECT_LT(s.pre_peak_error[j].rms, 0.03) << kModulusNames[j];
  }
  // Post-peak the generator puts the moduli up to 8 % above Eq. 29: the
  // prediction is biased low there (softening regime, paper Sect. 6.2).
  EXPECT_LT(s.post_peak_error[0].mean, -0.02);
  EXPECT_GT(s.post_peak_error[0].max_abs, 0.05);
  // Inversion pre-peak: every row inverted, coverage within the acceptance band.
  EXPECT_EQ(s.pre_peak.n_inverted, 40u);
  EXPECT_GE(s.pre_peak.zc_coverage, 0.85);
  EXPECT_LE(s.pre_peak.zc_coverage, 0.99 + 1e-12);
  EXPECT_GE(s.pre_peak.ac_coverage, 0.85);
  EXPECT_LE(s.pre_peak.ac_coverage, 0.99 + 1e-12);
  EXPECT_LT(s.pre_peak.zc.rms, 0.5);   // Z_c ~ 8-12
  EXPECT_LT(s.pre_peak.ac.rms, 0.05);  // a_c in [0, 0.3]
  // Post-peak the moduli are too high for the model: Z_c is overestimated and
  // the intervals miss the truth more often.
  EXPECT_GT(s.post_peak.zc.mean, 0.0);
  EXPECT_LT(s.post_peak.zc_coverage, s.pre_peak.zc_coverage);
  std::printf("%s", validate_summary_table(s).c_str());
}

// Many independent campaigns (fit on three frictions, validate on the fourth):
// the 95 % intervals must cover ~95 % of the pre-peak rows. 24 campaigns x 40
// rows; the binomial standard error of a 95 % coverage over 960 rows is 0.7 %,
// and rows of one campaign share the calibration error, so the band is
// +-2.5 % (about 3.5 binomial standard errors).
TEST(Validate, CoverageOverManySyntheticCampaignsIsNominal) {
  std::size_t n = 0, zc = 0, ac = 0, nmax = 0, zc_free = 0, ac_free = 0;
  for (std::uint64_t seed = 1; seed <= 24; ++seed) {
    auto trajs = synthetic::make_campaign(synthetic::paper_dodecahedra(), synthetic::campaign_paths(40, 15, 0.08),
                                          synthetic::default_sigma_rel(), 7000 + seed);
    const std::size_t hold = seed % 4;
    std::vector<Trajectory> train;
    for (std::size_t f = 0; f < trajs.size(); ++f)
      if (f != hold) train.push_back(trajs[f]);
    const Calibration cal = fit_calibration(train, FitOptions{});
    const ValidateSummary s = validate(cal, {trajs[hold]}, ValidateOptions{});
    n += s.pre_peak.n_inverted;
    nmax += s.pre_peak.n_rows;
    zc += s.pre_peak.zc_covered;
    ac += s.pre_peak.ac_covered;
    // Without the calibration covariance the intervals only hold the
    // measurement noise: they must cover less.
    ValidateOptions no_cov;
    no_cov.propagate_calibration = false;
    const ValidateSummary t = validate(cal, {trajs[hold]}, no_cov);
    zc_free += t.pre_peak.zc_covered;
    ac_free += t.pre_peak.ac_covered;
  }
  EXPECT_EQ(n, nmax);
  const double cz = double(zc) / n, ca = double(ac) / n;
  std::printf("coverage over %zu held-out rows: Z_c %.2f%%, a_c %.2f%% (without calibration covariance: "
              "%.2f%%, %.2f%%)\n",
              n, 100 * cz, 100 * ca, 100.0 * zc_free / n, 100.0 * ac_free / n);
  EXPECT_NEAR(cz, 0.95, 0.025);
  EXPECT_NEAR(ca, 0.95, 0.025);
  EXPECT_LE(zc_free, zc);
  EXPECT_LE(ac_free, ac);
}

// The published parameters ARE the generator's: with them, the forward error
// is pure noise and the sigma estimated from the residuals is the noise level.
TEST(Validate, PrePeakRowsFollowTheCalibrationsRecordedPeakTolerance) {
  std::vector<Trajectory> tr{read_trajectory(example("0.1")), read_trajectory(example("0.4")),
                             read_trajectory(example("0.8"))};
  const std::vector<Trajectory> held{read_trajectory(example("0.2"))};
  FitOptions fo;
  fo.peak_tolerance = 0.1;  // wide, so that it moves the peak of these synthetic runs
  const Calibration cal = fit_calibration(tr, fo);
  EXPECT_NE(cal.provenance_json.find("\"peak_tolerance\""), std::string::npos);
  FileSelection expect_default = select_rows(held[0], FitOptions{});
  FileSelection expect_wide = select_rows(held[0], fo);
  ASSERT_GT(expect_wide.n_used, expect_default.n_used) << "the tolerance must matter for this test";
  // Default: the calibration's own rule; an explicit value overrides it.
  EXPECT_EQ(validate(cal, held, ValidateOptions{}).pre_peak.n_rows, expect_wide.n_used);
  ValidateOptions zero;
  zero.peak_tolerance = 0.0;
  EXPECT_EQ(validate(cal, held, zero).pre_peak.n_rows, expect_default.n_used);
  // A calibration without the key (older files, published rows): 0.
  Calibration old = cal;
  old.provenance_json = "{}";
  EXPECT_EQ(validate(old, held, ValidateOptions{}).pre_peak.n_rows, expect_default.n_used);
}

TEST(Validate, RowsOfSmallerPackingsThanTheCalibrationsGetANoteAndTheirOwnCoverage) {
  // The fit records each input's packing size; validate says per file how the
  // intervals covered, and warns for packings smaller than the calibration's,
  // whose larger scatter its error model does not include (docs/validate.md,
  // "Packing size": a one-packing N = 8000 calibration covered 52-71 % of most
  // N = 1000 rows and 100 % of N = 8000 rows of another packing).
  const Calibration cal = fitted_on_shipped();
  const nlohmann::json prov = nlohmann::json::parse(cal.provenance_json);
  ASSERT_EQ(prov.at("inputs").size(), 3u);
  for (const auto& in : prov.at("inputs")) EXPECT_EQ(in.at("particles").get<long>(), 1000);

  const Trajectory same = read_trajectory(example("0.2"));
  Trajectory small = same;  // the same rows, said to come from 250 particles
  small.path = "small-packing.csv";
  for (auto& r : small.rows) r.n_particles = 250;
  const ValidateSummary s = validate(cal, {same, small}, ValidateOptions{});
  ASSERT_EQ(s.status, ValidateStatus::kOk);
  ASSERT_TRUE(s.calibration_particles.has_value());
  EXPECT_EQ(*s.calibration_particles, 1000);
  ASSERT_EQ(s.file_particles.size(), 2u);
  EXPECT_EQ(s.file_particles[0], 1000);
  EXPECT_EQ(s.file_particles[1], 250);
  ASSERT_EQ(s.notes.size(), 1u);
  EXPECT_NE(s.notes[0].find("small-packing.csv"), std::string::npos) << s.notes[0];
  EXPECT_NE(s.notes[0].find("N = 250"), std::string::npos) << s.notes[0];
  // Per-file coverage: both files hold the same rows, so the same figures, and
  // together they make the overall one.
  ASSERT_EQ(s.pre_peak_by_file.size(), 2u);
  EXPECT_EQ(s.pre_peak_by_file[0].zc_covered, s.pre_peak_by_file[1].zc_covered);
  EXPECT_EQ(s.pre_peak_by_file[0].n_inverted + s.pre_peak_by_file[1].n_inverted, s.pre_peak.n_inverted);
  EXPECT_EQ(s.pre_peak_by_file[0].ac_covered + s.pre_peak_by_file[1].ac_covered, s.pre_peak.ac_covered);
  const std::string table = validate_summary_table(s);
  EXPECT_NE(table.find("pre-peak coverage per trajectory"), std::string::npos) << table;
  EXPECT_NE(table.find("note: small-packing.csv"), std::string::npos) << table;
  const nlohmann::json j = nlohmann::json::parse(validate_summary_json(s));
  EXPECT_EQ(j.at("per_file").size(), 2u);
  EXPECT_EQ(j.at("per_file")[1].at("particles").get<long>(), 250);
  EXPECT_EQ(j.at("notes").size(), 1u);

  // Same-size rows, or a calibration that did not record sizes: no note.
  EXPECT_TRUE(validate(cal, {same}, ValidateOptions{}).notes.empty());
  Calibration old = cal;
  old.provenance_json = "{}";
  EXPECT_TRUE(validate(old, {same, small}, ValidateOptions{}).notes.empty());
}

TEST(Validate, PublishedCalibrationSigmaFromResiduals) {
  const Calibration cal = read_calibration(kSrc + "/data/calibrations/paper-table1-dodecahedra.json");
  std::vector<Trajectory> tr;
  for (const char* mu : {"0.1", "0.2", "0.4", "0.8"}) tr.push_back(read_trajectory(example(mu)));
  const ValidateSummary s = validate(cal, tr, ValidateOptions{});
  EXPECT_EQ(s.sigma_source, SigmaSource::kResiduals);
  EXPECT_FALSE(s.calibration_propagated);  // the published row has no covariance
  const auto sig = synthetic::default_sigma_rel();
  for (std::size_t j = 0; j < 6; ++j) {
    // 160 rows: the RMS of N(0, sigma) is sigma within ~6 % (1 standard error)
    EXPECT_NEAR(s.sigma_rel[j] / sig[j], 1.0, 0.2) << kModulusNames[j];
    EXPECT_NEAR(s.pre_peak_error[j].mean, 0.0, 4 * sig[j] / std::sqrt(160.0)) << kModulusNames[j];
  }
  EXPECT_NEAR(s.pre_peak.zc_coverage, 0.95, 0.05);
  EXPECT_NEAR(s.pre_peak.ac_coverage, 0.95, 0.05);
  EXPECT_NEAR(s.pre_peak.mean_chi2_over_dof, 1.0, 0.3);

  ValidateOptions given;
  given.sigma_rel = 0.05;
  const ValidateSummary g = validate(cal, tr, given);
  EXPECT_EQ(g.sigma_source, SigmaSource::kGiven);
  for (double v : g.sigma_rel) EXPECT_EQ(v, 0.05);
  // 2.5 to 5 times the real noise: intervals too wide, everything covered, chi2/dof << 1.
  EXPECT_GT(g.pre_peak.zc_coverage, 0.99);
  EXPECT_LT(g.pre_peak.mean_chi2_over_dof, 0.3);
}

// Eq. 29' (model.hpp): a friction-slope calibration predicts and inverts each
// trajectory at that trajectory's mu, and refuses one that does not say it.
TEST(Validate, FrictionSlopeCalibrationUsesEachTrajectorysFriction) {
  ModelParameters truth = canonical_gauge(synthetic::paper_dodecahedra());
  truth.t = TIModuli{2.0, -1.8, 0.8, -0.03, -0.8, -0.5};
  const auto tr = synthetic::make_campaign(truth, synthetic::campaign_paths(30, 0, 0.0),
                                           synthetic::default_sigma_rel(), 5);
  Calibration cal;
  cal.shape = "dodecahedron";
  cal.alpha_t = 0.8;
  cal.params = truth;
  cal.published = true;  // no covariance: the noise is estimated from the residuals
  const ValidateSummary s = validate(cal, tr, ValidateOptions{});
  const auto sig = synthetic::default_sigma_rel();
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_NEAR(s.pre_peak_error[j].mean, 0.0, 4 * sig[j] / std::sqrt(120.0)) << kModulusNames[j];
    EXPECT_NEAR(s.sigma_rel[j] / sig[j], 1.0, 0.25) << kModulusNames[j];  // the noise, not a friction misfit
  }
  EXPECT_NEAR(s.pre_peak.ac_coverage, 0.95, 0.06);
  EXPECT_NEAR(s.pre_peak.zc_coverage, 0.95, 0.06);
  // The same calibration without its slope misfits the same rows by far more than their noise.
  Calibration eq29 = cal;
  eq29.params.t = TIModuli{};
  const ValidateSummary w = validate(eq29, tr, ValidateOptions{});
  EXPECT_GT(w.sigma_rel[0], 3 * s.sigma_rel[0]);
  std::vector<Trajectory> no_mu = tr;
  no_mu[1].metadata.erase("mu");
  try {
    (void)validate(cal, no_mu, ValidateOptions{});
    ADD_FAILURE() << "a trajectory without mu accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("friction slope"), std::string::npos) << e.what();
  }
}

// The coverage's standard error over packings: a jackknife that leaves one
// packing's rows out at a time; with one packing there is none.
TEST(Validate, CoverageStandardErrorIsAJackknifeOverPackings) {
  const ModelParameters truth = canonical_gauge(synthetic::paper_dodecahedra());
  std::vector<Trajectory> tr;
  for (std::uint64_t seed : {11, 12, 13})  // three packings ("seed" metadata), four frictions each
    for (auto& t : synthetic::make_campaign(truth, synthetic::campaign_paths(20, 0, 0.0),
                                            synthetic::default_sigma_rel(), seed))
      tr.push_back(t);
  Calibration cal;
  cal.shape = "dodecahedron";
  cal.alpha_t = 0.8;
  cal.params = truth;
  cal.published = true;
  const ValidateSummary s = validate(cal, tr, ValidateOptions{});
  EXPECT_EQ(s.pre_peak.coverage_groups, 3);
  // The jackknife by hand from the rows.
  double n[3] = {0, 0, 0}, c[3] = {0, 0, 0};
  for (const ValidateRow& r : s.rows) {
    if (!r.pre_peak || r.inversion.status != InverseStatus::kConverged) continue;
    n[r.file / 4] += 1;
    c[r.file / 4] += r.zc_covered ? 1 : 0;
  }
  double loo[3], mean = 0;
  for (int g = 0; g < 3; ++g) {
    loo[g] = (c[0] + c[1] + c[2] - c[g]) / (n[0] + n[1] + n[2] - n[g]);
    mean += loo[g] / 3;
  }
  double ss = 0;
  for (double v : loo) ss += (v - mean) * (v - mean);
  EXPECT_NEAR(s.pre_peak.zc_coverage_se, std::sqrt(2.0 / 3.0 * ss), 1e-12);
  const std::vector<Trajectory> one(tr.begin(), tr.begin() + 4);
  const ValidateSummary o = validate(cal, one, ValidateOptions{});
  EXPECT_EQ(o.pre_peak.coverage_groups, 1);
  EXPECT_TRUE(std::isnan(o.pre_peak.zc_coverage_se));
}

TEST(Validate, RejectsMismatchedInput) {
  const Calibration cal = read_calibration(kSrc + "/data/calibrations/paper-table1-dodecahedra.json");
  Trajectory t = read_trajectory(example("0.1"));
  Trajectory other = t;
  other.metadata["shape"] = "sphere";
  EXPECT_THROW(validate(cal, {other}, ValidateOptions{}), InputError);
  other = t;
  other.metadata["alpha_t"] = "0.5";
  EXPECT_THROW(validate(cal, {other}, ValidateOptions{}), InputError);
  other = t;
  other.rows[3].C23 = -0.01;
  try {
    validate(cal, {other}, ValidateOptions{});
    FAIL() << "no error for a negative modulus";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("C23"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(":" + std::to_string(t.row_line[3])), std::string::npos) << e.what();
  }
  EXPECT_THROW(validate(cal, {}, ValidateOptions{}), InputError);
  ValidateOptions bad;
  bad.sigma_rel = 0.0;
  EXPECT_THROW(validate(cal, {t}, bad), ConfigError);
  bad = ValidateOptions{};
  bad.alpha_t = 0.5;
  EXPECT_THROW(validate(cal, {t}, bad), InputError);
}

struct CmdResult {
  int rc;
  std::string out, err;
};

CmdResult run(const std::string& args) {
  const auto r = polyelastic::test::run_exe("validate " + args);
  return {r.status, r.out, r.err};
}

TEST(ValidateCli, FitThenValidateHeldOut) {
  const std::string cal = tmp("cal.json"), out = tmp("rows.csv");
  const std::string fit_cmd = kExe + " fit --trajectory " + example("0.1") + " " + example("0.4") + " " +
                              example("0.8") + " --out " + cal + " > " + tmp("fit.txt") + " 2>&1";
  ASSERT_EQ(std::system(fit_cmd.c_str()), 0) << slurp(tmp("fit.txt"));
  const CmdResult r = run("--calibration " + cal + " --trajectory " + example("0.2") + " --out " + out);
  ASSERT_EQ(r.rc, 0) << r.err;
  // The line scripts rely on.
  const auto pos = r.out.find("pre-peak coverage of the 95% intervals: Z_c ");
  ASSERT_NE(pos, std::string::npos) << r.out;
  double cz = 0, ca = 0;
  ASSERT_EQ(std::sscanf(r.out.c_str() + pos, "pre-peak coverage of the 95%% intervals: Z_c %lf%% (%*[^)]), a_c %lf%%",
                        &cz, &ca),
            2)
      << r.out.substr(pos, 120);
  EXPECT_GE(cz, 85.0);
  EXPECT_LE(cz, 99.0);
  EXPECT_GE(ca, 85.0);
  EXPECT_LE(ca, 99.0);
  const std::string csv = slurp(out);
  std::istringstream in(csv);
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("file,line,row,pre_peak,eps_q,q_over_p,phi,zc,ac,pred_C11,", 0), 0u) << header;
  int rows = 0;
  while (std::getline(in, line)) ++rows;
  EXPECT_EQ(rows, 55);

  const CmdResult j = run("--calibration " + cal + " --trajectory " + example("0.2") + " --json");
  ASSERT_EQ(j.rc, 0) << j.err;
  const auto doc = nlohmann::json::parse(j.out);
  EXPECT_EQ(doc["schema"], "polyelastic.validation/1");
  EXPECT_NEAR(doc["inversion"]["pre_peak"]["zc_coverage"].get<double>(), cz / 100, 1e-3);
  std::remove(cal.c_str());
  std::remove(out.c_str());
}

TEST(ValidateCli, ErrorsExitCodesAndNoPartialOutput) {
  const std::string cal = kSrc + "/data/calibrations/paper-table1-dodecahedra.json";
  const std::string out = tmp("never.csv");
  std::remove(out.c_str());
  // A trajectory with a bad cell: exit 2, file and line named, nothing written.
  const std::string bad = tmp("bad.csv");
  {
    std::string text = slurp(example("0.1"));
    const auto p = text.find(",synthetic,");  // method, then zc_all
    ASSERT_NE(p, std::string::npos);
    const auto q = text.rfind(',', p - 1);
    text.replace(q + 1, p - q - 1, "abc");  // inertial_number of the first row
    std::ofstream(bad) << text;
  }
  CmdResult r = run("--calibration " + cal + " --trajectory " + bad + " --out " + out);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find(bad + ":"), std::string::npos) << r.err;
  EXPECT_FALSE(std::ifstream(out).good());
  r = run("--calibration " + tmp("missing.json") + " --trajectory " + example("0.1"));
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("missing.json"), std::string::npos) << r.err;
  r = run("--calibration " + cal + " --trajectory " + example("0.1") + " --sigma-rel 0");
  EXPECT_NE(r.rc, 0);
  r = run("--calibration " + kSrc + "/data/calibrations/emt-alpha0.8.json --trajectory " + example("0.1") +
          " --alpha-t 0.5");
  EXPECT_EQ(r.rc, 2);
  std::remove(bad.c_str());
}

}  // namespace

// A packing the fit has not seen (validate_new_packings): four synthetic
// packings, each with its own offset of every modulus, common to all its rows
// (a packing's finite-size deviation from Eq. 29; 5 %, correlated across the
// moduli with the one-factor loadings of the measured misfit), and 0.2 % row
// noise. The held-out friction shares its packings with the fit and is
// covered. A packing left out is not: the pooled fit's residuals hold the
// offsets of the fitted packings only, (K - 1)/K of their variance and in the
// K - 1 directions they span, while a new packing's offset has (1 + 1/(K - 1))
// of it in any direction.
TEST(Validate, NewPackingsSeeTheOffsetThatAHeldOutFrictionDoesNot) {
  const ModelParameters p = synthetic::consistent_dodecahedra();
  std::array<double, 6> noise;
  noise.fill(0.002);
  const double load[6] = {0.3, 0.95, -0.8, 0.2, 0.92, 0.95};
  std::vector<Trajectory> all, training, held;
  synthetic::Rng rng(77);
  for (int k = 1; k <= 4; ++k) {
    auto pk = synthetic::make_campaign(p, synthetic::campaign_paths(30, 0, 0.0), noise, static_cast<std::uint64_t>(k));
    const double common = rng.gauss();
    std::array<double, 6> delta;
    for (int j = 0; j < 6; ++j)
      delta[static_cast<std::size_t>(j)] =
          0.05 * (load[j] * common + std::sqrt(1 - load[j] * load[j]) * rng.gauss());
    for (auto& t : pk) {
      for (auto& r : t.rows) {
        double* c[6] = {&r.C11, &r.C22, &r.C12, &r.C23, &r.C44, &r.C55};
        for (int j = 0; j < 6; ++j) *c[j] *= 1 + delta[static_cast<std::size_t>(j)];
        r.K = (r.C11 + 2 * r.C22 + 4 * r.C12 + 2 * r.C23) / 9;
      }
      all.push_back(t);
      (t.metadata["mu"] == "0.2" ? held : training).push_back(t);
    }
  }
  ASSERT_EQ(held.size(), 4u);
  FitOptions res;
  res.model_error_ac = false;
  const ValidateOptions vo;
  const ValidateSummary h = validate(fit_calibration(training, res), held, vo);
  const NewPackingValidation nr = validate_new_packings(training, all, res, vo);
  FitOptions lopo = res;
  lopo.model_error = ModelErrorMethod::LeaveOnePackingOut;
  const NewPackingValidation nl = validate_new_packings(training, all, lopo, vo);
  FitOptions np = res;
  np.model_error = ModelErrorMethod::NewPacking;
  const NewPackingValidation nn = validate_new_packings(training, all, np, vo);
  std::printf("new packings, new-packing model error: Z_c %.3f a_c %.3f\n", nn.pre_peak.zc_coverage,
              nn.pre_peak.ac_coverage);
  std::printf("held-out friction: Z_c %.3f a_c %.3f (%zu rows); new packings, residuals: Z_c %.3f a_c %.3f, "
              "lopo: Z_c %.3f a_c %.3f (%zu rows)\n",
              h.pre_peak.zc_coverage, h.pre_peak.ac_coverage, h.pre_peak.n_inverted, nr.pre_peak.zc_coverage,
              nr.pre_peak.ac_coverage, nl.pre_peak.zc_coverage, nl.pre_peak.ac_coverage, nr.pre_peak.n_inverted);
  std::fputs(new_packing_table(nr).c_str(), stdout);
  ASSERT_EQ(nr.folds.size(), 4u);
  for (const auto& f : nr.folds) EXPECT_EQ(f.n_files, 4u);  // its training and held-out runs
  EXPECT_EQ(nr.folds.front().group, "seed:1");
  EXPECT_EQ(nr.pre_peak.n_inverted, h.pre_peak.n_inverted * 4);
  // The coverages of one packing's rows move together (one offset), so the
  // figures are those of 4 packings more than of 480 rows: the test is the
  // ordering, by a margin far beyond the row-level binomial spread (~1 %).
  EXPECT_GT(h.pre_peak.zc_coverage, 0.9);
  EXPECT_LT(nr.pre_peak.zc_coverage, h.pre_peak.zc_coverage - 0.1);
  EXPECT_NE(nr.warning.find("more packings"), std::string::npos) << nr.warning;
  EXPECT_NE(new_packing_table(nr).find("note: a packing the fit has not seen"), std::string::npos);
  // The random-effects R has the spread between packings in every direction,
  // but each fold estimates its variances from 3 packings (2 dof), so it helps
  // without reaching 95 % (measured: Z_c 0.40 -> 0.50, a_c 0.07 -> 0.75).
  EXPECT_GE(nn.pre_peak.zc_coverage, nr.pre_peak.zc_coverage);
  EXPECT_GT(nn.pre_peak.ac_coverage, nr.pre_peak.ac_coverage + 0.3);

  std::vector<Trajectory> one(training.begin(), training.begin() + 3);
  const NewPackingValidation n1 = validate_new_packings(one, one, res, vo);
  EXPECT_TRUE(n1.folds.empty());
  EXPECT_NE(n1.note.find("one packing"), std::string::npos) << n1.note;

  // The same runs by friction (calibrate's "frictions left out"): one fold
  // per friction, in increasing mu, each with the runs of every packing. The
  // fold of the held-out mu = 0.2 refits to the other frictions, i.e. to
  // `training`: it is the hold-out validation above, row for row.
  const LeftOutValidation fr = validate_left_out(all, all, res, vo, LeftOut::Friction);
  std::set<std::string> mus;
  for (const auto& t : all) mus.insert(t.metadata.at("mu"));
  ASSERT_EQ(fr.folds.size(), mus.size());
  ASSERT_GE(fr.folds.size(), 3u);
  for (std::size_t f = 0; f < fr.folds.size(); ++f) {
    EXPECT_EQ(fr.folds[f].n_files, 4u);
    if (f > 0) {
      EXPECT_LT(std::stod(fr.folds[f - 1].group.substr(3)), std::stod(fr.folds[f].group.substr(3)));
    }
  }
  const auto f02 = std::find_if(fr.folds.begin(), fr.folds.end(), [](const LeftOutFold& f) { return f.group == "mu=0.2"; });
  ASSERT_NE(f02, fr.folds.end());
  EXPECT_EQ(f02->pre_peak.n_inverted, h.pre_peak.n_inverted);
  EXPECT_EQ(f02->pre_peak.zc_covered, h.pre_peak.zc_covered);
  EXPECT_EQ(f02->pre_peak.ac_covered, h.pre_peak.ac_covered);
  EXPECT_DOUBLE_EQ(f02->pre_peak.zc.rms, h.pre_peak.zc.rms);
  EXPECT_NE(left_out_table(fr).find("frictions left out"), std::string::npos);
  const LeftOutValidation f1 = validate_left_out(held, held, res, vo, LeftOut::Friction);
  EXPECT_TRUE(f1.folds.empty());
  EXPECT_NE(f1.note.find("one friction"), std::string::npos) << f1.note;
}

// --zc-count all: fit and validate read each row's zc_all as its Z_c. A
// campaign whose data follow Eq. 29 in Z_c over all particles, but whose zc
// column counts the non-rattlers (10 % higher, as in sheared sphere
// packings), is fitted exactly as if zc were the right count, the count is
// recorded in the calibration (and survives its JSON), and validate then
// judges the rows in that count. Fitted over the non-rattlers instead, the
// same rows give another n and m (docs/calibrate.md, "Which particles Z_c
// counts").
TEST(ValidateZcCount, AllParticlesFitsAndValidatesTheZcAllColumn) {
  auto truth = synthetic::make_campaign(synthetic::paper_dodecahedra(), synthetic::campaign_paths(30, 10, 0.08),
                                        synthetic::default_sigma_rel(), 4242);
  std::vector<Trajectory> counted = truth;
  for (auto& t : counted)
    for (auto& r : t.rows) {
      r.zc_all = r.zc;
      r.zc = r.zc / 0.9;
    }
  const std::vector<Trajectory> train_truth(truth.begin(), truth.begin() + 3);
  const std::vector<Trajectory> train(counted.begin(), counted.begin() + 3);
  // Non-rattlers is the default count (the paper's; docs/calibrate.md).
  const FitOptions nonrattlers;
  ASSERT_EQ(nonrattlers.zc_count, ZcCount::NonRattlers);
  FitOptions all;
  all.zc_count = ZcCount::AllParticles;
  const Calibration ref = fit_calibration(train_truth, nonrattlers);
  const Calibration cal = fit_calibration(train, all);
  ASSERT_TRUE(cal.zc_count.has_value());
  EXPECT_EQ(*cal.zc_count, ZcCount::AllParticles);
  ASSERT_TRUE(ref.zc_count.has_value());
  EXPECT_EQ(*ref.zc_count, ZcCount::NonRattlers);
  EXPECT_EQ(cal.params.n, ref.params.n);
  EXPECT_EQ(cal.params.m, ref.params.m);
  EXPECT_EQ(cal.params.s.C44, ref.params.s.C44);
  const Calibration nonr = fit_calibration(train, nonrattlers);
  EXPECT_GT(std::abs(nonr.params.m - ref.params.m), 0.05 * ref.params.m);  // m scales with 0.9
  const Calibration back = parse_calibration(calibration_to_json(cal), "cal.json");
  ASSERT_TRUE(back.zc_count.has_value());
  EXPECT_EQ(*back.zc_count, ZcCount::AllParticles);

  // The held-out run, in each calibration's own count: the same inversions.
  const ValidateSummary a = validate(back, {counted[3]}, ValidateOptions{});
  const ValidateSummary b = validate(ref, {truth[3]}, ValidateOptions{});
  ASSERT_GT(a.pre_peak.n_inverted, 0u);
  EXPECT_EQ(a.pre_peak.n_inverted, b.pre_peak.n_inverted);
  EXPECT_EQ(a.pre_peak.zc_covered, b.pre_peak.zc_covered);
  EXPECT_NEAR(a.pre_peak.zc.rms, b.pre_peak.zc.rms, 1e-9);
  EXPECT_EQ(a.rows[0].zc, truth[3].rows[0].zc);  // the true Z_c is zc_all's

  // Without zc_all (a file written before it existed): a clear error naming the row.
  Trajectory old = counted[0];
  old.path = "old.csv";
  old.row_line.assign(old.rows.size(), 0);
  old.row_line[2] = 17;
  old.rows[2].zc_all = std::numeric_limits<double>::quiet_NaN();
  try {
    fit_calibration({old, counted[1], counted[2]}, all);
    FAIL() << "fitted without zc_all";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "old.csv");
    EXPECT_EQ(e.line(), 17u);
    EXPECT_NE(std::string(e.what()).find("zc_all"), std::string::npos) << e.what();
  }
  // A calibration naming an unknown count is refused at its key.
  std::string text = calibration_to_json(cal);
  const std::string key = "\"zc_count\": \"all\"";
  ASSERT_NE(text.find(key), std::string::npos) << text;
  text.replace(text.find(key), key.size(), "\"zc_count\": \"some\"");
  try {
    (void)parse_calibration(text, "bad.json");
    FAIL() << "read zc_count 'some'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("zc_count"), std::string::npos) << e.what();
  }
}

// K is predicted as the rows measure it, by Eq. 23 of the predicted C_ij:
// (n + m Phi Z_c)(1 + s_K a_c). Eq. 27 alone (n + m Phi Z_c) is that only for
// s_K = 0; a calibration with s_K != 0 gets Eq. 27's own error reported apart,
// and one with s_K = 0 (the paper's two-stage fit) does not.
TEST(ValidateForward, KIsEq23OfThePredictedModuliAndEq27IsReportedApart) {
  auto trajs = synthetic::make_campaign(synthetic::paper_dodecahedra(), synthetic::campaign_paths(30, 10, 0.08),
                                        synthetic::default_sigma_rel(), 77);
  const std::vector<Trajectory> train(trajs.begin(), trajs.begin() + 3);
  Calibration cal = fit_calibration(train, FitOptions{});
  cal.params.s.C12 += 0.5;  // s_K = sum_w s well away from 0: K depends on a_c
  ASSERT_GT(std::abs(cal.params.s.K()), 0.1);
  const ValidateSummary v = validate(cal, {trajs[3]}, ValidateOptions{});
  ASSERT_FALSE(v.rows.empty());
  const std::size_t k = static_cast<std::size_t>(Modulus::K);
  for (const ValidateRow& r : v.rows) {
    const double x = r.phi * r.zc;
    const TrajectoryRow& row = trajs[3].rows[r.row];
    EXPECT_DOUBLE_EQ(r.predicted[k], cal.params.moduli(x, r.ac, 0.0).K());
    EXPECT_NEAR(r.predicted[k], cal.params.bulk(x) * (1 + cal.params.s.K() * r.ac), 1e-12);
    EXPECT_DOUBLE_EQ(r.eq27_rel_error, (cal.params.bulk(x) - row.K) / row.K);
  }
  EXPECT_DOUBLE_EQ(v.s_K, cal.params.s.K());
  EXPECT_GT(v.eq27_pre_peak_error.n, 0u);
  EXPECT_NE(validate_summary_table(v).find("Eq. 27 alone"), std::string::npos);
  EXPECT_NE(validate_summary_json(v).find("eq27_relative_error"), std::string::npos);

  FitOptions two;
  two.method = FitMethod::TwoStage;
  const Calibration ts = fit_calibration(train, two);
  ASSERT_NEAR(ts.params.s.K(), 0, 1e-12);
  const ValidateSummary w = validate(ts, {trajs[3]}, ValidateOptions{});
  for (const ValidateRow& r : w.rows) EXPECT_NEAR(r.predicted[k], ts.params.bulk(r.phi * r.zc), 1e-12);
  EXPECT_EQ(validate_summary_table(w).find("Eq. 27 alone"), std::string::npos);
}
