// `polyelastic plot`: the figures come out as real PNG and SVG files when
// gnuplot is installed; without it the command says so and fails.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "polyelastic/common/error.hpp"
#include "polyelastic/plot/plot.hpp"
#include "support/run_exe.hpp"

using namespace polyelastic;

namespace {

const std::string kData = std::string(POLYELASTIC_SOURCE_DIR) + "/data/";
const std::string kTrajectories = " -t " + kData + "examples/synthetic-dodecahedra-mu0.1.csv -t " + kData +
                                  "examples/synthetic-dodecahedra-mu0.2.csv -t " + kData +
                                  "examples/synthetic-dodecahedra-mu0.4.csv";
const std::string kCalibration = kData + "calibrations/paper-table1-dodecahedra.json";

std::string tmpdir(const std::string& name) {
  const std::string d = ::testing::TempDir() + "polyelastic_plot_" + name;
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
