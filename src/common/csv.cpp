#include "polyelastic/common/csv.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

#include "polyelastic/common/error.hpp"

namespace polyelastic {

std::string trim(const std::string& s) {
  const char* ws = " \t\r\n";
  const auto b = s.find_first_not_of(ws);
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(ws);
  return s.substr(b, e - b + 1);
}

namespace {

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == ',') {
      out.push_back(trim(cur));
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(trim(cur));
  return out;
}

}  // namespace

double parse_number(const std::string& text, const std::string& file, std::size_t line,
                    const std::string& what) {
  const std::string t = trim(text);
  if (t.empty()) throw InputError(file, line, what + ": empty value");
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (end == t.c_str() || *end != '\0')
    throw InputError(file, line, what + ": '" + t + "' is not a number");
  // ERANGE alone is no error: strtod sets it on underflow too, and returns
  // the subnormal (or zero) that format_exact wrote, e.g. a velocity of
  // -2.47e-323 left by a relaxation; overflow gives +-inf, caught here.
  if (!std::isfinite(v))
    throw InputError(file, line, what + ": '" + t + "' is not a finite number");
  return v;
}

std::optional<std::size_t> CsvTable::column(const std::string& name) const {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return i;
  return std::nullopt;
}

std::string CsvTable::cell(std::size_t r, const std::string& name) const {
  const auto c = column(name);
  return c ? rows.at(r).at(*c) : std::string{};
}

double CsvTable::number(std::size_t r, const std::string& name) const {
  if (!column(name)) throw InputError(path, 0, "missing column '" + name + "'");
  return parse_number(cell(r, name), path, row_line.at(r), "column '" + name + "'");
}

std::optional<double> CsvTable::optional_number(std::size_t r, const std::string& name) const {
  const std::string c = cell(r, name);
  if (c.empty()) return std::nullopt;
  return parse_number(c, path, row_line.at(r), "column '" + name + "'");
}

CsvTable parse_csv(const std::string& text, const std::string& path) {
  CsvTable t;
  t.path = path;
  std::istringstream in(text);
  std::string raw;
  std::size_t lineno = 0;
  while (std::getline(in, raw)) {
    ++lineno;
    const std::string line = trim(raw);
    if (line.empty()) continue;
    if (line[0] == '#') {
      std::string body = trim(line.substr(1));
      auto sep = body.find(':');
      const auto eq = body.find('=');
      if (sep == std::string::npos || (eq != std::string::npos && eq < sep)) sep = eq;
      if (sep != std::string::npos)
        t.metadata[trim(body.substr(0, sep))] = trim(body.substr(sep + 1));
      continue;
    }
    auto cells = split(line);
    if (t.header.empty()) {
      std::set<std::string> seen;
      for (const auto& c : cells) {
        if (c.empty()) throw InputError(path, lineno, "empty column name in header");
        if (!seen.insert(c).second)
          throw InputError(path, lineno, "duplicate column '" + c + "' in header");
      }
      t.header = std::move(cells);
      t.header_line = lineno;
      continue;
    }
    if (cells.size() != t.header.size())
      throw InputError(path, lineno,
                       "row has " + std::to_string(cells.size()) + " cells, header has " +
                           std::to_string(t.header.size()));
    t.rows.push_back(std::move(cells));
    t.row_line.push_back(lineno);
  }
  if (t.header.empty()) throw InputError(path, 0, "empty file: no header row");
  return t;
}

CsvTable read_csv(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open file");
  std::ostringstream ss;
  ss << f.rdbuf();
  return parse_csv(ss.str(), path);
}

void write_file_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw InputError(path, 0, "cannot write file");
    f << text;
    f.flush();
    if (!f) throw InputError(path, 0, "write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw InputError(path, 0, "cannot rename temporary file into place");
  }
}

std::string format_exact(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

}  // namespace polyelastic
