#include "polyelastic/model/trajectory.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"

namespace polyelastic {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The trajectory format as one table: name, kind and field of every column,
// in file order (DESIGN.md "File formats"). Reading, writing and checking a
// row all walk this table, so a column is added in one place.
// Late: an optional column added after the format's first files; a file may
// lack it altogether (read as NaN), and rows appended to such a file keep its
// header (append_trajectory_row).
enum class Kind { Real, Optional, Count, Text, Late };
struct Column {
  const char* name;
  Kind kind;
  double TrajectoryRow::*real = nullptr;  // Real, Optional
  long TrajectoryRow::*count = nullptr;   // Count
};
constexpr Column real(const char* n, double TrajectoryRow::*f) { return {n, Kind::Real, f, nullptr}; }
constexpr Column optional(const char* n, double TrajectoryRow::*f) { return {n, Kind::Optional, f, nullptr}; }
constexpr Column count(const char* n, long TrajectoryRow::*f) { return {n, Kind::Count, nullptr, f}; }
constexpr Column late(const char* n, double TrajectoryRow::*f) { return {n, Kind::Late, f, nullptr}; }

using R = TrajectoryRow;
const Column kColumns[] = {
    real("eps_q", &R::eps_q),         real("eps_z", &R::eps_z),
    real("q_over_p", &R::q_over_p),   real("p_over_estar", &R::p_over_estar),
    real("phi", &R::phi),             real("z", &R::z),
    real("zc", &R::zc),               count("n_simple", &R::n_simple),
    count("n_double", &R::n_double),  count("n_triple", &R::n_triple),
    count("n_particles", &R::n_particles), count("n_rattlers", &R::n_rattlers),
    real("ac", &R::ac),               real("C11", &R::C11),
    real("C22", &R::C22),             real("C12", &R::C12),
    real("C23", &R::C23),             real("C44", &R::C44),
    real("C55", &R::C55),             real("K", &R::K),
    real("sym_residual", &R::sym_residual),
    // xi and the inertial number may be left empty: they are only computed
    // when asked (DESIGN.md, "a scene carries only what it needs").
    optional("xi", &R::xi),           optional("inertial_number", &R::inertial_number),
    {"method", Kind::Text},
    // Since 2026-12-14: Eq. 12 over all particles (TrajectoryRow::zc_all).
    late("zc_all", &R::zc_all),
    // Since 2026-12-15: anisotropy of the normal-force-weighted fabric (TrajectoryRow::af).
    late("af", &R::af),
};
constexpr int count_late() {
  int n = 0;
  for (const Column& c : kColumns) n += c.kind == Kind::Late;
  return n;
}
constexpr int kLateColumns = count_late();


// The shortest of %.15g, %.16g, %.17g that reads back to the same double:
// write -> read is lossless (17 digits always are) and files stay readable.
std::string fmt(double v) {
  if (std::isnan(v)) return "";
  char buf[32];
  for (int digits = 15; digits <= 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

long count_cell(const CsvTable& t, std::size_t r, const char* col) {
  const double v = t.number(r, col);
  if (v < 0 || v != std::floor(v) || v > 1e15)
    throw InputError(t.path, t.row_line[r],
                     std::string("column '") + col + "': '" + t.cell(r, col) +
                         "' is not a non-negative integer");
  return static_cast<long>(v);
}


void check_text(const std::string& s, const std::string& what, bool allow_comma) {
  for (char c : s)
    if (c == '\n' || c == '\r' || (!allow_comma && c == ','))
      throw ConfigError(what + " '" + s + "' contains a newline" +
                        (allow_comma ? std::string() : std::string(" or a comma")));
}

// A row is checked before it is written, so that no file ever holds a row the
// reader would reject.
void check_row(const TrajectoryRow& row) {
  for (const Column& c : kColumns) {
    if (c.kind == Kind::Real && !std::isfinite(row.*c.real))
      throw NumericalError(std::string("trajectory row: column '") + c.name + "' is not finite; not written");
    if ((c.kind == Kind::Optional || c.kind == Kind::Late) && std::isinf(row.*c.real))
      throw NumericalError(std::string("trajectory row: column '") + c.name + "' is infinite; not written");
  }
  if (row.n_simple < 0 || row.n_double < 0 || row.n_triple < 0 || row.n_particles <= 0 ||
      row.n_rattlers < 0)
    throw NumericalError("trajectory row has a negative count or no particles; not written");
  check_text(row.method, "method", false);
}

// The header with the first n_late of the Late columns (files written before
// the others existed); the default: all of them.
std::string header_text(int n_late = kLateColumns) {
  std::string h;
  int late_seen = 0;
  for (const Column& c : kColumns)
    if (c.kind != Kind::Late || late_seen++ < n_late) h += (h.empty() ? "" : ",") + std::string(c.name);
  return h + "\n";
}

std::string metadata_text(std::map<std::string, std::string> metadata) {
  metadata.emplace("format", kTrajectoryFormat);
  std::string s;
  // 'format' first, so that a reader sees the tag before anything else.
  s += "# format: " + metadata.at("format") + "\n";
  for (const auto& [k, v] : metadata) {
    if (k == "format") continue;
    check_text(k, "metadata key", false);
    check_text(v, "metadata value", true);
    if (k.empty() || k.find(':') != std::string::npos || k.find('=') != std::string::npos)
      throw ConfigError("metadata key '" + k + "' is empty or contains ':' or '='");
    s += "# " + k + ": " + v + "\n";
  }
  return s;
}

std::string row_text(const TrajectoryRow& r, int n_late = kLateColumns) {
  std::string s;
  int late_seen = 0;
  for (const Column& c : kColumns) {
    if (c.kind == Kind::Late && late_seen++ >= n_late) continue;
    if (!s.empty()) s += ',';
    switch (c.kind) {
      case Kind::Real:
      case Kind::Optional:
      case Kind::Late: s += fmt(r.*c.real); break;
      case Kind::Count: s += std::to_string(r.*c.count); break;
      case Kind::Text: s += r.method; break;
    }
  }
  return s + "\n";
}

}  // namespace

const std::vector<std::string>& trajectory_columns() {
  static const std::vector<std::string> cols = [] {
    std::vector<std::string> v;
    for (const Column& c : kColumns) v.emplace_back(c.name);
    return v;
  }();
  return cols;
}

std::optional<std::string> Trajectory::meta(const std::string& key) const {
  auto it = metadata.find(key);
  if (it == metadata.end()) return std::nullopt;
  return it->second;
}

double Trajectory::friction() const {
  return meta_number("mu").value_or(std::numeric_limits<double>::quiet_NaN());
}

std::optional<double> Trajectory::meta_number(const std::string& key) const {
  const auto v = meta(key);
  if (!v) return std::nullopt;
  return parse_number(*v, path, 0, "metadata '" + key + "'");
}

std::string Trajectory::where(std::size_t i) const {
  if (i < row_line.size()) return path + ":" + std::to_string(row_line[i]);
  return path + " (row " + std::to_string(i + 1) + ")";
}

Trajectory parse_trajectory(const std::string& text, const std::string& path) {
  const CsvTable t = parse_csv(text, path);
  const std::size_t hline = t.header_line;
  for (const Column& c : kColumns)
    if (c.kind != Kind::Late && !t.has_column(c.name))
      throw InputError(path, hline, std::string("missing column '") + c.name + "'");
  if (t.rows.empty()) throw InputError(path, hline, "no data rows after the header");

  Trajectory tr;
  tr.path = path;
  tr.metadata = t.metadata;
  if (const auto f = tr.meta("format"); f && *f != kTrajectoryFormat)
    throw InputError(path, 0, "metadata 'format' is '" + *f + "', expected " + kTrajectoryFormat);
  for (const char* key : {"alpha_t", "k_n", "p_over_estar", "mu"}) tr.meta_number(key);

  tr.rows.reserve(t.rows.size());
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    const std::size_t line = t.row_line[r];
    TrajectoryRow row;
    for (const Column& c : kColumns) {
      switch (c.kind) {
        case Kind::Real: row.*c.real = t.number(r, c.name); break;
        case Kind::Optional: {
          const auto v = t.optional_number(r, c.name);
          row.*c.real = v ? *v : kNaN;
          break;
        }
        case Kind::Late: {
          const auto v = t.has_column(c.name) ? t.optional_number(r, c.name) : std::nullopt;
          row.*c.real = v ? *v : kNaN;
          break;
        }
        case Kind::Count: row.*c.count = count_cell(t, r, c.name); break;
        case Kind::Text: row.method = t.cell(r, c.name); break;
      }
    }
    if (row.n_particles == 0) throw InputError(path, line, "column 'n_particles': must be > 0");
    if (!(row.phi > 0 && row.phi < 1))
      throw InputError(path, line, "column 'phi': " + t.cell(r, "phi") + " is not in (0, 1)");
    if (row.zc < 0 || row.z < 0 || row.zc_all < 0)
      throw InputError(path, line, "columns 'z', 'zc', 'zc_all': must be non-negative");
    tr.rows.push_back(std::move(row));
    tr.row_line.push_back(line);
  }
  return tr;
}

const char* to_string(ZcCount c) { return c == ZcCount::AllParticles ? "all" : "non-rattlers"; }

ZcCount zc_count_from_string(const std::string& s) {
  if (s == "non-rattlers") return ZcCount::NonRattlers;
  if (s == "all") return ZcCount::AllParticles;
  throw ConfigError("Z_c count '" + s + "': expected non-rattlers or all");
}

Trajectory with_zc_count(Trajectory t, ZcCount c) {
  if (c == ZcCount::NonRattlers) return t;
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    if (!std::isfinite(t.rows[i].zc_all))
      throw InputError(t.path, i < t.row_line.size() ? t.row_line[i] : 0,
                       "column 'zc_all' is empty or absent, but Z_c over all particles was asked (--zc-count all); "
                       "trajectories written before 2026-12-14 do not count it: run the campaign again, or use "
                       "--zc-count non-rattlers (the default)");
    t.rows[i].zc = t.rows[i].zc_all;
  }
  return t;
}

Trajectory read_trajectory(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open trajectory file");
  std::ostringstream ss;
  ss << f.rdbuf();
  return parse_trajectory(ss.str(), path);
}

std::string trajectory_to_csv(const Trajectory& t) {
  std::string s = metadata_text(t.metadata) + header_text();
  for (const auto& r : t.rows) {
    check_row(r);
    s += row_text(r);
  }
  return s;
}

void write_trajectory(const std::string& path, const Trajectory& t) {
  write_file_atomic(path, trajectory_to_csv(t));
}

void append_trajectory_row(const std::string& path,
                           const std::map<std::string, std::string>& metadata,
                           const TrajectoryRow& row) {
  check_row(row);
  bool fresh = true;
  int n_late = kLateColumns;
  {
    std::ifstream in(path, std::ios::binary);
    if (in) {
      // Only the lines up to the header are read: appending stays O(1) in
      // the length of the file.
      std::string raw;
      std::size_t n = 0;
      while (std::getline(in, raw)) {
        ++n;
        if (!raw.empty() && raw.back() == '\r') raw.pop_back();
        const auto b = raw.find_first_not_of(" \t");
        if (b == std::string::npos || raw[b] == '#') continue;
        fresh = false;
        // A file begun before some Late columns existed keeps its header: its
        // rows go on without them, so a campaign resumed by a newer version
        // stays one readable table.
        n_late = -1;
        for (int k = kLateColumns; k >= 0 && n_late < 0; --k)
          if (raw + "\n" == header_text(k)) n_late = k;
        if (n_late < 0)
          throw InputError(path, n, "existing file's header is not the trajectory header; not appending");
        break;
      }
      if (fresh && n > 0)
        throw InputError(path, n, "existing file has metadata but no header; not appending");
    }
  }
  // Fail before touching the file if the metadata cannot be written.
  const std::string head = fresh ? metadata_text(metadata) + header_text() : std::string();
  std::ofstream out(path, std::ios::binary | std::ios::app);
  if (!out) throw InputError(path, 0, "cannot open trajectory file for appending");
  out << head << row_text(row, n_late);
  out.flush();
  if (!out) throw InputError(path, 0, "write failed while appending a trajectory row");
}

}  // namespace polyelastic
