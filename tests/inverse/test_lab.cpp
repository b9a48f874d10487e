// Laboratory inputs (issue 8): units, wave speeds with density, void ratio,
// Hertz-Mindlin E* solved with Phi Z_c, pressure series, inconsistent input.
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <memory>

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <gtest/gtest.h>

#include "polyelastic/common/error.hpp"
#include "polyelastic/inverse/measurements.hpp"
#include "polyelastic/inverse/run.hpp"
#include "polyelastic/inverse/trend.hpp"
#include "polyelastic/model/calibration.hpp"
#include "support/temp_path.hpp"
#include "test_support.hpp"

using namespace polyelastic;

namespace {

const std::string kSpheres = std::string(POLYELASTIC_SOURCE_DIR) + "/data/calibrations/paper-table1-spheres.json";

using Rng = std::unique_ptr<gsl_rng, void (*)(gsl_rng*)>;
Rng make_rng(unsigned long seed) {
  Rng r(gsl_rng_alloc(gsl_rng_mt19937), gsl_rng_free);
  gsl_rng_set(r.get(), seed);
  return r;
}

// Hertz-Mindlin stress scale of the paper's Sect. 7: E* = Etilde (p / (Etilde x))^(1/3).
double hertz_estar(double E, double nu, double p, double x) {
  const double Et = E / (1 - nu * nu);
  return Et * std::cbrt(p / (Et * x));
}

std::string tmp_file(const std::string& name, const std::string& text) {
  const std::string path = polyelastic::test::temp_path("polyelastic_lab_", name);
  std::ofstream(path) << text;
  return path;
}

InvertRequest request_for(const std::string& text) {
  InvertRequest rq;
  rq.calibration_path = kSpheres;
  rq.measurements_path = tmp_file("m.csv", text);
  return rq;
}

}  // namespace

TEST(Lab, UnitsAndExplicitEstarGiveTheNormalizedResult) {
  const Calibration cal = test::dodecahedra_calibration();
  Measurement m = test::exact_measurement(cal.params, 6.0, 0.2, true);
  for (std::size_t i = 0; i < kNumModuli; ++i) m.value[i] *= 1 + 0.003 * (static_cast<double>(i) - 3);
  const InverseResult r0 = Inverter(cal, InverseOptions{}).invert(m);
  // The same moduli in MPa with E* = 250 MPa.
  Measurement mp = m;
  for (double& v : mp.value) v *= 250.0;
  LabUnits u;
  u.pascal_per_unit = pascal_per_unit("MPa");
  const Measurement rp = resolve_lab_quantities(mp, u, "t");
  EXPECT_DOUBLE_EQ(rp.value[0], mp.value[0] * 1e6);
  InverseOptions o;
  o.estar = 250e6;
  const InverseResult r1 = Inverter(cal, o).invert(rp);
  EXPECT_NEAR(r1.phi_zc.value, r0.phi_zc.value, 1e-9);
  EXPECT_NEAR(r1.ac.value, r0.ac.value, 1e-9);
  EXPECT_NEAR(r1.ac.sigma, r0.ac.sigma, 1e-12);
  EXPECT_DOUBLE_EQ(r1.estar, 250e6);
  EXPECT_THROW(pascal_per_unit("psi"), ConfigError);
}

TEST(Lab, WaveSpeedsAndVoidRatioAreConverted) {
  Measurement m;
  m.id = "w";
  m.rho = 1600;
  m.sigma_rho = 8;
  m.velocity = {500, 450, 300, 280};
  m.sigma_velocity = {5, kNotGiven, 3, 2.8};
  m.void_ratio = 0.6;
  m.sigma_void_ratio = 0.02;
  ASSERT_NO_THROW(validate_measurement(m, "t"));
  LabUnits u;
  u.pascal_per_unit = 1.0;
  const Measurement r = resolve_lab_quantities(m, u, "t");
  EXPECT_DOUBLE_EQ(r.value[static_cast<int>(Modulus::C11)], 1600.0 * 500 * 500);
  EXPECT_DOUBLE_EQ(r.value[static_cast<int>(Modulus::C22)], 1600.0 * 450 * 450);
  EXPECT_DOUBLE_EQ(r.value[static_cast<int>(Modulus::C55)], 1600.0 * 300 * 300);
  EXPECT_DOUBLE_EQ(r.value[static_cast<int>(Modulus::C44)], 1600.0 * 280 * 280);
  EXPECT_NEAR(r.sigma[static_cast<int>(Modulus::C11)], 2 * 0.01 * 1600.0 * 500 * 500, 1e-6);  // 2 sigma_V/V
  EXPECT_TRUE(std::isnan(r.sigma[static_cast<int>(Modulus::C22)]));  // default sigma applies
  EXPECT_TRUE(r.from_velocity[static_cast<int>(Modulus::C44)]);
  EXPECT_FALSE(r.from_velocity[static_cast<int>(Modulus::C12)]);
  EXPECT_DOUBLE_EQ(r.density_rel_sigma, 0.005);
  EXPECT_DOUBLE_EQ(r.phi, 1 / 1.6);
  EXPECT_DOUBLE_EQ(r.sigma_phi, 0.02 / (1.6 * 1.6));
}

TEST(Lab, DensityErrorIsCommonToTheSpeedModuli) {
  // A density error scales all four speed moduli together: it moves Phi Z_c
  // (the scale) but not a_c (ratios), so only sigma(Phi Z_c) grows.
  const Calibration cal = test::dodecahedra_calibration();
  Measurement m;
  m.id = "rho";
  for (Modulus id : {Modulus::C11, Modulus::C22, Modulus::C55, Modulus::C44}) {
    m.set(id, cal.params.modulus(id, 6.0, 0.2, 0.0));
    m.from_velocity[static_cast<int>(id)] = true;
  }
  const Inverter inv(cal, InverseOptions{});
  const InverseResult r0 = inv.invert(m);
  m.density_rel_sigma = 0.02;
  const InverseResult r1 = inv.invert(m);
  EXPECT_GT(r1.phi_zc.sigma, 1.5 * r0.phi_zc.sigma);
  EXPECT_NEAR(r1.ac.sigma, r0.ac.sigma, 0.02 * r0.ac.sigma);
}

TEST(Lab, HertzExactDataAreInvertedExactly) {
  const Calibration cal = read_calibration(kSpheres);
  InverseOptions o;
  o.hertz.enabled = true;
  o.hertz.E = 70e9;
  o.hertz.nu = 0.22;
  const Inverter inv(cal, o);
  for (double p : {5e4, 4e5})
    for (double x : {2.6, 3.2, 3.8}) {
      const double a = 0.15, es = hertz_estar(70e9, 0.22, p, x);
      Measurement m = test::exact_measurement(cal.params, x, a);
      for (double& v : m.value) v *= es;
      m.pressure = p;
      const InverseResult r = inv.invert(m);
      ASSERT_EQ(r.status, InverseStatus::kConverged) << r.message;
      EXPECT_NEAR(r.phi_zc.value, x, 1e-8 * x);
      EXPECT_NEAR(r.ac.value, a, 1e-9);
      EXPECT_NEAR(r.estar / es, 1.0, 1e-9);
      EXPECT_LT(r.chi2, 1e-12);
    }
}

TEST(Lab, HertzUncertaintyOfENuPWidensPhiZcOnly) {
  const Calibration cal = read_calibration(kSpheres);
  InverseOptions o;
  o.hertz.enabled = true;
  o.hertz.E = 70e9;
  o.hertz.nu = 0.22;
  const double x = 3.2, a = 0.2, p = 1e5;
  Measurement m = test::exact_measurement(cal.params, x, a);
  for (double& v : m.value) v *= hertz_estar(70e9, 0.22, p, x);
  m.pressure = p;
  const InverseResult r0 = Inverter(cal, o).invert(m);
  o.hertz.sigma_E = 0.03 * 70e9;
  o.hertz.sigma_nu = 0.02;
  m.sigma_pressure = 0.02 * p;
  const InverseResult r1 = Inverter(cal, o).invert(m);
  EXPECT_GT(r1.phi_zc.sigma, 1.5 * r0.phi_zc.sigma);
  EXPECT_NEAR(r1.ac.sigma, r0.ac.sigma, 0.02 * r0.ac.sigma);
}

// Acceptance (issue 8): glass-bead-like specimens (E = 70 GPa, nu = 0.22, p
// 50-400 kPa), moduli from the shipped spheres calibration with Hertz-Mindlin
// E*, given as four wave speeds with 1 % noise, bulk density (0.5 %), void
// ratio (0.01) and p (1 %); E and nu known to 2 % and 0.01, and each
// specimen's true E, nu drawn from those. The 95 % intervals of Z_c and a_c
// cover the truth at the nominal rate.
TEST(Lab, PhysicalRoundTripCoversAtNominalRate) {
  const Calibration cal = read_calibration(kSpheres);
  InverseOptions o;
  o.hertz.enabled = true;
  o.hertz.E = 70e9;
  o.hertz.sigma_E = 1.4e9;
  o.hertz.nu = 0.22;
  o.hertz.sigma_nu = 0.01;
  const Inverter inv(cal, o);
  LabUnits si;
  si.pascal_per_unit = 1.0;
  auto rng = make_rng(20260008);
  const int N = 1000;
  int cz = 0, ca = 0;
  for (int t = 0; t < N; ++t) {
    const double x = gsl_ran_flat(rng.get(), 2.6, 3.8);
    const double a = gsl_ran_flat(rng.get(), 0.0, 0.4);
    const double phi = gsl_ran_flat(rng.get(), 0.58, 0.64);
    const double p = gsl_ran_flat(rng.get(), 5e4, 4e5);
    const double E = 70e9 + 1.4e9 * gsl_ran_gaussian(rng.get(), 1.0);
    const double nu = 0.22 + 0.01 * gsl_ran_gaussian(rng.get(), 1.0);
    const double es = hertz_estar(E, nu, p, x);
    const double rho = 2500 * phi;
    Measurement m;
    m.id = "g" + std::to_string(t);
    for (std::size_t j = 0; j < 4; ++j) {
      const double V = std::sqrt(es * cal.params.modulus(kVelocityModulus[j], x, a, 0.0) / rho);
      m.velocity[j] = V * (1 + 0.01 * gsl_ran_gaussian(rng.get(), 1.0));
      m.sigma_velocity[j] = 0.01 * m.velocity[j];
    }
    m.rho = rho * (1 + 0.005 * gsl_ran_gaussian(rng.get(), 1.0));
    m.sigma_rho = 0.005 * m.rho;
    m.void_ratio = 1 / phi - 1 + 0.01 * gsl_ran_gaussian(rng.get(), 1.0);
    m.sigma_void_ratio = 0.01;
    m.pressure = p * (1 + 0.01 * gsl_ran_gaussian(rng.get(), 1.0));
    m.sigma_pressure = 0.01 * m.pressure;
    validate_measurement(m, "round trip");
    const InverseResult r = inv.invert(resolve_lab_quantities(m, si, "round trip"), t);
    ASSERT_EQ(r.status, InverseStatus::kConverged) << r.message;
    ASSERT_EQ(r.dof, 2);
    cz += r.zc.lower <= x / phi && x / phi <= r.zc.upper;
    ca += r.ac.lower <= a && a <= r.ac.upper;
  }
  std::printf("physical round trip: coverage Z_c %.3f, a_c %.3f\n", double(cz) / N, double(ca) / N);
  EXPECT_GE(double(cz) / N, 0.93);
  EXPECT_LE(double(cz) / N, 0.97);
  EXPECT_GE(double(ca) / N, 0.93);
  EXPECT_LE(double(ca) / N, 0.97);
}

TEST(Lab, TrendOfAPressureSeries) {
  // Exact data: Z_c grows linearly with p, a_c constant.
  const Calibration cal = read_calibration(kSpheres);
  InverseOptions o;
  o.hertz.enabled = true;
  o.hertz.E = 70e9;
  o.hertz.nu = 0.22;
  const Inverter inv(cal, o);
  std::vector<Measurement> ms;
  for (double p : {5e4, 1e5, 2e5, 4e5}) {
    const double phi = 0.62, zc = 5.0 + 1e-6 * p, x = zc * phi;
    Measurement m = test::exact_measurement(cal.params, x, 0.1);
    for (double& v : m.value) v *= hertz_estar(70e9, 0.22, p, x);
    m.id = "s" + std::to_string(p);
    m.specimen = "S";
    m.pressure = p;
    m.phi = phi;
    ms.push_back(m);
  }
  const auto rs = inv.invert(ms);
  const auto tr = summarize_trends(ms, rs);
  ASSERT_EQ(tr.size(), 2u);
  EXPECT_EQ(tr[0].quantity, "zc");
  EXPECT_EQ(tr[0].variable, "p");
  EXPECT_EQ(tr[0].n, 4);
  EXPECT_NEAR(tr[0].slope, 1e-6, 1e-12);
  EXPECT_NEAR(tr[0].first, 5.05, 1e-8);
  EXPECT_NEAR(tr[0].last, 5.4, 1e-8);
  EXPECT_EQ(tr[1].quantity, "ac");
  EXPECT_NEAR(tr[1].slope, 0.0, 1e-12);
  EXPECT_NEAR(tr[1].chi2_constant, 0.0, 1e-10);
  EXPECT_NEAR(tr[1].p_constant, 1.0, 1e-9);
}

TEST(Lab, ShippedLabExampleRunsEndToEnd) {
  InvertRequest rq;
  rq.calibration_path = kSpheres;
  rq.measurements_path = std::string(POLYELASTIC_SOURCE_DIR) + "/data/examples/lab-glass-beads.csv";
  rq.unit = "kPa";
  rq.options.hertz.enabled = true;
  rq.options.hertz.E = 70e6;  // kPa
  rq.options.hertz.sigma_E = 1.4e6;
  rq.options.hertz.nu = 0.22;
  rq.options.hertz.sigma_nu = 0.01;
  const InvertRun run = run_invert(rq);
  ASSERT_EQ(run.results.size(), 8u);
  for (const auto& r : run.results) {
    EXPECT_EQ(r.status, InverseStatus::kConverged);
    EXPECT_TRUE(r.zc.available && r.ac.available);
    EXPECT_GT(r.estar, 1e8);  // Pa
    EXPECT_LT(r.estar, 2e9);
  }
  EXPECT_EQ(run.trends.size(), 4u);  // two specimens x (zc, ac)
}

// Inconsistent input (issue 8): a clear error, and (see test_cli) no output.
TEST(Lab, InconsistentInputIsRejected) {
  auto expect_input = [](const InvertRequest& rq, const std::string& needle, std::size_t line) {
    try {
      run_invert(rq);
      ADD_FAILURE() << "no error, expected: " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_EQ(e.line(), line) << e.what();
    }
  };
  auto expect_config = [](const InvertRequest& rq, const std::string& needle) {
    try {
      run_invert(rq);
      ADD_FAILURE() << "no error, expected: " << needle;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  InvertRequest rq = request_for("id,vp_z,vp_x\na,400,380\n");
  rq.unit = "Pa";
  rq.options.estar = 1e8;
  expect_input(rq, "without column 'rho'", 1);
  rq = request_for("id,vp_z,vp_x,rho\na,400,380,1600\nb,400,380,\n");
  rq.unit = "Pa";
  rq.options.estar = 1e8;
  expect_input(rq, "vp_z given without rho", 3);
  rq = request_for("id,vp_z,vp_x,rho\na,400,380,1600\n");  // speeds without a unit
  expect_input(rq, "wave speeds give moduli in Pa", 2);
  rq = request_for("id,C11,C22,void_ratio\na,1.9,1.8,-0.4\n");
  expect_input(rq, "void ratio e = -0.400000 must be positive", 2);
  rq = request_for("id,C11,C22,phi,void_ratio\na,1.9,1.8,0.6,0.6\n");
  expect_input(rq, "both columns 'phi' and 'void_ratio'", 1);
  rq = request_for("id,C11,vp_z,rho\na,1.9,400,1600\n");
  rq.unit = "Pa";
  rq.options.estar = 1e8;
  expect_input(rq, "C11 given both directly and by vp_z", 2);
  // Hertz without E, without nu, without p, without a unit; with estar.
  rq = request_for("id,vp_z,vp_x,rho,p\na,400,380,1600,100\n");
  rq.unit = "kPa";
  rq.options.hertz.enabled = true;
  rq.options.hertz.nu = 0.22;
  expect_config(rq, "Young's modulus");
  rq.options.hertz.E = 70e6;
  rq.options.hertz.nu = kNotGiven;
  expect_config(rq, "Poisson's ratio");
  rq.options.hertz.nu = 0.22;
  EXPECT_NO_THROW(run_invert(rq));
  rq.options.estar = 5e5;
  expect_config(rq, "do not give estar");
  rq.options.estar = 1.0;
  rq.unit.clear();
  expect_config(rq, "Hertz contacts need physical units");
  rq = request_for("id,vp_z,vp_x,rho,p\na,400,380,1600,100\nb,400,380,1600,\n");
  rq.unit = "kPa";
  rq.options.hertz.enabled = true;
  rq.options.hertz.E = 70e6;
  rq.options.hertz.nu = 0.22;
  expect_input(rq, "need the confining pressure p", 3);
  rq.default_pressure = 100;  // --p fills the rows without p
  EXPECT_NO_THROW(run_invert(rq));
  // Moduli in a unit with no way to E*; k_n without d; bad unit.
  rq = request_for("id,C11,C22\na,190,180\n");
  rq.unit = "MPa";
  expect_config(rq, "need E* to be normalized");
  rq.kn = 1e5;
  expect_config(rq, "give both k_n (N/m) and d (m)");
  rq.d = 1e-3;  // E* = k_n/d = 1e8 Pa = 100 MPa
  const InvertRun run = run_invert(rq);
  EXPECT_DOUBLE_EQ(run.results[0].estar, 1e8);
  rq.unit = "bar";
  expect_config(rq, "unknown unit 'bar'");
}

TEST(Lab, MonteCarloAgreesWithLinearizedForHertzAndDensity) {
  const Calibration cal = read_calibration(kSpheres);
  InverseOptions o;
  o.hertz.enabled = true;
  o.hertz.E = 70e9;
  o.hertz.sigma_E = 2.1e9;
  o.hertz.nu = 0.22;
  o.hertz.sigma_nu = 0.01;
  const double x = 3.3, a = 0.2, p = 2e5, es = hertz_estar(70e9, 0.22, p, x);
  Measurement m;
  m.id = "mc";
  for (std::size_t j = 0; j < 4; ++j) {
    const auto i = static_cast<std::size_t>(kVelocityModulus[j]);
    m.value[i] = es * cal.params.modulus(kVelocityModulus[j], x, a, 0.0) * (1 + 0.004 * (double(j) - 1.5));
    m.sigma[i] = 0.02 * m.value[i];
    m.from_velocity[i] = true;
  }
  m.density_rel_sigma = 0.01;
  m.pressure = p;
  m.sigma_pressure = 0.02 * p;
  m.phi = 0.61;
  m.sigma_phi = 0.004;
  const InverseResult lin = Inverter(cal, o).invert(m);
  o.monte_carlo_samples = 4000;
  const InverseResult mc = Inverter(cal, o).invert(m);
  ASSERT_EQ(mc.status, InverseStatus::kConverged);
  for (auto [l, c] : {std::pair{lin.phi_zc, mc.phi_zc}, std::pair{lin.ac, mc.ac}, std::pair{lin.zc, mc.zc}}) {
    std::printf("MC/linearized sigma %.4f, lower %+.3f sigma, upper %+.3f sigma\n", c.sigma / l.sigma,
                (c.lower - l.lower) / l.sigma, (c.upper - l.upper) / l.sigma);
    EXPECT_NEAR(c.sigma / l.sigma, 1.0, 0.05);
    EXPECT_NEAR(c.lower, l.lower, 0.15 * l.sigma);
    EXPECT_NEAR(c.upper, l.upper, 0.15 * l.sigma);
  }
}
