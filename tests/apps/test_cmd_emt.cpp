// `polyelastic emt`: runs the built executable and checks its exit status and
// what it prints (Table 1 EMT value row, JSON, option errors).
#include <gtest/gtest.h>


#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "support/run_exe.hpp"

#include "polyelastic/elasticity/emt.hpp"

using namespace polyelastic;

namespace {

using Result = polyelastic::test::ExeResult;

Result run(const std::string& args) { return polyelastic::test::run_exe(args); }

// The 14 numbers of the line labelled "EMT (value)", or none.
std::vector<double> value_row(const std::string& out) {
  std::istringstream in(out);
  std::string line;
  const std::string label = "EMT (value)";
  while (std::getline(in, line)) {
    if (line.compare(0, label.size(), label) != 0) continue;
    std::istringstream nums(line.substr(label.size()));
    std::vector<double> v;
    double x;
    while (nums >> x) v.push_back(x);
    return v;
  }
  return {};
}

}  // namespace

// The row printed for alpha_t = 0.8 is Table 1's "EMT (value)" row, in its
// column order r11 s11 r22 s22 r12 s12 r23 s23 r44 s44 r55 s55 n m, except for
// the two entries where Table 1 is not the closed form at <l^2> = d^2:
// s11 (Table 1 2.332, closed form 2.3314 -> 2.331) and m (Table 1 0.105 from
// the paper's simulated <l^2>; touching spheres give 1/(3 pi) -> 0.106).
TEST(CmdEmt, PrintsTable1EmtValueRow) {
  const Result r = run("emt --alpha-t 0.8");
  ASSERT_EQ(r.status, 0);
  const std::vector<double> row = value_row(r.out);
  const std::vector<double> table1 = {2.760, 2.332, 2.760, -1.166, 0.120, 0.034, 0.120,
                                      -0.069, 1.320, -0.549, 1.320, 0.274, 0.0, 0.105};
  ASSERT_EQ(row.size(), table1.size()) << r.out;
  for (std::size_t i = 0; i < row.size(); ++i) {
    SCOPED_TRACE("column " + std::to_string(i));
    if (i == 1) {
      EXPECT_NEAR(row[i], 2.331, 1e-12);
    } else if (i == 13) {
      EXPECT_NEAR(row[i], 0.106, 1e-12);
    } else {
      EXPECT_NEAR(row[i], table1[i], 1e-12);
    }
  }
}

// --mean-l2 reproduces the printed m: <l^2>/d^2 = 0.105 x 3 pi = 0.9896.
TEST(CmdEmt, MeanL2OptionGivesThePrintedM) {
  const Result r = run("emt --alpha-t 0.8 --mean-l2 0.9896");
  ASSERT_EQ(r.status, 0);
  const std::vector<double> row = value_row(r.out);
  ASSERT_EQ(row.size(), 14u) << r.out;
  EXPECT_NEAR(row[13], 0.105, 1e-12);
}

TEST(CmdEmt, JsonHasFullPrecisionClosedForms) {
  const Result r = run("emt --alpha-t 0.35 --mean-l2 0.98 --vp 0.5 --json");
  ASSERT_EQ(r.status, 0);
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("alpha_t").get<double>(), 0.35);
  EXPECT_EQ(j.at("n").get<double>(), 0.0);
  EXPECT_NEAR(j.at("m").get<double>(), 0.98 / (18 * 0.5), 1e-15);
  const TIModuli er = emt_r(0.35), es = emt_s(0.35);
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    EXPECT_EQ(j.at("r").at(name(id)).get<double>(), er.get(id)) << name(id);
    EXPECT_EQ(j.at("s").at(name(id)).get<double>(), es.get(id)) << name(id);
  }
}

TEST(CmdEmt, RejectsBadOptionsWithNonZeroExit) {
  for (const char* args : {"emt --alpha-t 1.5", "emt --alpha-t -0.1", "emt --mean-l2 0",
                           "emt --vp -1", "emt --vp nan", "emt --alpha-t nan", "emt --bogus"}) {
    SCOPED_TRACE(args);
    const Result r = run(args);
    EXPECT_NE(r.status, 0);
    EXPECT_TRUE(value_row(r.out).empty()) << r.out;
  }
}
