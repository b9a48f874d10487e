// Measured-moduli CSV reader: valid files and every rejected input, each with
// its file and line.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "polyelastic/common/error.hpp"
#include "polyelastic/inverse/measurements.hpp"

using namespace polyelastic;

namespace {

// Expects parse_measurements(text) to throw an InputError at `line` whose
// message contains `needle`.
void expect_error(const std::string& text, std::size_t line, const std::string& needle) {
  try {
    parse_measurements(text, "m.csv");
    ADD_FAILURE() << "no error for:\n" << text;
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "m.csv");
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    if (line > 0) {
      EXPECT_NE(std::string(e.what()).find("m.csv:" + std::to_string(line)), std::string::npos);
    }
  }
}

}  // namespace

TEST(Measurements, ReadsAnySubsetWithSigmasAndPhi) {
  const std::string text =
      "# synthetic\n"
      "id,C11,C22,K,sigma_C11,phi,sigma_phi\n"
      "a,1.9,1.8,,0.02,0.62,0.003\n"
      "b,,,0.5,,,\n";
  const auto ms = parse_measurements(text, "m.csv");
  ASSERT_EQ(ms.size(), 2u);
  EXPECT_EQ(ms[0].id, "a");
  EXPECT_EQ(ms[0].line, 3u);
  EXPECT_EQ(ms[0].count(), 2);
  EXPECT_DOUBLE_EQ(ms[0].value[0], 1.9);
  EXPECT_DOUBLE_EQ(ms[0].sigma[0], 0.02);
  EXPECT_TRUE(std::isnan(ms[0].sigma[1]));  // default sigma
  EXPECT_FALSE(ms[0].has(Modulus::K));
  EXPECT_DOUBLE_EQ(ms[0].phi, 0.62);
  EXPECT_DOUBLE_EQ(ms[0].sigma_phi, 0.003);
  EXPECT_TRUE(ms[1].has(Modulus::K));
  EXPECT_EQ(ms[1].count(), 1);
  EXPECT_TRUE(std::isnan(ms[1].phi));
}

// The friction a friction-slope calibration (Eq. 29') needs: column mu.
TEST(Measurements, FrictionColumnIsReadAndChecked) {
  const auto ms = parse_measurements("id,C11,C22,mu\na,2.0,1.6,0.3\nb,2.1,1.7,\n", "m.csv");
  ASSERT_EQ(ms.size(), 2u);
  EXPECT_EQ(ms[0].friction, 0.3);
  EXPECT_TRUE(std::isnan(ms[1].friction));  // empty cell: not given
  expect_error("id,C11,C22,mu\na,2.0,1.6,-0.1\n", 2, "friction mu must be a finite number >= 0");
}

TEST(Measurements, ShippedExampleIsValid) {
  const auto ms = read_measurements(std::string(POLYELASTIC_SOURCE_DIR) + "/data/examples/measured-dodecahedra.csv");
  EXPECT_EQ(ms.size(), 8u);
  for (const auto& m : ms) EXPECT_TRUE(m.phi > 0.5 && m.phi < 0.7);
}

TEST(Measurements, RejectsBadFilesWithFileAndLine) {
  expect_error("", 0, "empty file");
  expect_error("# only a comment\n\n", 0, "empty file");
  expect_error("# c\nid,C11\n", 2, "no data rows");
  expect_error("# c\nid,C11,C13\na,1,2\n", 2, "unknown column 'C13'");
  expect_error("id,C11,sigma_K\na,1,0.1\n", 1, "'sigma_K' without column 'K'");
  expect_error("id,phi\na,0.6\n", 1, "no modulus column");
  expect_error("C11,C22\n1,2\n", 1, "missing column 'id'");
  expect_error("id,C11,sigma_phi\na,1,0.1\n", 1, "'sigma_phi' without column 'phi'");
  expect_error("id,C11,C11\na,1,2\n", 1, "duplicate column");
  expect_error("id,C11\na,1\nb,nan\n", 3, "not a finite number");
  expect_error("id,C11\na,1\nb,inf\n", 3, "not a finite number");
  expect_error("id,C11\na,abc\n", 2, "not a number");
  expect_error("id,C11\na,-1\n", 2, "moduli must be positive");
  expect_error("id,C11,K\na,1,0\n", 2, "K = 0.000000: moduli must be positive");
  expect_error("id,C11,C22,sigma_C22\na,1,,0.1\n", 2, "sigma_C22 given without C22");
  expect_error("id,C11,sigma_C11\na,1,0\n", 2, "sigma_C11 must be a positive");
  expect_error("id,C11,sigma_C11\na,1,-0.1\n", 2, "sigma_C11 must be a positive");
  expect_error("id,C11,C22\na,1,2\nb,,\n", 3, "no modulus given");
  expect_error("id,C11,phi\na,1,1.2\n", 2, "not a packing fraction");
  expect_error("id,C11,phi\na,1,0\n", 2, "not a packing fraction");
  expect_error("id,C11,phi,sigma_phi\na,1,,0.01\n", 2, "sigma_phi given without phi");
  expect_error("id,C11,phi,sigma_phi\na,1,0.6,-0.01\n", 2, "sigma_phi must be");
  expect_error("id,C11\n,1\n", 2, "empty id");
  expect_error("id,C11\na,1\nb,2\na,3\n", 4, "already used on line 2");
  expect_error("id,C11\na,1,2\n", 2, "row has 3 cells");
}

TEST(Measurements, MissingFileIsAnInputError) {
  EXPECT_THROW(read_measurements("/nonexistent/m.csv"), InputError);
}

TEST(Measurements, ValidateNamesSourceAndLine) {
  Measurement m;
  m.id = "x";
  m.line = 0;
  try {
    validate_measurement(m, "command line");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "command line");
    EXPECT_NE(std::string(e.what()).find("no modulus"), std::string::npos);
  }
}
