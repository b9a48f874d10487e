#include "polyelastic/dem/snapshot.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <vector>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"

namespace polyelastic::dem {

namespace {

void put(std::string& s, double v) {
  char b[32];
  std::snprintf(b, sizeof b, " %.17g", v);
  s += b;
}

}  // namespace

std::string format_snapshot(const Snapshot& snap) {
  const Scene& sc = snap.scene;
  const SphereParticles& p = sc.particles;
  const bool poly = sc.polyhedral();
  if (poly && (sc.shape.find_first_of(" \t\n") != std::string::npos))
    throw ConfigError("snapshot: the shape name or path '" + sc.shape + "' contains white space");
  if (poly && (static_cast<int>(p.q.size()) != 4 * p.size() || static_cast<int>(p.angmom.size()) != 3 * p.size()))
    throw ConfigError("snapshot: polyhedral scene without orientations / angular momenta");
  // Sphere scenes keep version 1 byte for byte; polyhedral scenes are version 2.
  std::string s = "polyelastic-snapshot " + std::to_string(poly ? kSnapshotVersionPolyhedra : kSnapshotVersion) + "\n";
  for (const auto& [k, v] : snap.metadata) s += "# " + k + ": " + v + "\n";
  if (poly) {
    s += "shape polyhedron " + sc.shape;
    put(s, sc.rounding);
    // The default (per-point normals) keeps the line of the files written before the choice existed.
    if (sc.contact_normal != ContactNormal::PerPoint) s += std::string(" ") + contact_normal_name(sc.contact_normal);
    // Likewise no merging (0) writes nothing.
    if (sc.merge_length != 0) {
      s += " merge";
      put(s, sc.merge_length);
    }
    s += "\n";
  } else {
    s += "shape sphere\n";
  }
  s += "time";
  put(s, sc.time);
  s += "\nsteps " + std::to_string(sc.steps) + "\ncell";
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) put(s, sc.cell.h()(r, c));
  s += "\nvelocity_gradient";
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) put(s, sc.velocity_gradient(r, c));
  s += "\nparticles " + std::to_string(p.size()) + "\n";
  for (int i = 0; i < p.size(); ++i) {
    s += std::to_string(i);
    put(s, p.radius[i]);
    for (int k = 0; k < 3; ++k) put(s, p.x[3 * i + k]);
    for (int k = 0; k < 3; ++k) put(s, p.v[3 * i + k]);
    for (int k = 0; k < 3; ++k) put(s, p.w[3 * i + k]);
    for (int k = 0; k < 3; ++k) put(s, sc.force.empty() ? 0.0 : sc.force[3 * i + k]);
    for (int k = 0; k < 3; ++k) put(s, sc.torque.empty() ? 0.0 : sc.torque[3 * i + k]);
    if (poly) {
      for (int k = 0; k < 4; ++k) put(s, p.q[4 * i + k]);
      for (int k = 0; k < 3; ++k) put(s, p.angmom[3 * i + k]);
    }
    s += "\n";
  }
  s += "contacts " + std::to_string(sc.contacts.size()) + "\n";
  for (const ContactRecord& c : sc.contacts) {
    s += std::to_string(c.i) + " " + std::to_string(c.j) + " " + std::to_string(c.feature);
    for (int k = 0; k < 3; ++k) put(s, c.history[k]);
    for (int k = 0; k < 3; ++k) put(s, c.force[k]);
    s += "\n";
  }
  s += "end\n";
  return s;
}

void write_snapshot(const std::string& path, const Snapshot& snap) {
  write_file_atomic(path, format_snapshot(snap));
}

namespace {

struct Reader {
  std::istringstream in;
  std::string path;
  std::size_t line = 0;
  std::vector<std::string> tok;

  [[noreturn]] void fail(const std::string& msg) const { throw InputError(path, line, msg); }

  // Next non-comment line split into tokens; '#' lines go to meta.
  void next(std::map<std::string, std::string>* meta, const char* expect) {
    std::string s;
    while (std::getline(in, s)) {
      ++line;
      if (!s.empty() && s.back() == '\r') s.pop_back();
      if (s.empty()) continue;
      if (s[0] == '#') {
        if (meta) {
          const auto c = s.find(':');
          if (c != std::string::npos) {
            auto trim = [](std::string t) {
              const auto a = t.find_first_not_of(" \t"), b = t.find_last_not_of(" \t");
              return a == std::string::npos ? std::string() : t.substr(a, b - a + 1);
            };
            (*meta)[trim(s.substr(1, c - 1))] = trim(s.substr(c + 1));
          }
        }
        continue;
      }
      tok.clear();
      std::istringstream ls(s);
      for (std::string t; ls >> t;) tok.push_back(t);
      return;
    }
    ++line;
    fail(std::string("unexpected end of file, expected ") + expect);
  }
  void keyword(const char* key, std::size_t n_values) {
    if (tok.empty() || tok[0] != key) fail(std::string("expected '") + key + "'");
    if (tok.size() != n_values + 1)
      fail(std::string("'") + key + "' needs " + std::to_string(n_values) + " value(s)");
  }
  double num(std::size_t k, const char* what) const { return parse_number(tok.at(k), path, line, what); }
  long long integer(std::size_t k, const char* what) const {
    const std::string& t = tok.at(k);
    char* end = nullptr;
    const long long v = std::strtoll(t.c_str(), &end, 10);
    if (t.empty() || *end != '\0') fail(std::string(what) + " is not an integer: '" + t + "'");
    return v;
  }
};

}  // namespace

Snapshot parse_snapshot(const std::string& text, const std::string& path) {
  Reader r{std::istringstream(text), path, 0, {}};
  Snapshot snap;
  Scene& sc = snap.scene;
  r.next(nullptr, "the header line");
  if (r.tok.size() != 2 || r.tok[0] != "polyelastic-snapshot")
    r.fail("not a polyelastic snapshot (first line must be 'polyelastic-snapshot <version>')");
  const long long version = r.integer(1, "version");
  if (version != kSnapshotVersion && version != kSnapshotVersionPolyhedra)
    r.fail("unsupported snapshot version " + r.tok[1] + " (this build reads versions " +
           std::to_string(kSnapshotVersion) + " and " + std::to_string(kSnapshotVersionPolyhedra) + ")");
  r.next(&snap.metadata, "'shape'");
  bool poly = false;
  if (!r.tok.empty() && r.tok[0] == "shape" && r.tok.size() >= 2 && r.tok[1] == "polyhedron") {
    if (version < kSnapshotVersionPolyhedra) r.fail("polyhedral shapes need snapshot version 2");
    if (r.tok.size() < 4 || r.tok.size() > 7)
      r.fail("'shape polyhedron' needs a name, a rounding radius, and optionally the contact normal "
             "(point|pair) and 'merge LENGTH'");
    poly = true;
    sc.shape = r.tok[2];
    sc.rounding = r.num(3, "rounding radius");
    if (!(sc.rounding > 0)) r.fail("rounding radius must be positive");
    std::size_t t = 4;
    if (t < r.tok.size() && r.tok[t] != "merge") {
      try {
        sc.contact_normal = parse_contact_normal(r.tok[t]);
      } catch (const ConfigError& e) {
        r.fail(e.what());
      }
      ++t;
    }
    if (t < r.tok.size()) {
      if (r.tok[t] != "merge" || t + 2 != r.tok.size())
        r.fail("after the rounding radius: the contact normal (point|pair), then 'merge LENGTH'; got '" +
               r.tok[t] + "'");
      sc.merge_length = r.num(t + 1, "merge length");
      if (!(sc.merge_length >= 0)) r.fail("merge length must be >= 0");
    }
  } else {
    r.keyword("shape", 1);
    if (r.tok[1] != "sphere")
      r.fail("unsupported shape '" + r.tok[1] + "' (expected 'sphere' or 'polyhedron NAME ROUNDING')");
    sc.shape = "sphere";
  }
  r.next(&snap.metadata, "'time'");
  r.keyword("time", 1);
  sc.time = r.num(1, "time");
  r.next(&snap.metadata, "'steps'");
  r.keyword("steps", 1);
  sc.steps = r.integer(1, "steps");
  r.next(&snap.metadata, "'cell'");
  r.keyword("cell", 9);
  Eigen::Matrix3d h, L;
  for (int k = 0; k < 9; ++k) h(k / 3, k % 3) = r.num(1 + k, "cell matrix entry");
  try {
    sc.cell = PeriodicCell(h);
  } catch (const ConfigError& e) {
    r.fail(std::string("invalid cell: ") + e.what());
  }
  r.next(&snap.metadata, "'velocity_gradient'");
  r.keyword("velocity_gradient", 9);
  for (int k = 0; k < 9; ++k) L(k / 3, k % 3) = r.num(1 + k, "velocity gradient entry");
  sc.velocity_gradient = L;
  r.next(&snap.metadata, "'particles'");
  r.keyword("particles", 1);
  const long long n = r.integer(1, "particle count");
  if (n < 1 || n > 100000000) r.fail("particle count out of range");
  SphereParticles& p = sc.particles;
  p.resize(static_cast<int>(n));
  if (poly) {
    p.q.assign(4 * n, 0.0);
    p.angmom.assign(3 * n, 0.0);
  }
  sc.force.assign(3 * n, 0.0);
  sc.torque.assign(3 * n, 0.0);
  for (long long i = 0; i < n; ++i) {
    r.next(nullptr, "a particle line");
    if (!poly && r.tok.size() != 17)
      r.fail("a particle line has 17 fields: id radius x y z vx vy vz wx wy wz fx fy fz tx ty tz");
    if (poly && r.tok.size() != 24)
      r.fail("a polyhedron line has 24 fields: id radius x y z vx vy vz wx wy wz fx fy fz tx ty tz "
             "qw qx qy qz Lx Ly Lz");
    if (r.integer(0, "particle id") != i) r.fail("particle ids must be 0, 1, 2, ... in order");
    p.radius[i] = r.num(1, "radius");
    if (!(p.radius[i] > 0)) r.fail("radius must be positive");
    for (int k = 0; k < 3; ++k) {
      p.x[3 * i + k] = r.num(2 + k, "position");
      p.v[3 * i + k] = r.num(5 + k, "velocity");
      p.w[3 * i + k] = r.num(8 + k, "angular velocity");
      sc.force[3 * i + k] = r.num(11 + k, "force");
      sc.torque[3 * i + k] = r.num(14 + k, "torque");
    }
    if (poly) {
      double qn = 0;
      for (int k = 0; k < 4; ++k) {
        p.q[4 * i + k] = r.num(17 + k, "orientation quaternion");
        qn += p.q[4 * i + k] * p.q[4 * i + k];
      }
      if (std::abs(std::sqrt(qn) - 1) > 1e-6) r.fail("orientation quaternion is not of unit norm");
      for (int k = 0; k < 3; ++k) p.angmom[3 * i + k] = r.num(21 + k, "angular momentum");
    }
  }
  r.next(nullptr, "'contacts'");
  r.keyword("contacts", 1);
  const long long m = r.integer(1, "contact count");
  if (m < 0) r.fail("contact count must be >= 0");
  sc.contacts.resize(static_cast<std::size_t>(m));
  for (long long c = 0; c < m; ++c) {
    r.next(nullptr, "a contact line");
    if (r.tok.size() != 9) r.fail("a contact line has 9 fields: i j feature hx hy hz fx fy fz");
    ContactRecord& rec = sc.contacts[c];
    rec.i = static_cast<int>(r.integer(0, "i"));
    rec.j = static_cast<int>(r.integer(1, "j"));
    if (rec.i < 0 || rec.j < 0 || rec.i >= n || rec.j >= n || rec.i == rec.j)
      r.fail("contact particle indices out of range");
    {
      const std::string& t = r.tok[2];
      char* end = nullptr;
      errno = 0;
      const unsigned long long f = std::strtoull(t.c_str(), &end, 10);
      if (t.empty() || t[0] == '-' || *end != '\0' || errno == ERANGE)
        r.fail("feature must be an unsigned 64-bit integer: '" + t + "'");
      rec.feature = static_cast<std::uint64_t>(f);
    }
    for (int k = 0; k < 3; ++k) {
      rec.history[k] = r.num(3 + k, "tangential history");
      rec.force[k] = r.num(6 + k, "contact force");
    }
  }
  r.next(nullptr, "'end'");
  r.keyword("end", 0);
  // Fix the masses from the radii (density in metadata, default 1) so that a
  // scene read for analysis is complete; the engine recomputes them anyway.
  double rho = 1.0;
  if (auto it = snap.metadata.find("density"); it != snap.metadata.end())
    rho = parse_number(it->second, path, 0, "density");
  if (!poly)
    for (int i = 0; i < p.size(); ++i) p.mass[i] = rho * 4.0 / 3.0 * M_PI * std::pow(p.radius[i], 3);
  return snap;
}

double metadata_number(const std::map<std::string, std::string>& metadata, const std::string& key, double fallback,
                       const std::string& path) {
  const auto it = metadata.find(key);
  if (it == metadata.end()) return fallback;
  const std::string& t = it->second;
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (t.empty() || end == t.c_str() || *end != '\0' || !std::isfinite(v))  // underflow is fine (parse_number)
    throw InputError(path, 0, "metadata '" + key + "' is not a finite number: '" + t + "'");
  return v;
}

Snapshot read_snapshot(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, 0, "cannot open snapshot file");
  std::ostringstream ss;
  ss << f.rdbuf();
  return parse_snapshot(ss.str(), path);
}

}  // namespace polyelastic::dem
