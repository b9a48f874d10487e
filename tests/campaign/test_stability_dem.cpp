// DEM side of the stability suite, cheap versions (issue 6; the long cases:
// `polyelastic report --stability`, docs/stability-dem.md). Small packings at
// the extremes: every case ends in a result or a specific error, no NaN.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "polyelastic/campaign/stability.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;

namespace {

std::string work(const std::string& name) {
  return polyelastic::test::temp_path("stability_dem_" + name + "_", "dir");
}

StabilityCase small(const std::string& label) {
  StabilityCase c;
  c.label = label;
  c.particles = 40;
  c.instances = 3;
  c.max_strain = 0.01;
  c.inertial_number = 1e-2;
  return c;
}

void expect_result(const StabilityResult& r) {
  SCOPED_TRACE(r.c.label + ": " + r.message);
  EXPECT_EQ(r.outcome, "result");
  EXPECT_EQ(r.stage, "done");
  EXPECT_TRUE(r.all_finite);
  EXPECT_EQ(r.rows, r.c.instances);
  EXPECT_GT(r.phi, 0.5);
  EXPECT_LT(r.phi, 0.75);
  // Static at the end of the compaction (the criterion is 1e-8), at the target pressure.
  EXPECT_LT(r.ke_ratio, 1e-8);
  EXPECT_NEAR(r.p_over_estar / r.c.pressure, 1.0, 0.011);
  EXPECT_GT(r.last_C11, 0);
  EXPECT_TRUE(std::isfinite(r.last_ac));
}

}  // namespace

TEST(StabilityDem, SoftPackingFullTangentialStiffness) {
  StabilityCase c = small("p/E* 1e-2, alpha_t 1");
  c.particles = 100;
  c.pressure = 1e-2;
  c.alpha_t = 1.0;
  const std::string d = work("soft");
  const StabilityResult r = run_stability_case(c, d);
  expect_result(r);
  std::filesystem::remove_all(d);
}

TEST(StabilityDem, FrictionalCompactionAndShearAtMuOne) {
  StabilityCase c = small("mu 1, compaction and shear");
  c.particles = 100;
  c.mu = 1.0;
  c.frictional_compaction = true;
  const std::string d = work("mu1");
  const StabilityResult r = run_stability_case(c, d);
  expect_result(r);
  EXPECT_LT(r.phi, 0.60);  // frictional packings are looser (random loose packing)
  std::filesystem::remove_all(d);
}

TEST(StabilityDem, StiffNearMonodisperse) {
  StabilityCase c = small("p/E* 1e-6, w 0.02");
  c.pressure = 1e-6;
  c.polydispersity = 0.02;
  const std::string d = work("stiff");
  const StabilityResult r = run_stability_case(c, d);
  expect_result(r);
  std::filesystem::remove_all(d);
}

TEST(StabilityDem, FrictionlessShearIsASpecificError) {
  StabilityCase c = small("mu 0");
  c.mu = 0.0;
  const std::string d = work("mu0");
  const StabilityResult r = run_stability_case(c, d);
  EXPECT_EQ(r.outcome, "error");
  EXPECT_EQ(r.stage, "triaxial");  // the packing was made; the shear run is refused at set-up
  EXPECT_NE(r.message.find("friction"), std::string::npos) << r.message;
  EXPECT_TRUE(r.all_finite);
  std::filesystem::remove_all(d);
}
