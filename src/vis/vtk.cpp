#include "polyelastic/vis/vtk.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <utility>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"

namespace polyelastic::vis {

namespace {

bool finite(const Eigen::Vector3d& v) { return v.allFinite(); }

// Builds one XML document; numbers go out with a fixed number of significant
// digits, integers exactly.
class Xml {
 public:
  explicit Xml(int precision) : precision_(precision) {}

  void raw(const std::string& s) { out_ += s; }

  void begin_array(const char* type, const std::string& name, int components) {
    out_ += "        <DataArray type=\"";
    out_ += type;
    out_ += "\"";
    if (!name.empty()) out_ += " Name=\"" + name + "\"";
    if (components > 1) out_ += " NumberOfComponents=\"" + std::to_string(components) + "\"";
    out_ += " format=\"ascii\">\n";
    column_ = 0;
  }
  void end_array() {
    if (column_ > 0) out_ += "\n";
    out_ += "        </DataArray>\n";
  }
  void value(double v) {
    char b[40];
    std::snprintf(b, sizeof b, "%.*g", precision_, v);
    put(b);
  }
  void value(long long v) { put(std::to_string(v)); }
  void vec(const Eigen::Vector3d& v) {
    value(v[0]);
    value(v[1]);
    value(v[2]);
  }

  std::string take() { return std::move(out_); }

 private:
  void put(const std::string& s) {
    out_ += column_ == 0 ? "          " : " ";
    out_ += s;
    if (++column_ == 9) {
      out_ += "\n";
      column_ = 0;
    }
  }
  int precision_;
  int column_ = 0;
  std::string out_;
};

void header(Xml& x, double time, bool with_time) {
  x.raw("<?xml version=\"1.0\"?>\n");
  x.raw("<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n");
  x.raw("  <PolyData>\n");
  if (with_time) {
    x.raw("    <FieldData>\n");
    x.raw("        <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">\n");
    char b[40];
    std::snprintf(b, sizeof b, "          %.17g\n", time);
    x.raw(b);
    x.raw("        </DataArray>\n");
    x.raw("    </FieldData>\n");
  }
}

void piece(Xml& x, long long points, long long verts, long long lines, long long polys) {
  x.raw("    <Piece NumberOfPoints=\"" + std::to_string(points) + "\" NumberOfVerts=\"" +
        std::to_string(verts) + "\" NumberOfLines=\"" + std::to_string(lines) +
        "\" NumberOfStrips=\"0\" NumberOfPolys=\"" + std::to_string(polys) + "\">\n");
}

void footer(Xml& x) { x.raw("    </Piece>\n  </PolyData>\n</VTKFile>\n"); }

// <Verts>/<Lines>/<Polys> block from cell sizes (connectivity is 0 .. sum - 1
// unless given).
void cells(Xml& x, const char* tag, const std::vector<long long>& connectivity,
           const std::vector<long long>& offsets) {
  x.raw(std::string("      <") + tag + ">\n");
  x.begin_array("Int64", "connectivity", 1);
  for (long long c : connectivity) x.value(c);
  x.end_array();
  x.begin_array("Int64", "offsets", 1);
  for (long long o : offsets) x.value(o);
  x.end_array();
  x.raw(std::string("      </") + tag + ">\n");
}

Eigen::Vector3d shown(const PeriodicCell& cell, const Eigen::Vector3d& x, const Eigen::Vector3d& origin,
                      bool wrap) {
  return origin + (wrap ? cell.wrap(x) : x);
}

}  // namespace

void ParticleFrame::validate() const {
  const std::size_t n = positions.size();
  auto need = [&](std::size_t size, const char* what) {
    if (size != 0 && size != n)
      throw ConfigError(std::string("VTK frame: ") + what + " has " + std::to_string(size) +
                        " entries for " + std::to_string(n) + " particles");
  };
  need(ids.size(), "ids");
  need(velocities.size(), "velocities");
  need(angular_velocities.size(), "angular_velocities");
  if (radii.empty() == shapes.empty())
    throw ConfigError("VTK frame: give either sphere radii or polyhedral shapes");
  for (std::size_t i = 0; i < n; ++i)
    if (!finite(positions[i])) throw ConfigError("VTK frame: position " + std::to_string(i) + " is not finite");
  if (!radii.empty()) {
    if (radii.size() != n)
      throw ConfigError("VTK frame: " + std::to_string(radii.size()) + " radii for " + std::to_string(n) +
                        " particles");
    for (std::size_t i = 0; i < n; ++i)
      if (!(radii[i] > 0) || !std::isfinite(radii[i]))
        throw ConfigError("VTK frame: radius " + std::to_string(i) + " is not positive");
  } else {
    need(shape_index.size(), "shape_index");
    need(scales.size(), "scales");
    if (orientations.size() != n)
      throw ConfigError("VTK frame: polyhedra need one orientation per particle (" +
                        std::to_string(orientations.size()) + " for " + std::to_string(n) + ")");
    for (std::size_t i = 0; i < shape_index.size(); ++i)
      if (shape_index[i] < 0 || shape_index[i] >= static_cast<int>(shapes.size()))
        throw ConfigError("VTK frame: shape_index " + std::to_string(i) + " out of range");
    for (std::size_t i = 0; i < scales.size(); ++i)
      if (!(scales[i] > 0) || !std::isfinite(scales[i]))
        throw ConfigError("VTK frame: scale " + std::to_string(i) + " is not positive");
    for (std::size_t i = 0; i < n; ++i)
      if (!orientations[i].coeffs().allFinite() || std::abs(orientations[i].norm() - 1) > 1e-6)
        throw ConfigError("VTK frame: orientation " + std::to_string(i) + " is not a unit quaternion");
  }
}

void VtkOptions::validate() const {
  if (precision < 3 || precision > 17) throw ConfigError("VTK precision must be in [3, 17] digits");
}

std::string particles_vtp(const ParticleFrame& f, const VtkOptions& opt, const Microstructure* micro) {
  f.validate();
  opt.validate();
  const int n = f.size();
  if (micro && micro->n_particles != n)
    throw ConfigError("VTK particles: microstructure of " + std::to_string(micro->n_particles) +
                      " particles for a frame of " + std::to_string(n));
  std::vector<int> degree;
  if (micro) {
    degree.assign(n, 0);
    for (const ContactPair& p : micro->pairs) {
      ++degree[p.i];
      ++degree[p.j];
    }
  }
  auto id = [&](int i) { return f.ids.empty() ? static_cast<long long>(i) : f.ids[i]; };
  std::vector<Eigen::Vector3d> centre(n);
  for (int i = 0; i < n; ++i) centre[i] = shown(f.cell, f.positions[i], f.origin, opt.wrap);

  Xml x(opt.precision);
  header(x, f.time, true);
  if (!f.polyhedral()) {
    // Spheres: one vertex cell per particle; everything is point data.
    piece(x, n, n, 0, 0);
    x.raw("      <PointData Scalars=\"diameter\"" + std::string(f.velocities.empty() ? "" : " Vectors=\"velocity\"") +
          ">\n");
    x.begin_array("Int64", "id", 1);
    for (int i = 0; i < n; ++i) x.value(id(i));
    x.end_array();
    x.begin_array("Float64", "radius", 1);
    for (int i = 0; i < n; ++i) x.value(f.radii[i]);
    x.end_array();
    x.begin_array("Float64", "diameter", 1);
    for (int i = 0; i < n; ++i) x.value(2 * f.radii[i]);
    x.end_array();
    if (!f.velocities.empty()) {
      x.begin_array("Float64", "velocity", 3);
      for (int i = 0; i < n; ++i) x.vec(f.velocities[i]);
      x.end_array();
    }
    if (!f.angular_velocities.empty()) {
      x.begin_array("Float64", "angular_velocity", 3);
      for (int i = 0; i < n; ++i) x.vec(f.angular_velocities[i]);
      x.end_array();
    }
    if (micro) {
      x.begin_array("UInt8", "rattler", 1);
      for (int i = 0; i < n; ++i) x.value(static_cast<long long>(micro->rattler[i] ? 1 : 0));
      x.end_array();
      x.begin_array("Int32", "contacts", 1);
      for (int i = 0; i < n; ++i) x.value(static_cast<long long>(degree[i]));
      x.end_array();
    }
    x.raw("      </PointData>\n");
    x.raw("      <Points>\n");
    x.begin_array("Float64", "", 3);
    for (int i = 0; i < n; ++i) x.vec(centre[i]);
    x.end_array();
    x.raw("      </Points>\n");
    std::vector<long long> conn(n), off(n);
    for (int i = 0; i < n; ++i) {
      conn[i] = i;
      off[i] = i + 1;
    }
    cells(x, "Verts", conn, off);
  } else {
    // Polyhedra: every particle's vertices, then one polygon per face. Particle
    // data go to both the points (for glyph-free colouring) and the faces.
    std::vector<long long> base(n + 1, 0);
    auto shape_of = [&](int i) -> const ConvexPolyhedron& {
      return f.shapes[f.shape_index.empty() ? 0 : f.shape_index[i]];
    };
    long long n_faces = 0;
    for (int i = 0; i < n; ++i) {
      base[i + 1] = base[i] + shape_of(i).n_vertices();
      n_faces += shape_of(i).n_faces();
    }
    piece(x, base[n], 0, 0, n_faces);
    auto per_point = [&](auto&& emit) {
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < shape_of(i).n_vertices(); ++k) emit(i);
    };
    auto per_face = [&](auto&& emit) {
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < shape_of(i).n_faces(); ++k) emit(i, k);
    };
    x.raw("      <PointData Scalars=\"id\">\n");
    x.begin_array("Int64", "id", 1);
    per_point([&](int i) { x.value(id(i)); });
    x.end_array();
    x.raw("      </PointData>\n");
    x.raw("      <CellData Scalars=\"id\"" + std::string(f.velocities.empty() ? "" : " Vectors=\"velocity\"") +
          ">\n");
    x.begin_array("Int64", "id", 1);
    per_face([&](int i, int) { x.value(id(i)); });
    x.end_array();
    x.begin_array("Int32", "shape", 1);
    per_face([&](int i, int) { x.value(static_cast<long long>(f.shape_index.empty() ? 0 : f.shape_index[i])); });
    x.end_array();
    x.begin_array("Int32", "face", 1);
    per_face([&](int, int k) { x.value(static_cast<long long>(k)); });
    x.end_array();
    x.begin_array("Int32", "face_vertices", 1);
    per_face([&](int i, int k) { x.value(static_cast<long long>(shape_of(i).faces()[k].v.size())); });
    x.end_array();
    if (!f.velocities.empty()) {
      x.begin_array("Float64", "velocity", 3);
      per_face([&](int i, int) { x.vec(f.velocities[i]); });
      x.end_array();
    }
    if (!f.angular_velocities.empty()) {
      x.begin_array("Float64", "angular_velocity", 3);
      per_face([&](int i, int) { x.vec(f.angular_velocities[i]); });
      x.end_array();
    }
    if (micro) {
      x.begin_array("UInt8", "rattler", 1);
      per_face([&](int i, int) { x.value(static_cast<long long>(micro->rattler[i] ? 1 : 0)); });
      x.end_array();
      x.begin_array("Int32", "contacts", 1);
      per_face([&](int i, int) { x.value(static_cast<long long>(degree[i])); });
      x.end_array();
    }
    x.raw("      </CellData>\n");
    x.raw("      <Points>\n");
    x.begin_array("Float64", "", 3);
    for (int i = 0; i < n; ++i) {
      const Eigen::Matrix3d r = f.orientations[i].normalized().toRotationMatrix();
      const double s = f.scales.empty() ? 1.0 : f.scales[i];
      for (const Eigen::Vector3d& v : shape_of(i).vertices()) x.vec(centre[i] + s * (r * v));
    }
    x.end_array();
    x.raw("      </Points>\n");
    std::vector<long long> conn, off;
    for (int i = 0; i < n; ++i)
      for (const PolyFace& face : shape_of(i).faces()) {
        for (int v : face.v) conn.push_back(base[i] + v);
        off.push_back(static_cast<long long>(conn.size()));
      }
    cells(x, "Polys", conn, off);
  }
  footer(x);
  return x.take();
}

std::string contacts_vtp(const ContactNetwork& net, const Microstructure& micro, const std::vector<long long>& ids,
                         const VtkOptions& opt, const Eigen::Vector3d& origin, double time) {
  opt.validate();
  const int n = net.n_particles();
  if (micro.n_particles != n)
    throw ConfigError("VTK contacts: microstructure of " + std::to_string(micro.n_particles) +
                      " particles for a network of " + std::to_string(n));
  if (!ids.empty() && static_cast<int>(ids.size()) != n)
    throw ConfigError("VTK contacts: " + std::to_string(ids.size()) + " ids for " + std::to_string(n) + " particles");
  // Branch vector of each pair, oriented from the pair's i to its j.
  std::map<std::pair<int, int>, Eigen::Vector3d> branch;
  for (const ContactPoint& c : net.points) {
    const bool swap = c.i > c.j;
    const auto key = swap ? std::make_pair(c.j, c.i) : std::make_pair(c.i, c.j);
    branch.emplace(key, swap ? Eigen::Vector3d(-c.branch) : c.branch);
  }
  const std::size_t m = micro.pairs.size();
  std::vector<Eigen::Vector3d> a(m), l(m);
  for (std::size_t k = 0; k < m; ++k) {
    const ContactPair& p = micro.pairs[k];
    const auto key = p.i < p.j ? std::make_pair(p.i, p.j) : std::make_pair(p.j, p.i);
    auto it = branch.find(key);
    if (it == branch.end() || p.i < 0 || p.j >= n || p.j < 0 || p.i >= n)
      throw ConfigError("VTK contacts: pair " + std::to_string(p.i) + "-" + std::to_string(p.j) +
                        " of the microstructure has no point in the network");
    l[k] = p.i < p.j ? it->second : Eigen::Vector3d(-it->second);
    a[k] = shown(net.cell, net.positions[p.i], origin, opt.wrap);
  }
  auto id = [&](int i) { return ids.empty() ? static_cast<long long>(i) : ids[i]; };

  Xml x(opt.precision);
  header(x, time, true);
  piece(x, 2 * static_cast<long long>(m), 0, static_cast<long long>(m), 0);
  x.raw("      <CellData Scalars=\"normal_force\" Vectors=\"normal\">\n");
  x.begin_array("Float64", "normal_force", 1);
  for (const ContactPair& p : micro.pairs) x.value(p.normal_force);
  x.end_array();
  x.begin_array("Int32", "contact_type", 1);
  for (const ContactPair& p : micro.pairs) x.value(static_cast<long long>(static_cast<int>(p.type)));
  x.end_array();
  x.begin_array("Int32", "n_points", 1);
  for (const ContactPair& p : micro.pairs) x.value(static_cast<long long>(p.n_points));
  x.end_array();
  x.begin_array("Float64", "normal", 3);
  for (const ContactPair& p : micro.pairs) x.vec(p.normal);
  x.end_array();
  x.begin_array("Float64", "branch_length", 1);
  for (std::size_t k = 0; k < m; ++k) x.value(l[k].norm());
  x.end_array();
  x.begin_array("Int64", "id_i", 1);
  for (const ContactPair& p : micro.pairs) x.value(id(p.i));
  x.end_array();
  x.begin_array("Int64", "id_j", 1);
  for (const ContactPair& p : micro.pairs) x.value(id(p.j));
  x.end_array();
  x.raw("      </CellData>\n");
  x.raw("      <Points>\n");
  x.begin_array("Float64", "", 3);
  for (std::size_t k = 0; k < m; ++k) {
    x.vec(a[k]);
    x.vec(a[k] + l[k]);
  }
  x.end_array();
  x.raw("      </Points>\n");
  std::vector<long long> conn(2 * m), off(m);
  for (std::size_t k = 0; k < 2 * m; ++k) conn[k] = static_cast<long long>(k);
  for (std::size_t k = 0; k < m; ++k) off[k] = 2 * static_cast<long long>(k + 1);
  cells(x, "Lines", conn, off);
  footer(x);
  return x.take();
}

std::string cell_vtp(const PeriodicCell& cell, const Eigen::Vector3d& origin, const VtkOptions& opt) {
  opt.validate();
  Xml x(opt.precision);
  header(x, 0, false);
  piece(x, 8, 0, 12, 0);
  x.raw("      <Points>\n");
  x.begin_array("Float64", "", 3);
  // Corner k has fractional coordinates (k & 1, k >> 1 & 1, k >> 2 & 1).
  for (int k = 0; k < 8; ++k)
    x.vec(origin + cell.to_cartesian(Eigen::Vector3d(k & 1, (k >> 1) & 1, (k >> 2) & 1)));
  x.end_array();
  x.raw("      </Points>\n");
  std::vector<long long> conn, off;
  for (int k = 0; k < 8; ++k)
    for (int bit = 1; bit < 8; bit <<= 1)
      if (!(k & bit)) {
        conn.push_back(k);
        conn.push_back(k | bit);
        off.push_back(static_cast<long long>(conn.size()));
      }
  cells(x, "Lines", conn, off);
  footer(x);
  return x.take();
}

std::string pvd(const std::vector<PvdEntry>& entries) {
  std::string s = "<?xml version=\"1.0\"?>\n";
  s += "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n";
  for (const PvdEntry& e : entries) {
    char b[40];
    std::snprintf(b, sizeof b, "%.17g", e.timestep);
    s += "    <DataSet timestep=\"" + std::string(b) + "\" group=\"\" part=\"0\" file=\"" + e.file + "\"/>\n";
  }
  s += "  </Collection>\n</VTKFile>\n";
  return s;
}

FramePaths write_frame(const std::string& prefix, const ParticleFrame& frame, const ContactNetwork* net,
                       const Microstructure* micro, const VtkOptions& opt) {
  // Everything is formatted before anything is written.
  const std::string parts = particles_vtp(frame, opt, micro);
  const std::string box = cell_vtp(frame.cell, frame.origin, opt);
  std::string links;
  if (net && micro) links = contacts_vtp(*net, *micro, frame.ids, opt, frame.origin, frame.time);
  const std::filesystem::path dir = std::filesystem::path(prefix).parent_path();
  if (!dir.empty()) std::filesystem::create_directories(dir);
  FramePaths p;
  p.particles = prefix + "-particles.vtp";
  p.cell = prefix + "-cell.vtp";
  write_file_atomic(p.particles, parts);
  write_file_atomic(p.cell, box);
  if (net && micro) {
    p.contacts = prefix + "-contacts.vtp";
    write_file_atomic(p.contacts, links);
  }
  return p;
}

}  // namespace polyelastic::vis
