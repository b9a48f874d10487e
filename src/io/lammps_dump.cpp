#include "polyelastic/io/lammps_dump.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "polyelastic/common/error.hpp"

namespace polyelastic::io {

namespace {

std::vector<std::string> split(const std::string& s) {
  std::istringstream in(s);
  std::vector<std::string> t;
  std::string w;
  while (in >> w) t.push_back(w);
  return t;
}

class Reader {
 public:
  Reader(std::istream& in, std::string name) : in_(in), name_(std::move(name)) {}
  bool next(std::string& line) {
    if (!std::getline(in_, line)) return false;
    ++line_;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    return true;
  }
  void require(std::string& line, const char* what) {
    if (!next(line)) fail(std::string("unexpected end of file, expected ") + what);
  }
  [[noreturn]] void fail(const std::string& msg) const { throw InputError(name_, line_, msg); }
  double number(const std::string& tok, const char* what) const {
    char* end = nullptr;
    const double v = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0' || !std::isfinite(v))  // underflow is fine (parse_number)
      fail(std::string("invalid ") + what + " '" + tok + "'");
    return v;
  }
  long long integer(const std::string& tok, const char* what) const {
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(tok.c_str(), &end, 10);
    if (end == tok.c_str() || *end != '\0' || errno == ERANGE)
      fail(std::string("invalid ") + what + " '" + tok + "'");
    return v;
  }
  std::size_t line() const { return line_; }

 private:
  std::istream& in_;
  std::string name_;
  std::size_t line_ = 0;
};

bool starts_with(const std::string& s, const char* p) { return s.rfind(p, 0) == 0; }

}  // namespace

SpherePacking parse_lammps_dump(std::istream& in, const std::string& name) {
  Reader r(in, name);
  SpherePacking last;
  bool have = false;
  SpherePacking cur;
  bool have_ts = false, have_n = false, have_box = false;
  long long natoms = -1;
  std::string line;
  bool pending = false;  // `line` holds an unprocessed ITEM line
  while (pending || r.next(line)) {
    pending = false;
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    if (!starts_with(line, "ITEM:")) r.fail("expected an 'ITEM:' line, got '" + line + "'");
    const std::string item = line.substr(5);
    const auto tok = split(item);
    if (tok.empty()) r.fail("empty ITEM line");
    if (tok[0] == "TIMESTEP") {
      cur = SpherePacking();
      cur.source = name;
      have_ts = true;
      have_n = have_box = false;
      r.require(line, "a timestep");
      const auto t = split(line);
      if (t.size() != 1) r.fail("expected one integer timestep");
      cur.timestep = r.integer(t[0], "timestep");
    } else if (tok[0] == "NUMBER" && tok.size() >= 3 && tok[1] == "OF" && tok[2] == "ATOMS") {
      r.require(line, "the number of atoms");
      const auto t = split(line);
      if (t.size() != 1) r.fail("expected one integer number of atoms");
      natoms = r.integer(t[0], "number of atoms");
      if (natoms < 0) r.fail("negative number of atoms");
      have_n = true;
    } else if (tok[0] == "BOX" && tok.size() >= 2 && tok[1] == "BOUNDS") {
      std::vector<std::string> flags(tok.begin() + 2, tok.end());
      bool tri = false;
      if (flags.size() == 6 && flags[0] == "xy" && flags[1] == "xz" && flags[2] == "yz") {
        tri = true;
        flags.erase(flags.begin(), flags.begin() + 3);
      }
      if (flags.size() != 3)
        r.fail("expected 'BOX BOUNDS pp pp pp' or 'BOX BOUNDS xy xz yz pp pp pp'");
      for (const auto& f : flags)
        if (f != "pp")
          r.fail("boundary '" + f + "' is not periodic: the moduli need a tri-periodic cell (pp pp pp)");
      std::array<double, 3> lo{}, hi{}, tilt{};
      for (int k = 0; k < 3; ++k) {
        r.require(line, "box bounds");
        const auto t = split(line);
        if (t.size() != (tri ? 3u : 2u))
          r.fail(tri ? "expected 'lo hi tilt'" : "expected 'lo hi'");
        lo[k] = r.number(t[0], "box bound");
        hi[k] = r.number(t[1], "box bound");
        if (tri) tilt[k] = r.number(t[2], "tilt factor");
      }
      if (tri) {
        // LAMMPS writes the bounding box of the triclinic cell.
        const double xy = tilt[0], xz = tilt[1], yz = tilt[2];
        lo[0] -= std::min({0.0, xy, xz, xy + xz});
        hi[0] -= std::max({0.0, xy, xz, xy + xz});
        lo[1] -= std::min(0.0, yz);
        hi[1] -= std::max(0.0, yz);
      }
      Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
      h(0, 0) = hi[0] - lo[0];
      h(1, 1) = hi[1] - lo[1];
      h(2, 2) = hi[2] - lo[2];
      h(0, 1) = tilt[0];
      h(0, 2) = tilt[1];
      h(1, 2) = tilt[2];
      if (!(h(0, 0) > 0 && h(1, 1) > 0 && h(2, 2) > 0)) r.fail("box bounds: hi must exceed lo");
      cur.cell = PeriodicCell(h);
      cur.origin = Eigen::Vector3d(lo[0], lo[1], lo[2]);
      cur.triclinic = tri;
      have_box = true;
    } else if (tok[0] == "ATOMS") {
      if (!have_ts || !have_n || !have_box)
        r.fail("ITEM: ATOMS before TIMESTEP, NUMBER OF ATOMS and BOX BOUNDS");
      const std::vector<std::string> cols(tok.begin() + 1, tok.end());
      std::map<std::string, int> at;
      for (std::size_t k = 0; k < cols.size(); ++k) at.emplace(cols[k], static_cast<int>(k));
      auto col = [&](std::initializer_list<const char*> names) {
        for (const char* n : names) {
          auto it = at.find(n);
          if (it != at.end()) return std::make_pair(it->second, std::string(n));
        }
        return std::make_pair(-1, std::string());
      };
      const auto id = col({"id"}), type = col({"type"});
      const auto x = col({"x", "xu", "xs", "xsu"}), y = col({"y", "yu", "ys", "ysu"}),
                 z = col({"z", "zu", "zs", "zsu"});
      const auto rad = col({"radius"}), dia = col({"diameter"});
      if (id.first < 0) r.fail("ITEM: ATOMS has no 'id' column");
      if (x.first < 0 || y.first < 0 || z.first < 0)
        r.fail("ITEM: ATOMS needs x y z (or xu yu zu, or xs ys zs) columns");
      const bool scaled = x.second[1] == 's';
      if ((y.second[1] == 's') != scaled || (z.second[1] == 's') != scaled)
        r.fail("ITEM: ATOMS mixes scaled and unscaled coordinates");
      if (rad.first < 0 && dia.first < 0)
        r.fail("ITEM: ATOMS needs a 'radius' or 'diameter' column (sphere packings only)");
      const std::size_t ncol = cols.size();
      std::set<long long> seen;
      cur.ids.reserve(natoms);
      for (long long a = 0; a < natoms; ++a) {
        r.require(line, "an atom line");
        if (starts_with(line, "ITEM:"))
          r.fail("only " + std::to_string(a) + " atom lines, NUMBER OF ATOMS says " +
                 std::to_string(natoms));
        const auto t = split(line);
        if (t.size() != ncol)
          r.fail("expected " + std::to_string(ncol) + " columns, got " + std::to_string(t.size()));
        const long long idv = r.integer(t[id.first], "atom id");
        if (!seen.insert(idv).second) r.fail("duplicate atom id " + std::to_string(idv));
        const int typev = type.first >= 0 ? static_cast<int>(r.integer(t[type.first], "atom type")) : 1;
        Eigen::Vector3d v(r.number(t[x.first], "coordinate"), r.number(t[y.first], "coordinate"),
                          r.number(t[z.first], "coordinate"));
        v = scaled ? cur.cell.to_cartesian(v) : Eigen::Vector3d(v - cur.origin);
        const double rv = rad.first >= 0 ? r.number(t[rad.first], "radius")
                                         : 0.5 * r.number(t[dia.first], "diameter");
        if (!(rv > 0)) r.fail("radius must be positive");
        cur.ids.push_back(idv);
        cur.types.push_back(typev);
        cur.positions.push_back(cur.cell.wrap(v));
        cur.radii.push_back(rv);
      }
      last = std::move(cur);
      cur = SpherePacking();
      have = true;
      have_ts = have_n = have_box = false;
    } else {
      // Unknown section (UNITS, TIME, ...): skip to the next ITEM line.
      while (r.next(line))
        if (starts_with(line, "ITEM:")) {
          pending = true;
          break;
        }
    }
  }
  if (!have) throw InputError(name, r.line(), "no complete snapshot (ITEM: ATOMS) in the dump");
  return last;
}

SpherePacking read_lammps_dump(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open file");
  return parse_lammps_dump(in, path);
}

void SphereNetworkOptions::validate() const {
  if (!(kn > 0) || !std::isfinite(kn)) throw ConfigError("kn must be positive");
  if (!(alpha_t >= 0) || !std::isfinite(alpha_t)) throw ConfigError("alpha_t must be >= 0");
  if (grid_threshold < 0) throw ConfigError("grid_threshold must be >= 0");
}

ContactNetwork sphere_network(const PeriodicCell& cell, const std::vector<Eigen::Vector3d>& x,
                              const std::vector<double>& radii, const SphereNetworkOptions& opt) {
  opt.validate();
  if (x.size() != radii.size()) throw ConfigError("sphere_network: positions and radii differ in length");
  const int n = static_cast<int>(x.size());
  ContactNetwork net;
  net.cell = cell;
  net.frictional = opt.frictional;
  net.rotations = opt.alpha_t > 0;
  double rmax = 0, dsum = 0;
  for (int i = 0; i < n; ++i) {
    if (!(radii[i] > 0)) throw ConfigError("sphere_network: radius must be positive");
    rmax = std::max(rmax, radii[i]);
    dsum += 2 * radii[i];
    net.positions.push_back(cell.wrap(x[i]));
    net.volumes.push_back(4.0 / 3.0 * M_PI * radii[i] * radii[i] * radii[i]);
  }
  net.mean_diameter = n ? dsum / n : 1.0;
  const double cutoff = 2 * rmax;
  if (n && cutoff >= 0.5 * cell.min_width())
    throw ConfigError("sphere_network: the cell is too small for minimum-image contacts (2 r_max = " +
                      std::to_string(cutoff) + " >= half the smallest width " +
                      std::to_string(0.5 * cell.min_width()) + ")");

  auto consider = [&](int i, int j) {
    const Eigen::Vector3d l = cell.minimum_image(net.positions[j] - net.positions[i]);
    const double d = l.norm(), overlap = radii[i] + radii[j] - d;
    if (!(overlap > 0) || d == 0) return;
    ContactPoint c;
    c.i = i;
    c.j = j;
    c.branch = l;
    c.normal = l / d;
    c.ri = (radii[i] - 0.5 * overlap) * c.normal;
    c.rj = c.ri - l;
    c.overlap = overlap;
    c.kn = opt.kn;
    c.kt = opt.alpha_t * opt.kn;
    c.force = opt.kn * overlap * c.normal;
    net.points.push_back(c);
  };

  std::array<int, 3> nb{};
  for (int k = 0; k < 3; ++k) nb[k] = static_cast<int>(std::floor(cell.width(k) / cutoff));
  const bool grid = n > opt.grid_threshold && nb[0] >= 3 && nb[1] >= 3 && nb[2] >= 3;
  if (!grid) {
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) consider(i, j);
  } else {
    // Bins in fractional coordinates: each is at least `cutoff` wide across
    // every face, so partners lie in the 27 surrounding bins.
    auto bin_of = [&](int i) {
      const Eigen::Vector3d s = cell.to_fractional(net.positions[i]);
      std::array<int, 3> b{};
      for (int k = 0; k < 3; ++k)
        b[k] = std::min(nb[k] - 1, std::max(0, static_cast<int>(std::floor(s[k] * nb[k]))));
      return b;
    };
    auto flat = [&](int a, int b, int c) {
      a = (a % nb[0] + nb[0]) % nb[0];
      b = (b % nb[1] + nb[1]) % nb[1];
      c = (c % nb[2] + nb[2]) % nb[2];
      return (a * nb[1] + b) * nb[2] + c;
    };
    std::vector<std::vector<int>> bins(static_cast<std::size_t>(nb[0]) * nb[1] * nb[2]);
    std::vector<std::array<int, 3>> where(n);
    for (int i = 0; i < n; ++i) {
      where[i] = bin_of(i);
      bins[flat(where[i][0], where[i][1], where[i][2])].push_back(i);
    }
    for (int i = 0; i < n; ++i)
      for (int da = -1; da <= 1; ++da)
        for (int db = -1; db <= 1; ++db)
          for (int dc = -1; dc <= 1; ++dc)
            for (int j : bins[flat(where[i][0] + da, where[i][1] + db, where[i][2] + dc)])
              if (j > i) consider(i, j);
  }
  // Deterministic order independent of the search method.
  std::sort(net.points.begin(), net.points.end(), [](const ContactPoint& a, const ContactPoint& b) {
    return a.i != b.i ? a.i < b.i : a.j < b.j;
  });
  return net;
}

}  // namespace polyelastic::io
