// Output formats and the `polyelastic invert` command end to end (the real
// executable): exact CSV columns, JSON, exit codes, no partial output.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "polyelastic/inverse/output.hpp"
#include "support/run_exe.hpp"
#include "support/temp_path.hpp"
#include "test_support.hpp"

using namespace polyelastic;

namespace {

const std::string kSrc = POLYELASTIC_SOURCE_DIR;
const std::string kExe = POLYELASTIC_EXE;
const std::string kCal = kSrc + "/data/calibrations/paper-table1-dodecahedra.json";
const std::string kExample = kSrc + "/data/examples/measured-dodecahedra.csv";

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string tmp(const std::string& name) { return polyelastic::test::temp_path("polyelastic_inverse_", name); }

struct CmdResult {
  int rc;
  std::string out, err;
};

CmdResult run(const std::string& args) {
  const auto r = polyelastic::test::run_exe("invert " + args);
  return {r.status, r.out, r.err};
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(line);
  while (std::getline(in, cur, sep)) out.push_back(cur);
  if (!line.empty() && line.back() == sep) out.emplace_back();
  return out;
}

const char* kColumns =
    "id,phi_zc,phi_zc_sigma,zc,zc_sigma,ac,ac_sigma,corr_phi_zc_ac,phi_zc_lo95,phi_zc_hi95,zc_lo95,"
    "zc_hi95,ac_lo95,ac_hi95,chi2,dof,p_value,flags";

}  // namespace

TEST(Output, CsvHasExactlyTheDocumentedColumns) {
  const Inverter inv(test::dodecahedra_calibration(), InverseOptions{});
  Measurement a = test::exact_measurement(inv.calibration().params, 6, 0.2);
  a.id = "a";
  Measurement b;
  b.id = "b";
  b.set(Modulus::K, 0.4);
  b.phi = 0.6;
  const std::string csv = results_to_csv(inv.invert(std::vector<Measurement>{a, b}));
  std::istringstream in(csv);
  std::string header, ra, rb;
  std::getline(in, header);
  std::getline(in, ra);
  std::getline(in, rb);
  EXPECT_EQ(header, kColumns);
  const auto ca = split(ra, ','), cb = split(rb, ',');
  ASSERT_EQ(ca.size(), 18u);
  ASSERT_EQ(cb.size(), 18u);
  EXPECT_EQ(ca[0], "a");
  EXPECT_TRUE(ca[3].empty() && ca[4].empty() && ca[10].empty() && ca[11].empty());  // no Phi: no Z_c
  EXPECT_FALSE(ca[5].empty());
  EXPECT_EQ(ca[15], "4");
  EXPECT_TRUE(ca[17].empty());                               // no flags
  EXPECT_FALSE(cb[3].empty());                               // Z_c with Phi
  EXPECT_TRUE(cb[5].empty() && cb[6].empty() && cb[7].empty() && cb[12].empty() && cb[13].empty());
  EXPECT_TRUE(cb[16].empty());                               // no p-value without dof
  EXPECT_EQ(cb[17], "ac_not_identifiable;no_dof");
}

TEST(Cli, InvertsShippedExampleToCsvAndJson) {
  const std::string out = tmp("example.csv");
  std::remove(out.c_str());
  const CmdResult r = run("--calibration " + kCal + " --measurements " + kExample + " --out " + out);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("D01"), std::string::npos);
  const std::string csv = slurp(out);
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, kColumns);
  int rows = 0;
  while (std::getline(in, line)) {
    EXPECT_EQ(split(line, ',').size(), 18u) << line;
    ++rows;
  }
  EXPECT_EQ(rows, 8);

  const CmdResult j = run("--calibration " + kCal + " --measurements " + kExample + " --json");
  ASSERT_EQ(j.rc, 0) << j.err;
  const auto doc = nlohmann::json::parse(j.out);
  EXPECT_EQ(doc["schema"], "polyelastic.inversion/1");
  ASSERT_EQ(doc["results"].size(), 8u);
  EXPECT_TRUE(doc["results"][7]["ac"].is_null());  // D08 has only K
  EXPECT_TRUE(doc["results"][0]["ac"]["value"].is_number());
}

TEST(Cli, SingleMeasurementFromFlags) {
  const CmdResult r = run("--calibration " + kCal + " --C11 1.9 --C22 1.8 --C55 0.9 --phi 0.62 --id s1 --json");
  ASSERT_EQ(r.rc, 0) << r.err;
  const auto doc = nlohmann::json::parse(r.out);
  EXPECT_EQ(doc["results"][0]["id"], "s1");
  EXPECT_EQ(doc["results"][0]["dof"], 1);
  EXPECT_TRUE(doc["results"][0]["zc"]["value"].is_number());
}

TEST(Cli, BadInputFailsWithoutTouchingTheOutput) {
  const std::string out = tmp("kept.csv");
  {
    std::ofstream f(out);
    f << "previous\n";
  }
  const std::string bad = tmp("bad.csv");
  {
    std::ofstream f(bad);
    f << "# comment\nid,C11,C22\na,1.9,1.8\nb,1.9,-1\n";
  }
  CmdResult r = run("--calibration " + kCal + " --measurements " + bad + " --out " + out);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find(bad + ":4:"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(out), "previous\n");

  r = run("--calibration " + kCal + " --measurements " + kExample + " --alpha-t 0.5 --out " + out);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("alpha_t"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(out), "previous\n");

  r = run("--calibration " + kCal + " --measurements " + kExample + " --alpha-t 0.8 --out " + out);
  EXPECT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(slurp(out), "previous\n");

  {
    std::ofstream f(bad);
    f << "id,C11,C77\na,1.9,1.8\n";
  }
  r = run("--calibration " + kCal + " --measurements " + bad);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find(bad + ":1: unknown column 'C77'"), std::string::npos) << r.err;

  r = run("--calibration " + kCal + " --measurements " + kExample + " --C11 1");  // both inputs
  EXPECT_NE(r.rc, 0);
  r = run("--calibration " + kCal + " --C11 -1 --C22 1");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("command line"), std::string::npos) << r.err;
  r = run("--calibration " + kCal + " --measurements " + kExample + " --sigma-rel 0.01 --sigma-abs 0.01");
  EXPECT_NE(r.rc, 0);
}

TEST(Cli, LabInputsAndTheirInconsistencies) {
  const std::string spheres = kSrc + "/data/calibrations/paper-table1-spheres.json";
  const std::string lab = kSrc + "/data/examples/lab-glass-beads.csv";
  const std::string out = tmp("lab.csv");
  std::remove(out.c_str());
  const std::string hertz = " --unit kPa --hertz --E 70e6 --sigma-E 1.4e6 --nu 0.22 --sigma-nu 0.01";
  CmdResult r = run("--calibration " + spheres + " --measurements " + lab + hertz + " --out " + out);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("trend per specimen"), std::string::npos);
  EXPECT_NE(r.out.find("GB-tx"), std::string::npos);
  std::istringstream in(slurp(out));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, kColumns);

  // Each inconsistency: exit 2, a message, and the output file left as it was.
  { std::ofstream(out) << "previous\n"; }
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"--calibration " + spheres + " --vp-z 400 --vp-x 380" + hertz + " --p 100", "without rho"},
      {"--calibration " + spheres + " --C11 1.9 --C22 1.8 --void-ratio -0.3", "void ratio"},
      {"--calibration " + spheres + " --measurements " + lab + " --unit kPa --hertz --nu 0.22", "Young's modulus"},
      {"--calibration " + spheres + " --vp-z 400 --vp-x 380 --rho 1600" + hertz, "confining pressure"},
      {"--calibration " + spheres + " --vp-z 400 --vp-x 380 --rho 1600 --estar 1e5", "wave speeds"},
      {"--calibration " + spheres + " --C11 190 --C22 180 --unit MPa", "need E*"},
  };
  for (const auto& [args, needle] : bad) {
    r = run(args + " --out " + out);
    EXPECT_EQ(r.rc, 2) << args << "\n" << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << args << "\n" << r.err;
    EXPECT_EQ(slurp(out), "previous\n") << args;
  }
}

TEST(Output, TableAndJsonSayHowManyPackingsTheCalibrationCameFrom) {
  // `fit` records between_packings in the provenance (docs/calibrate.md,
  // "Spread between packings"); a user inverting with a one-packing
  // calibration is told that its sigma misses the spread between packings.
  Calibration cal = test::dodecahedra_calibration();
  Measurement m = test::exact_measurement(cal.params, 6, 0.2);
  m.id = "x";
  InversionContext ctx;
  ctx.calibration_path = "cal.json";
  ctx.measurements_source = "test";
  auto table_of = [&](const Calibration& c) {
    const Inverter inv(c, InverseOptions{});
    return results_to_table(inv, ctx, inv.invert(std::vector<Measurement>{m}));
  };
  auto json_of = [&](const Calibration& c) {
    const Inverter inv(c, InverseOptions{});
    return nlohmann::json::parse(results_to_json(inv, ctx, inv.invert(std::vector<Measurement>{m})));
  };
  cal.provenance_json = "{}";
  EXPECT_EQ(table_of(cal).find("packings"), std::string::npos);
  EXPECT_FALSE(json_of(cal)["calibration"].contains("packings"));

  cal.provenance_json = R"({"between_packings": {"packings": 1, "note": "one packing"}})";
  const std::string one = table_of(cal);
  EXPECT_NE(one.find("packings     fitted to 1 packing: the calibration's sigma does not include"), std::string::npos)
      << one;
  EXPECT_EQ(json_of(cal)["calibration"]["packings"]["count"], 1);

  cal.provenance_json = R"({"between_packings": {"packings": 3, "method": "leave-one-packing-out jackknife",
                            "se": {"n": 0.077, "m": 0.0096}}})";
  const std::string three = table_of(cal);
  EXPECT_NE(three.find("fitted to 3 packings; spread between them (jackknife se) of n 0.077"), std::string::npos)
      << three;
}
