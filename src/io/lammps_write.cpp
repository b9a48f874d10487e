#include "polyelastic/io/lammps_write.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"

namespace polyelastic::io {

namespace {

std::string g(double v) { return format_exact(v); }

struct Box {
  double lo[3], hi[3];
  double xy = 0, xz = 0, yz = 0;
  bool triclinic = false;
};

Box box_of(const SpherePacking& p) {
  const Eigen::Matrix3d& h = p.cell.h();
  const double scale = h.cwiseAbs().maxCoeff();
  if (std::abs(h(1, 0)) > 1e-14 * scale || std::abs(h(2, 0)) > 1e-14 * scale || std::abs(h(2, 1)) > 1e-14 * scale)
    throw ConfigError(
        "LAMMPS cell: h must be upper triangular (a along x, b in the xy plane); rotate the packing first");
  Box b;
  for (int k = 0; k < 3; ++k) {
    b.lo[k] = p.origin[k];
    b.hi[k] = p.origin[k] + h(k, k);
  }
  b.xy = h(0, 1);
  b.xz = h(0, 2);
  b.yz = h(1, 2);
  b.triclinic = p.triclinic || b.xy != 0 || b.xz != 0 || b.yz != 0;
  return b;
}

void check(const SpherePacking& p, const LammpsWriteOptions& opt) {
  opt.validate();
  const std::size_t n = p.positions.size();
  if (p.radii.size() != n) throw ConfigError("LAMMPS output: radii and positions differ in number");
  if (!p.ids.empty() && p.ids.size() != n) throw ConfigError("LAMMPS output: ids and positions differ in number");
  if (!p.types.empty() && p.types.size() != n) throw ConfigError("LAMMPS output: types and positions differ in number");
  if (!opt.velocities.empty() && opt.velocities.size() != n)
    throw ConfigError("LAMMPS output: velocities and positions differ in number");
  for (std::size_t i = 0; i < n; ++i)
    if (!p.positions[i].allFinite() || !(p.radii[i] > 0))
      throw ConfigError("LAMMPS output: atom " + std::to_string(i) + " has a non-finite position or non-positive radius");
}

long long id_of(const SpherePacking& p, std::size_t i) { return p.ids.empty() ? static_cast<long long>(i + 1) : p.ids[i]; }
int type_of(const SpherePacking& p, std::size_t i) { return p.types.empty() ? 1 : p.types[i]; }

}  // namespace

void LammpsWriteOptions::validate() const {
  if (!(density > 0) || !std::isfinite(density)) throw ConfigError("LAMMPS output: density must be positive");
}

std::string format_lammps_dump(const SpherePacking& p, const LammpsWriteOptions& opt) {
  check(p, opt);
  const Box b = box_of(p);
  std::string s = "ITEM: TIMESTEP\n" + std::to_string(p.timestep) + "\nITEM: NUMBER OF ATOMS\n" +
                  std::to_string(p.positions.size()) + "\n";
  if (b.triclinic) {
    // LAMMPS writes the bounding box of the tilted cell (read_dump and
    // polyelastic's reader undo it).
    const double xlo = b.lo[0] + std::min({0.0, b.xy, b.xz, b.xy + b.xz});
    const double xhi = b.hi[0] + std::max({0.0, b.xy, b.xz, b.xy + b.xz});
    const double ylo = b.lo[1] + std::min(0.0, b.yz), yhi = b.hi[1] + std::max(0.0, b.yz);
    s += "ITEM: BOX BOUNDS xy xz yz pp pp pp\n";
    s += g(xlo) + " " + g(xhi) + " " + g(b.xy) + "\n";
    s += g(ylo) + " " + g(yhi) + " " + g(b.xz) + "\n";
    s += g(b.lo[2]) + " " + g(b.hi[2]) + " " + g(b.yz) + "\n";
  } else {
    s += "ITEM: BOX BOUNDS pp pp pp\n";
    for (int k = 0; k < 3; ++k) s += g(b.lo[k]) + " " + g(b.hi[k]) + "\n";
  }
  s += std::string("ITEM: ATOMS id type x y z ") + (opt.diameter ? "diameter" : "radius") +
       (opt.velocities.empty() ? "" : " vx vy vz") + "\n";
  for (std::size_t i = 0; i < p.positions.size(); ++i) {
    const Eigen::Vector3d x = p.origin + p.positions[i];
    s += std::to_string(id_of(p, i)) + " " + std::to_string(type_of(p, i)) + " " + g(x[0]) + " " + g(x[1]) + " " +
         g(x[2]) + " " + g(opt.diameter ? 2 * p.radii[i] : p.radii[i]);
    if (!opt.velocities.empty())
      for (int k = 0; k < 3; ++k) s += " " + g(opt.velocities[i][k]);
    s += "\n";
  }
  return s;
}

std::string format_lammps_data(const SpherePacking& p, const LammpsWriteOptions& opt) {
  check(p, opt);
  const Box b = box_of(p);
  int ntypes = 1;
  for (std::size_t i = 0; i < p.types.size(); ++i) ntypes = std::max(ntypes, p.types[i]);
  std::string s = "LAMMPS data file (atom_style sphere) written by polyelastic from " +
                  (p.source.empty() ? std::string("a packing") : p.source) + "\n\n";
  s += std::to_string(p.positions.size()) + " atoms\n" + std::to_string(ntypes) + " atom types\n\n";
  const char* names[3] = {"xlo xhi", "ylo yhi", "zlo zhi"};
  for (int k = 0; k < 3; ++k) s += g(b.lo[k]) + " " + g(b.hi[k]) + " " + names[k] + "\n";
  if (b.triclinic) s += g(b.xy) + " " + g(b.xz) + " " + g(b.yz) + " xy xz yz\n";
  s += "\nAtoms # sphere\n\n";
  for (std::size_t i = 0; i < p.positions.size(); ++i) {
    const Eigen::Vector3d x = p.origin + p.positions[i];
    s += std::to_string(id_of(p, i)) + " " + std::to_string(type_of(p, i)) + " " + g(2 * p.radii[i]) + " " +
         g(opt.density) + " " + g(x[0]) + " " + g(x[1]) + " " + g(x[2]) + "\n";
  }
  if (!opt.velocities.empty()) {
    // atom_style sphere: id vx vy vz wx wy wz (angular velocities not carried).
    s += "\nVelocities\n\n";
    for (std::size_t i = 0; i < p.positions.size(); ++i)
      s += std::to_string(id_of(p, i)) + " " + g(opt.velocities[i][0]) + " " + g(opt.velocities[i][1]) + " " +
           g(opt.velocities[i][2]) + " 0 0 0\n";
  }
  return s;
}

void write_lammps_dump(const std::string& path, const SpherePacking& p, const LammpsWriteOptions& opt) {
  write_file_atomic(path, format_lammps_dump(p, opt));
}

void write_lammps_data(const std::string& path, const SpherePacking& p, const LammpsWriteOptions& opt) {
  write_file_atomic(path, format_lammps_data(p, opt));
}

}  // namespace polyelastic::io
