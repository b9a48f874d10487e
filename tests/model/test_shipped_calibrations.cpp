// The calibrations shipped in data/calibrations: every file reads and
// validates, the Table 1 rows are the printed digits, and the EMT file is the
// closed-form row. The Eq. 23 gauge sums of the printed rows are reported.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "polyelastic/elasticity/emt.hpp"
#include "polyelastic/model/calibration.hpp"

using namespace polyelastic;
using nlohmann::json;

namespace {

const std::string kDir = std::string(POLYELASTIC_SOURCE_DIR) + "/data/calibrations/";

struct Table1Row {
  const char* file;
  const char* shape;
  const char* row;
  double n, m;
  TIModuli r, s;
  double phi_iso, zc_iso;  // isotropic state (Sects. 3 and 5)
  double phi_zc_lowest;    // lowest Phi Z_c in the simulations (Sect. 6.2)
};

// Paper Table 1, transcribed from the text, and the isotropic states of the text.
const Table1Row kRows[] = {
    {"paper-table1-dodecahedra.json", "dodecahedron", "Simulation (dodecahedra)", -0.378, 0.145,
     TIModuli{2.617, 2.542, 0.225, 0.213, 1.132, 1.234}, TIModuli{4.151, -3.258, 0.387, 0.100, -1.694, 0.500},
     0.648, 12.05, 3.1},
    {"paper-table1-icosahedra.json", "icosahedron", "Simulation (icosahedra)", -0.400, 0.150,
     TIModuli{2.547, 2.563, 0.223, 0.215, 1.154, 1.172}, TIModuli{4.565, -3.482, 0.500, 0.200, -2.176, 0.932},
     0.632, 12.05, 3.1},
    {"paper-table1-spheres.json", "sphere", "Simulation (spheres)", -0.265, 0.160,
     TIModuli{2.490, 2.490, 0.240, 0.250, 1.065, 1.087}, TIModuli{3.105, -2.812, 0.255, 0.080, -2.000, 0.120},
     0.637, 6.03, 2.4},
};

// Eq. 23 weights applied to r or s.
double sum_w(const TIModuli& t) { return (t.C11 + 2 * t.C22 + 4 * t.C12 + 2 * t.C23) / 9.0; }

void expect_reference(const json& prov) {
  EXPECT_EQ(prov.at("reference").at("title").get<std::string>(),
            "Macro-elasticity of granular materials composed of polyhedral particles");
  EXPECT_EQ(prov.at("reference").at("journal").get<std::string>(), "Granular Matter");
  EXPECT_EQ(prov.at("reference").at("doi").get<std::string>(), "10.1007/s10035-023-01382-3");
  EXPECT_EQ(prov.at("table").get<std::string>(), "Table 1");
  EXPECT_TRUE(prov.at("ranges_estimated").get<bool>());
}

}  // namespace

// Every JSON file in data/calibrations passes the reader's validation, so a
// file added later is covered too.
TEST(ShippedCalibrations, EveryFileReads) {
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(kDir)) {
    if (entry.path().extension() != ".json") continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_NO_THROW((void)read_calibration(entry.path().string()));
    ++count;
  }
  EXPECT_GE(count, 4);
}

TEST(ShippedCalibrations, Table1SimulationRowsAsPrinted) {
  for (const Table1Row& t : kRows) {
    SCOPED_TRACE(t.file);
    const Calibration c = read_calibration(kDir + t.file);
    EXPECT_EQ(c.shape, t.shape);
    EXPECT_EQ(c.alpha_t, 0.8);  // "we set alpha_t = 0.8 in all simulations" (Sect. 4)
    EXPECT_EQ(c.params.n, t.n);
    EXPECT_EQ(c.params.m, t.m);
    EXPECT_EQ(c.params.r.as_array(), t.r.as_array());
    EXPECT_EQ(c.params.s.as_array(), t.s.as_array());
    EXPECT_FALSE(c.covariance.has_value());  // no uncertainty was published
    EXPECT_TRUE(c.published);
    EXPECT_EQ(c.fit.method, "published");
    EXPECT_EQ(c.fit.n_points, 0);
    EXPECT_EQ(c.fit.frictions, (std::vector<double>{0.1, 0.2, 0.3, 0.4}));
    // Ranges: lowest Phi Z_c of the text, up to the isotropic Z_c Phi rounded up.
    EXPECT_EQ(c.fit.phi_zc_min, t.phi_zc_lowest);
    EXPECT_GE(c.fit.phi_zc_max, t.zc_iso * t.phi_iso);
    EXPECT_LT(c.fit.phi_zc_max, t.zc_iso * t.phi_iso + 0.01);
    // a_c: from 0 to (just below) where the published C44/K reaches zero.
    EXPECT_EQ(c.fit.ac_min, 0.0);
    const double ac_c44_zero = t.r.C44 / -t.s.C44;
    EXPECT_LE(c.fit.ac_max, ac_c44_zero);
    EXPECT_GT(c.fit.ac_max, ac_c44_zero - 0.01);
    // the unjamming point -n/m of Sect. 6.2 (text: ~2.6 polyhedra, ~1.65 spheres)
    // lies below the calibrated range
    EXPECT_LT(c.params.unjamming_phi_zc(), c.fit.phi_zc_min);
    const json prov = json::parse(c.provenance_json);
    expect_reference(prov);
    EXPECT_EQ(prov.at("row").get<std::string>(), t.row);
    EXPECT_NE(prov.at("uncertainty").get<std::string>().find("none published"), std::string::npos);
  }
}

// Information, not a failure: how far the printed rows are from the gauge
// (sum_w r = 1, sum_w s = 0) and from Eq. 6 for r and s. The values are what
// the printed digits give; they are also recorded in each file's provenance.
TEST(ShippedCalibrations, GaugeSumsOfThePrintedRows) {
  const std::map<std::string, std::array<double, 4>> expected = {
      // sum_w r, sum_w s, r22 - r23 - 2 r44, s22 - s23 - 2 s44
      {"paper-table1-dodecahedra.json", {9.027 / 9, -0.617 / 9, 0.065, 0.030}},
      {"paper-table1-icosahedra.json", {8.995 / 9, 0.001 / 9, 0.040, 0.670}},
      {"paper-table1-spheres.json", {8.930 / 9, -1.339 / 9, 0.110, 1.108}},
  };
  for (const Table1Row& t : kRows) {
    SCOPED_TRACE(t.file);
    const Calibration c = read_calibration(kDir + t.file);
    const auto& e = expected.at(t.file);
    const double swr = sum_w(c.params.r), sws = sum_w(c.params.s);
    const double eq6r = c.params.r.C22 - c.params.r.C23 - 2 * c.params.r.C44;
    const double eq6s = c.params.s.C22 - c.params.s.C23 - 2 * c.params.s.C44;
    EXPECT_NEAR(swr, e[0], 1e-12);
    EXPECT_NEAR(sws, e[1], 1e-12);
    EXPECT_NEAR(eq6r, e[2], 1e-12);
    EXPECT_NEAR(eq6s, e[3], 1e-12);
    const json cons = json::parse(c.provenance_json).at("consistency_of_printed_row");
    EXPECT_NEAR(cons.at("sum_w_r").get<double>(), swr, 1e-6);
    EXPECT_NEAR(cons.at("sum_w_s").get<double>(), sws, 1e-6);
    EXPECT_NEAR(cons.at("r22_minus_r23_minus_2r44").get<double>(), eq6r, 1e-6);
    EXPECT_NEAR(cons.at("s22_minus_s23_minus_2s44").get<double>(), eq6s, 1e-6);
    std::printf("  %-32s sum_w r = %.6f (1 %+.4f)  sum_w s = %+.6f  Eq.6 r: %+.3f  Eq.6 s: %+.3f\n",
                t.file, swr, swr - 1, sws, eq6r, eq6s);
    RecordProperty(std::string(t.file) + ".sum_w_r", std::to_string(swr));
  }
}

TEST(ShippedCalibrations, EmtRowIsTheClosedFormAtAlpha08) {
  const Calibration c = read_calibration(kDir + "emt-alpha0.8.json");
  EXPECT_EQ(c.alpha_t, 0.8);
  EXPECT_EQ(c.fit.method, "emt");
  EXPECT_FALSE(c.covariance.has_value());
  EXPECT_FALSE(c.published);  // r, s computed here; only m is a printed value
  EXPECT_EQ(c.params.n, 0.0);
  EXPECT_EQ(c.params.m, 0.105);  // Table 1 as printed
  // m = 0.105 is Eq. 26 with <l^2>/d^2 = 0.105 x 3 pi = 0.9896
  EXPECT_NEAR(emt_m(0.105 * 3 * M_PI, kSphereVolumeOverD3), c.params.m, 1e-15);
  const TIModuli r = emt_r(0.8), s = emt_s(0.8);
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    SCOPED_TRACE(name(id));
    EXPECT_DOUBLE_EQ(c.params.r.get(id), r.get(id));
    EXPECT_DOUBLE_EQ(c.params.s.get(id), s.get(id));
  }
  EXPECT_NEAR(sum_w(c.params.r), 1.0, 1e-15);
  EXPECT_NEAR(sum_w(c.params.s), 0.0, 1e-15);
  EXPECT_EQ(c.fit.ac_min, -0.5);
  EXPECT_EQ(c.fit.ac_max, 1.0);
  expect_reference(json::parse(c.provenance_json));
}

// The worked example of docs/model.md, so that the page stays true.
TEST(ShippedCalibrations, DocsModelWorkedExample) {
  const Calibration c = read_calibration(kDir + "paper-table1-dodecahedra.json");
  const double phi_zc = 7.0, a_c = 5.0 * (0.40 - 0.30) / 2.0;
  EXPECT_NEAR(a_c, 0.25, 1e-15);
  EXPECT_NEAR(c.params.bulk(phi_zc), 0.637, 1e-12);
  const TIModuli m = c.params.moduli(phi_zc, a_c, 0.0);
  EXPECT_NEAR(m.C11, 2.3281, 5e-5);
  EXPECT_NEAR(m.C22, 1.1004, 5e-5);
  EXPECT_NEAR(m.C12, 0.2050, 5e-5);
  EXPECT_NEAR(m.C23, 0.1516, 5e-5);
  EXPECT_NEAR(m.C44, 0.4513, 5e-5);
  EXPECT_NEAR(m.C55, 0.8657, 5e-5);
  EXPECT_NEAR(m.K(), 0.6280, 5e-5);  // Eq. 23 on the model moduli, not 0.637
  EXPECT_NEAR(m.C22 - m.C23 - 2 * m.C44, 0.046, 5e-4);
  EXPECT_NEAR((m.C11 / c.params.bulk(phi_zc) - c.params.r.C11) / c.params.s.C11, 0.25, 1e-12);
  const Calibration e = read_calibration(kDir + "emt-alpha0.8.json");
  EXPECT_NEAR(e.params.bulk(phi_zc), 0.735, 1e-12);
  EXPECT_NEAR(e.params.modulus(Modulus::C11, phi_zc, a_c, 0.0), 2.457, 5e-4);
  EXPECT_NEAR(e.params.modulus(Modulus::C44, phi_zc, a_c, 0.0), 0.869, 5e-4);
}
