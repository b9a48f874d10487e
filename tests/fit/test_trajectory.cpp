// Trajectory CSV: reader validation (file and line in every error), atomic
// write and append + read round trips.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "polyelastic/common/error.hpp"
#include "polyelastic/model/trajectory.hpp"
#include "support/temp_path.hpp"
#include "synthetic.hpp"

using namespace polyelastic;

namespace {

std::string temp_path(const std::string& name) { return polyelastic::test::temp_path("trajectory_", name); }

Trajectory sample(int n_pre = 5, int n_post = 3) {
  synthetic::Rng rng(7);
  synthetic::PathSpec path;
  path.n_pre = n_pre;
  path.n_post = n_post;
  Trajectory t = synthetic::make_trajectory(synthetic::paper_dodecahedra(), path,
                                            synthetic::default_sigma_rel(), rng);
  t.rows[1].xi = std::numeric_limits<double>::quiet_NaN();  // "not computed"
  t.rows[2].inertial_number = std::numeric_limits<double>::quiet_NaN();
  // Z_c over all particles: below the non-rattlers' value when there are
  // rattlers; row 3 leaves it unknown (NaN, an empty cell).
  for (auto& r : t.rows) r.zc_all = r.zc * 0.97;
  t.rows[3].zc_all = std::numeric_limits<double>::quiet_NaN();
  // The force-weighted fabric's anisotropy: above a_c in a sheared packing; row 4 unknown.
  for (auto& r : t.rows) r.af = 1.4 * r.ac + 0.01;
  t.rows[4].af = std::numeric_limits<double>::quiet_NaN();
  return t;
}

void expect_same_row(const TrajectoryRow& a, const TrajectoryRow& b) {
  const double da[] = {a.eps_q, a.eps_z, a.q_over_p, a.p_over_estar, a.phi, a.z, a.zc, a.ac, a.C11,
                       a.C22, a.C12, a.C23, a.C44, a.C55, a.K, a.sym_residual, a.xi, a.inertial_number,
                       a.zc_all, a.af};
  const double db[] = {b.eps_q, b.eps_z, b.q_over_p, b.p_over_estar, b.phi, b.z, b.zc, b.ac, b.C11,
                       b.C22, b.C12, b.C23, b.C44, b.C55, b.K, b.sym_residual, b.xi, b.inertial_number,
                       b.zc_all, b.af};
  for (std::size_t k = 0; k < std::size(da); ++k) {
    if (std::isnan(da[k])) {
      EXPECT_TRUE(std::isnan(db[k])) << "field " << k;
    } else {
      EXPECT_EQ(da[k], db[k]) << "field " << k;  // %.17g round-trips exactly
    }
  }
  EXPECT_EQ(a.n_simple, b.n_simple);
  EXPECT_EQ(a.n_double, b.n_double);
  EXPECT_EQ(a.n_triple, b.n_triple);
  EXPECT_EQ(a.n_particles, b.n_particles);
  EXPECT_EQ(a.n_rattlers, b.n_rattlers);
  EXPECT_EQ(a.method, b.method);
}

// A valid file text whose row `bad_row` (0-based) has `column` replaced by `value`.
std::string with_cell(const std::string& column, const std::string& value, int bad_row = 1) {
  std::string text = trajectory_to_csv(sample());
  std::istringstream in(text);
  std::string line, out;
  int row = -1;
  std::size_t col = 0;
  const auto& cols = trajectory_columns();
  for (std::size_t c = 0; c < cols.size(); ++c)
    if (cols[c] == column) col = c;
  while (std::getline(in, line)) {
    if (line[0] != '#') {
      if (row == bad_row) {
        std::vector<std::string> cells;
        std::stringstream ls(line);
        std::string cell;
        while (std::getline(ls, cell, ',')) cells.push_back(cell);
        if (line.back() == ',') cells.push_back("");
        cells[col] = value;
        line.clear();
        for (std::size_t c = 0; c < cells.size(); ++c) line += (c ? "," : "") + cells[c];
      }
      ++row;
    }
    out += line + "\n";
  }
  return out;
}

// Line number of data row k (0-based) in the text written by trajectory_to_csv.
std::size_t data_line(const std::string& text, int k) {
  std::istringstream in(text);
  std::string line;
  std::size_t n = 0;
  int row = -1;
  while (std::getline(in, line)) {
    ++n;
    if (line[0] == '#') continue;
    if (row == k) return n;
    ++row;
  }
  return 0;
}

void expect_error(const std::string& text, std::size_t line, const std::string& fragment) {
  try {
    parse_trajectory(text, "traj.csv");
    FAIL() << "no error for: " << fragment;
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "traj.csv");
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    if (line > 0) {
      EXPECT_NE(std::string(e.what()).find("traj.csv:" + std::to_string(line)), std::string::npos);
    }
  }
}

}  // namespace

TEST(Trajectory, WriteReadRoundTripIsExact) {
  const Trajectory t = sample();
  const std::string path = temp_path("roundtrip.csv");
  write_trajectory(path, t);
  const Trajectory u = read_trajectory(path);
  ASSERT_EQ(u.rows.size(), t.rows.size());
  for (std::size_t i = 0; i < t.rows.size(); ++i) expect_same_row(t.rows[i], u.rows[i]);
  EXPECT_EQ(u.meta("format").value(), kTrajectoryFormat);
  EXPECT_EQ(u.meta("shape").value(), "dodecahedron");
  EXPECT_DOUBLE_EQ(u.meta_number("alpha_t").value(), 0.8);
  EXPECT_DOUBLE_EQ(u.meta_number("mu").value(), 0.1);
  EXPECT_EQ(u.meta("synthetic").value(), t.metadata.at("synthetic"));
  EXPECT_EQ(u.path, path);
  EXPECT_EQ(u.where(0), path + ":" + std::to_string(u.row_line[0]));
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

TEST(Trajectory, AppendCreatesHeaderThenAppendsAndReadsBack) {
  const Trajectory t = sample();
  const std::string path = temp_path("append.csv");
  for (const auto& r : t.rows) append_trajectory_row(path, t.metadata, r);
  const Trajectory u = read_trajectory(path);
  ASSERT_EQ(u.rows.size(), t.rows.size());
  for (std::size_t i = 0; i < t.rows.size(); ++i) expect_same_row(t.rows[i], u.rows[i]);
  EXPECT_EQ(u.metadata, read_trajectory(path).metadata);
  EXPECT_EQ(u.meta("shape").value(), "dodecahedron");
  EXPECT_EQ(u.meta("seed").value(), t.metadata.at("seed"));
  // The same text as a one-shot write: the header is written exactly once.
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  Trajectory with_format = t;
  with_format.metadata["format"] = kTrajectoryFormat;
  EXPECT_EQ(ss.str(), trajectory_to_csv(with_format));
}

TEST(Trajectory, AppendRefusesAForeignFileAndBadRows) {
  const std::string path = temp_path("foreign.csv");
  {
    std::ofstream f(path);
    f << "# shape: sphere\nid,C11\na,1\n";
  }
  const Trajectory t = sample();
  try {
    append_trajectory_row(path, t.metadata, t.rows[0]);
    FAIL() << "appended to a foreign file";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 2u);
  }
  TrajectoryRow bad = t.rows[0];
  bad.C44 = std::numeric_limits<double>::quiet_NaN();
  const std::string fresh = temp_path("nan-row.csv");
  EXPECT_THROW(append_trajectory_row(fresh, t.metadata, bad), NumericalError);
  EXPECT_FALSE(std::filesystem::exists(fresh));  // nothing partial written
  bad = t.rows[0];
  bad.method = "a,b";
  EXPECT_THROW(append_trajectory_row(fresh, t.metadata, bad), ConfigError);
  EXPECT_FALSE(std::filesystem::exists(fresh));
}

// The text of a file written before its last k columns existed (k = 1: af,
// k = 2: zc_all and af): the same file without them.
std::string without_last(const std::string& text, int k) {
  std::istringstream in(text);
  std::string l, out;
  while (std::getline(in, l)) {
    if (l[0] != '#')
      for (int c = 0; c < k; ++c) l = l.substr(0, l.rfind(','));
    out += l + "\n";
  }
  return out;
}

TEST(Trajectory, FileWithoutTheLateColumnsReadsThemAsUnknown) {
  const Trajectory t = sample();
  const std::string text = trajectory_to_csv(t);
  ASSERT_NE(text.find(",method,zc_all,af\n"), std::string::npos);
  for (int k : {1, 2}) {
    const std::string old = without_last(text, k);
    ASSERT_EQ(old.find(",af"), std::string::npos);
    ASSERT_EQ(old.find("zc_all") == std::string::npos, k == 2);
    const Trajectory u = parse_trajectory(old, "old.csv");
    ASSERT_EQ(u.rows.size(), t.rows.size());
    for (std::size_t i = 0; i < t.rows.size(); ++i) {
      TrajectoryRow expected = t.rows[i];
      expected.af = std::numeric_limits<double>::quiet_NaN();
      if (k == 2) expected.zc_all = std::numeric_limits<double>::quiet_NaN();
      expect_same_row(expected, u.rows[i]);
    }
  }
  // A negative zc_all is refused like a negative zc.
  expect_error(with_cell("zc_all", "-1", 2), data_line(text, 2), "must be non-negative");
}

// A campaign begun by an older version resumes with a newer one: its rows go
// on in the file's own header, so the file stays one table.
TEST(Trajectory, AppendToAFileWithoutTheLateColumnsKeepsItsHeader) {
  const Trajectory t = sample();
  for (int k : {1, 2}) {
    const std::string path = temp_path("old-header-" + std::to_string(k) + ".csv");
    Trajectory first = t;
    first.rows.resize(2);
    {
      std::ofstream f(path, std::ios::binary);
      f << without_last(trajectory_to_csv(first), k);
    }
    append_trajectory_row(path, t.metadata, t.rows[2]);
    std::ifstream f(path);
    std::stringstream ss;
    ss << f.rdbuf();
    EXPECT_EQ(ss.str().find(",af"), std::string::npos);
    EXPECT_EQ(ss.str().find("zc_all") == std::string::npos, k == 2);
    const Trajectory u = read_trajectory(path);
    ASSERT_EQ(u.rows.size(), 3u);
    TrajectoryRow expected = t.rows[2];
    expected.af = std::numeric_limits<double>::quiet_NaN();
    if (k == 2) expected.zc_all = std::numeric_limits<double>::quiet_NaN();
    expect_same_row(expected, u.rows[2]);
  }
}

TEST(Trajectory, MissingColumnNamesFileAndHeaderLine) {
  std::string text = trajectory_to_csv(sample());
  const std::size_t pos = text.find(",C44,");
  ASSERT_NE(pos, std::string::npos);
  text.replace(pos, 5, ",C4x,");
  expect_error(text, data_line(text, -1), "missing column 'C44'");
}

TEST(Trajectory, NaNAndNonNumbersNameTheLine) {
  std::string text = with_cell("C12", "nan", 2);
  expect_error(text, data_line(text, 2), "column 'C12'");
  text = with_cell("phi", "abc", 3);
  expect_error(text, data_line(text, 3), "'abc' is not a number");
  text = with_cell("K", "inf", 0);
  expect_error(text, data_line(text, 0), "not a finite number");
  // An empty required cell is an error, an empty xi is "not computed".
  text = with_cell("C11", "", 1);
  expect_error(text, data_line(text, 1), "empty value");
  EXPECT_TRUE(std::isnan(parse_trajectory(with_cell("xi", "", 1), "t.csv").rows[1].xi));
}

TEST(Trajectory, WrongCellCountNamesTheLine) {
  std::string text = trajectory_to_csv(sample());
  const std::size_t line = data_line(text, 4);
  // Drop the last cell of data row 4.
  std::istringstream in(text);
  std::string l, out;
  std::size_t n = 0;
  while (std::getline(in, l)) {
    if (++n == line) l = l.substr(0, l.rfind(','));
    out += l + "\n";
  }
  expect_error(out, line, "cells, header has");
}

TEST(Trajectory, CountsPhiAndFormatAreValidated) {
  std::string text = with_cell("n_double", "2.5", 1);
  expect_error(text, data_line(text, 1), "not a non-negative integer");
  text = with_cell("n_rattlers", "-1", 2);
  expect_error(text, data_line(text, 2), "not a non-negative integer");
  text = with_cell("n_particles", "0", 0);
  expect_error(text, data_line(text, 0), "n_particles");
  text = with_cell("phi", "1.2", 0);
  expect_error(text, data_line(text, 0), "not in (0, 1)");
  text = trajectory_to_csv(sample());
  text.replace(text.find(kTrajectoryFormat), std::string(kTrajectoryFormat).size(), "other/2");
  expect_error(text, 0, "metadata 'format'");
  text = trajectory_to_csv(sample());
  text.replace(text.find("# alpha_t: 0.8"), 14, "# alpha_t: x.8");
  expect_error(text, 0, "metadata 'alpha_t'");
  // Header only: no rows.
  text = trajectory_to_csv(sample());
  text = text.substr(0, text.find('\n', text.find("eps_q,")) + 1);
  expect_error(text, data_line(text, -1), "no data rows");
  EXPECT_THROW(read_trajectory("/nonexistent/t.csv"), InputError);
}
