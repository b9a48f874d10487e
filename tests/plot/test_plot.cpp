// `polyelastic plot`: the figures come out as real PNG and SVG files when
// gnuplot is installed; without it the command says so and fails.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "polyelastic/common/error.hpp"
#include "polyelastic/model/calibration.hpp"
#include "polyelastic/model/trajectory.hpp"
#include "polyelastic/plot/plot.hpp"
#include "support/run_exe.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;

namespace {

const std::string kData = std::string(POLYELASTIC_SOURCE_DIR) + "/data/";
const std::string kTrajectories = " -t " + kData + "examples/synthetic-dodecahedra-mu0.1.csv -t " + kData +
                                  "examples/synthetic-dodecahedra-mu0.2.csv -t " + kData +
                                  "examples/synthetic-dodecahedra-mu0.4.csv";
const std::string kCalibration = kData + "calibrations/paper-table1-dodecahedra.json";

std::string tmpdir(const std::string& name) {
  const std::string d = polyelastic::test::temp_path("plot_", name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

void expect_png(const std::string& p) {
  const std::string b = slurp(p);
  ASSERT_GT(b.size(), 8u) << p;
  EXPECT_EQ(b.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << p;
  EXPECT_NE(b.find("IHDR"), std::string::npos) << p;
  EXPECT_NE(b.find("IEND"), std::string::npos) << p;
  // A figure with axes, curves and text, not an empty canvas.
  EXPECT_GT(b.size(), 20000u) << p;
}

void expect_svg(const std::string& p) {
  const std::string b = slurp(p);
  EXPECT_NE(b.find("<svg"), std::string::npos) << p;
  EXPECT_NE(b.find("</svg>"), std::string::npos) << p;
  EXPECT_GT(b.size(), 20000u) << p;
}

bool have_gnuplot() { return !plot::find_gnuplot().empty(); }

}  // namespace

TEST(Plot, TrajectoryFiguresArePngAndSvg) {
  if (!have_gnuplot()) GTEST_SKIP() << "gnuplot is not installed (Debian: gnuplot-nox): figures not drawn";
  const std::string dir = tmpdir("traj");
  const auto r = test::run_exe("plot all" + kTrajectories + " -c " + kCalibration + " --out " + dir + "/fig");
  ASSERT_EQ(r.status, 0) << r.err;
  for (const char* f : {"stress", "moduli", "micro", "bulk", "fabric"}) {
    expect_png(dir + "/fig-" + f + ".png");
    expect_svg(dir + "/fig-" + f + ".svg");
    EXPECT_TRUE(std::filesystem::exists(dir + "/fig-" + f + ".gp")) << f;
    EXPECT_FALSE(std::filesystem::exists(dir + "/fig-" + f + ".png.part")) << f;
  }
}

TEST(Plot, ValidationFigureFromValidateCsv) {
  if (!have_gnuplot()) GTEST_SKIP() << "gnuplot is not installed (Debian: gnuplot-nox): figures not drawn";
  const std::string dir = tmpdir("validation");
  auto r = test::run_exe("validate --calibration " + kCalibration + " --trajectory " + kData +
                         "examples/synthetic-dodecahedra-mu0.2.csv --out " + dir + "/val.csv");
  ASSERT_EQ(r.status, 0) << r.err;
  r = test::run_exe("plot validation --validation " + dir + "/val.csv --format png --out " + dir + "/v");
  ASSERT_EQ(r.status, 0) << r.err;
  expect_png(dir + "/v-validation.png");
  EXPECT_FALSE(std::filesystem::exists(dir + "/v-validation.svg"));
  // The script holds one error-bar row per inverted instance.
  const std::string gp = slurp(dir + "/v-validation.gp");
  EXPECT_NE(gp.find("$Izc << EOD"), std::string::npos);
  EXPECT_NE(gp.find("with yerrorbars"), std::string::npos);
}

TEST(Plot, WithoutGnuplotSaysSoAndFails) {
  const std::string dir = tmpdir("missing");
  const auto r = test::run_exe("plot stress" + kTrajectories + " --gnuplot " + dir + "/no-such-gnuplot --out " + dir + "/f");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("is not an executable file"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/f-stress.png"));
  // No gnuplot on PATH at all.
  const char* old = std::getenv("PATH");
  const std::string saved = old ? old : "";
  ::setenv("PATH", dir.c_str(), 1);
  plot::PlotOptions o;
  o.trajectories = {kData + "examples/synthetic-dodecahedra-mu0.1.csv"};
  o.out_prefix = dir + "/g";
  try {
    plot::make_plots({plot::Figure::Stress}, o);
    ADD_FAILURE() << "no error without gnuplot";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("gnuplot-nox"), std::string::npos) << e.what();
  }
  ::setenv("PATH", saved.c_str(), 1);
}

TEST(Plot, ScriptCarriesModelPrediction) {
  plot::PlotOptions o;
  o.trajectories = {kData + "examples/synthetic-dodecahedra-mu0.1.csv"};
  o.calibration = kCalibration;
  o.out_prefix = "unused";
  const std::string s = plot::figure_script(plot::Figure::Bulk, o, "base");
  // Fig. 9 line of the calibration n + m x (Table 1 dodecahedra) and the EMT line.
  EXPECT_NE(s.find("calibration (Eq. 27): "), std::string::npos);
  EXPECT_NE(s.find("EMT (Eq. 26)"), std::string::npos);
  EXPECT_THROW(plot::figures_from_name("nope", false), ConfigError);
}

// A friction-slope calibration (Eq. 29') draws Fig. 10's line per friction of
// the trajectories, r + (s + t mu) a_c, and predicts each trajectory at its mu.
TEST(Plot, FrictionSlopeCalibrationDrawsALinePerFriction) {
  plot::PlotOptions o;
  o.trajectories = {kData + "campaigns/dodecahedra-N150x8/trajectory-mu0.1-seed1.csv",
                    kData + "campaigns/dodecahedra-N150x8/trajectory-mu0.4-seed1.csv"};
  o.calibration = kData + "calibrations/polyelastic-dodecahedra-N150x8-friction-slope.json";
  o.out_prefix = "unused";
  const Calibration cal = read_calibration(o.calibration);
  ASSERT_TRUE(cal.params.friction_dependent());
  const std::string s = plot::figure_script(plot::Figure::Fabric, o, "base");
  EXPECT_NE(s.find("t_{ij} μ) a_c of the calibration, μ = 0.1, 0.4"), std::string::npos);
  char line[160];
  for (double mu : {0.1, 0.4}) {
    std::snprintf(line, sizeof line, "%.10g + %.10g*x", cal.params.r.C11,
                  cal.params.anisotropy_slope(Modulus::C11, mu));
    EXPECT_NE(s.find(line), std::string::npos) << line;
  }
}

// With a calibration fitted over all particles (fit --zc-count all) the rows
// are drawn and predicted at their zc_all, the count of the calibration's
// Phi Z_c; the non-rattler zc would shift every Eq. 29 line by the rattlers.
TEST(Plot, AllParticleCalibrationReadsTheZcAllColumn) {
  const std::string d = tmpdir("zc_all");
  Trajectory t = read_trajectory(kData + "examples/synthetic-dodecahedra-mu0.1.csv");
  ASSERT_FALSE(t.rows.empty());
  for (auto& r : t.rows) r.zc_all = 0.9 * r.zc;
  write_trajectory(d + "/t.csv", t);
  Calibration cal = read_calibration(kCalibration);
  cal.zc_count = ZcCount::AllParticles;
  write_calibration(d + "/cal.json", cal);
  plot::PlotOptions o;
  o.trajectories = {d + "/t.csv"};
  o.calibration = d + "/cal.json";
  o.out_prefix = "unused";
  const std::string s = plot::figure_script(plot::Figure::Micro, o, "base");
  EXPECT_NE(s.find("'Z_c (all particles)'"), std::string::npos) << s;
  // First datablock row: eps_q q/p phi zc ac ... phizc pred_C11 ...
  const std::size_t at = s.find("$T0 << EOD\n");
  ASSERT_NE(at, std::string::npos);
  std::istringstream row(s.substr(at + 11, s.find('\n', at + 11) - at - 11));
  std::vector<double> v;
  for (double x; row >> x;) v.push_back(x);
  ASSERT_GE(v.size(), 14u);
  const TrajectoryRow& r0 = t.rows[0];
  EXPECT_NEAR(v[3], r0.zc_all, 1e-9 * r0.zc_all);
  EXPECT_NEAR(v[12], r0.phi * r0.zc_all, 1e-9 * r0.zc_all);
  EXPECT_NEAR(v[13], cal.params.modulus(Modulus::C11, r0.phi * r0.zc_all, r0.ac, 0.0), 1e-9);

  // A trajectory without zc_all (written before 2026-12-14) cannot be drawn
  // in that count: a clear error.
  for (auto& r : t.rows) r.zc_all = std::numeric_limits<double>::quiet_NaN();
  write_trajectory(d + "/old.csv", t);
  o.trajectories = {d + "/old.csv"};
  EXPECT_THROW((void)plot::figure_script(plot::Figure::Micro, o, "base"), InputError);
  std::filesystem::remove_all(d);
}
