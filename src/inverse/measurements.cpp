#include "polyelastic/inverse/measurements.hpp"

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"

namespace polyelastic {

const std::vector<std::string>& measurement_columns() {
  static const std::vector<std::string> cols = [] {
    std::vector<std::string> c{"id"};
    for (const char* m : kModulusNames) c.emplace_back(m);
    for (const char* m : kModulusNames) c.push_back(std::string("sigma_") + m);
    c.emplace_back("phi");
    c.emplace_back("sigma_phi");
    c.emplace_back("mu");  // interparticle friction, for a friction-slope calibration (Eq. 29')
    // Laboratory columns (issue 8): docs/lab-data.md.
    for (const char* k : {"specimen", "p", "sigma_p", "rho", "sigma_rho", "void_ratio", "sigma_void_ratio"})
      c.emplace_back(k);
    for (const char* v : kVelocityNames) c.emplace_back(v);
    for (const char* v : kVelocityNames) c.push_back(std::string("sigma_") + v);
    return c;
  }();
  return cols;
}

std::vector<Measurement> parse_measurements(const std::string& text, const std::string& path) {
  const CsvTable t = parse_csv(text, path);  // empty file, ragged rows, duplicate columns
  const std::size_t hline = t.header_line;
  const auto& known = measurement_columns();
  for (const auto& h : t.header) {
    bool ok = false;
    for (const auto& k : known) ok = ok || (h == k);
    if (!ok) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : " ") + k;
      throw InputError(path, hline, "unknown column '" + h + "' (expected: " + list + ")");
    }
  }
  if (!t.has_column("id")) throw InputError(path, hline, "missing column 'id'");
  bool any_modulus = false;
  for (const char* m : kModulusNames) {
    const std::string sname = std::string("sigma_") + m;
    if (t.has_column(m)) any_modulus = true;
    if (t.has_column(sname) && !t.has_column(m))
      throw InputError(path, hline, "column '" + sname + "' without column '" + m + "'");
  }
  for (const char* v : kVelocityNames) {
    const std::string sname = std::string("sigma_") + v;
    if (t.has_column(v)) {
      any_modulus = true;
      if (!t.has_column("rho"))
        throw InputError(path, hline, std::string("column '") + v +
                                          "' without column 'rho': wave speeds need the bulk density (kg/m^3)");
    }
    if (t.has_column(sname) && !t.has_column(v))
      throw InputError(path, hline, "column '" + sname + "' without column '" + v + "'");
  }
  if (!any_modulus)
    throw InputError(path, hline,
                     "no modulus column (expected any of C11 C22 C12 C23 C44 C55 K, or a wave speed "
                     "vp_z vp_x vs_zx vs_xy with rho)");
  for (const char* q : {"phi", "p", "rho", "void_ratio"}) {
    const std::string sname = std::string("sigma_") + q;
    if (t.has_column(sname) && !t.has_column(q))
      throw InputError(path, hline, "column '" + sname + "' without column '" + q + "'");
  }
  if (t.has_column("phi") && t.has_column("void_ratio"))
    throw InputError(path, hline, "both columns 'phi' and 'void_ratio': give one (Phi = 1/(1 + e))");
  if (t.rows.empty()) throw InputError(path, hline, "no measurements: the file has a header but no data rows");

  std::vector<Measurement> out;
  out.reserve(t.rows.size());
  std::map<std::string, std::size_t> seen;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    Measurement m;
    m.line = t.row_line[r];
    m.id = t.cell(r, "id");
    if (m.id.empty()) throw InputError(path, m.line, "empty id");
    const auto [it, fresh] = seen.emplace(m.id, m.line);
    if (!fresh)
      throw InputError(path, m.line, "id '" + m.id + "' already used on line " + std::to_string(it->second));
    for (std::size_t i = 0; i < kNumModuli; ++i) {
      const std::string name = kModulusNames[i];
      if (const auto v = t.optional_number(r, name)) m.value[i] = *v;
      if (const auto s = t.optional_number(r, "sigma_" + name)) m.sigma[i] = *s;
    }
    if (const auto v = t.optional_number(r, "phi")) m.phi = *v;
    if (const auto v = t.optional_number(r, "sigma_phi")) m.sigma_phi = *v;
    if (const auto v = t.optional_number(r, "mu")) m.friction = *v;
    m.specimen = t.cell(r, "specimen");
    auto opt = [&](const char* col, double& dst) {
      if (const auto v = t.optional_number(r, col)) dst = *v;
    };
    opt("p", m.pressure);
    opt("sigma_p", m.sigma_pressure);
    opt("rho", m.rho);
    opt("sigma_rho", m.sigma_rho);
    opt("void_ratio", m.void_ratio);
    opt("sigma_void_ratio", m.sigma_void_ratio);
    for (std::size_t j = 0; j < kVelocityNames.size(); ++j) {
      opt(kVelocityNames[j], m.velocity[j]);
      opt((std::string("sigma_") + kVelocityNames[j]).c_str(), m.sigma_velocity[j]);
    }
    validate_measurement(m, path);
    out.push_back(std::move(m));
  }
  return out;
}

std::vector<Measurement> read_measurements(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open measurements file");
  std::ostringstream ss;
  ss << f.rdbuf();
  return parse_measurements(ss.str(), path);
}

}  // namespace polyelastic
