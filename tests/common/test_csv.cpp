#include <gtest/gtest.h>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"

using namespace polyelastic;

TEST(Csv, MetadataHeaderRowsAndLines) {
  const auto t = parse_csv("# shape: sphere\n# alpha_t = 0.8\nid, C11 ,K\n\na,1.5,2\nb,,3\n", "x.csv");
  EXPECT_EQ(t.metadata.at("shape"), "sphere");
  EXPECT_EQ(t.metadata.at("alpha_t"), "0.8");
  ASSERT_EQ(t.header.size(), 3u);
  EXPECT_EQ(t.header[1], "C11");
  ASSERT_EQ(t.rows.size(), 2u);
  EXPECT_EQ(t.row_line[0], 5u);
  EXPECT_DOUBLE_EQ(t.number(0, "C11"), 1.5);
  EXPECT_FALSE(t.optional_number(1, "C11").has_value());
  EXPECT_FALSE(t.optional_number(1, "absent").has_value());
}

TEST(Csv, ErrorsNameFileAndLine) {
  const auto t = parse_csv("id,C11\na,abc\nb,nan\n", "m.csv");
  try {
    t.number(0, "C11");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 2u);
    EXPECT_NE(std::string(e.what()).find("m.csv:2"), std::string::npos);
  }
  EXPECT_THROW(t.number(1, "C11"), InputError);
  EXPECT_THROW(t.number(0, "C22"), InputError);
  EXPECT_THROW(parse_csv("", "e.csv"), InputError);
  EXPECT_THROW(parse_csv("a,a\n", "d.csv"), InputError);
  EXPECT_THROW(parse_csv("a,b\n1\n", "w.csv"), InputError);
  EXPECT_THROW(read_csv("/nonexistent/file.csv"), InputError);
}

// Underflow is no error: a subnormal value reads back exactly; overflow is.
TEST(Csv, SubnormalNumbersAreFiniteNumbers) {
  EXPECT_EQ(parse_number("-2.4703282292062327e-323", "s.csv", 3, "velocity"), -2.4703282292062327e-323);
  EXPECT_EQ(parse_number("1e-400", "s.csv", 3, "x"), 0.0);
  EXPECT_THROW(parse_number("1e400", "s.csv", 3, "x"), InputError);
}
