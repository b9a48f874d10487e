#include "polyelastic/interop/packing_files.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <sstream>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/packing.hpp"

namespace polyelastic::interop {

namespace {

std::string g(double v) { return format_exact(v); }

}  // namespace

void ImportOptions::validate() const {
  if (!(density > 0) || !std::isfinite(density)) throw ConfigError("--density must be positive");
}

dem::Snapshot snapshot_from_packing(const io::SpherePacking& p, const ImportOptions& opt) {
  opt.validate();
  const int n = p.size();
  if (n == 0) throw ConfigError(p.source + ": the packing has no atoms");
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  if (!p.ids.empty())
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return p.ids[a] < p.ids[b]; });
  for (int k = 1; k < n && !p.ids.empty(); ++k)
    if (p.ids[order[k]] == p.ids[order[k - 1]])
      throw ConfigError(p.source + ": atom id " + std::to_string(p.ids[order[k]]) + " appears twice");
  dem::Snapshot s;
  s.scene.cell = p.cell;
  for (int k = 0; k < n; ++k) s.scene.particles.add(p.positions[order[k]], p.radii[order[k]], opt.density);
  s.metadata["protocol"] = "imported";
  s.metadata["source"] = p.source;
  s.metadata["lammps_timestep"] = std::to_string(p.timestep);
  s.metadata["density"] = g(opt.density);
  s.metadata["origin"] = g(p.origin[0]) + " " + g(p.origin[1]) + " " + g(p.origin[2]);
  return s;
}

io::SpherePacking packing_from_snapshot(const dem::Snapshot& s, const std::string& source) {
  io::SpherePacking p;
  p.source = source;
  p.timestep = s.scene.steps;
  // An imported packing that has not been run keeps its LAMMPS timestep.
  auto ts = s.metadata.find("lammps_timestep");
  if (p.timestep == 0 && ts != s.metadata.end()) {
    char* end = nullptr;
    const long long t = std::strtoll(ts->second.c_str(), &end, 10);
    if (end != ts->second.c_str() && *end == '\0') p.timestep = t;
  }
  p.cell = s.scene.cell;
  const Eigen::Matrix3d& h = p.cell.h();
  p.triclinic = h(0, 1) != 0 || h(0, 2) != 0 || h(1, 2) != 0;
  auto it = s.metadata.find("origin");
  if (it != s.metadata.end()) {
    std::istringstream in(it->second);
    Eigen::Vector3d o;
    if (!(in >> o[0] >> o[1] >> o[2]) || !o.allFinite())
      throw InputError(source, 0, "metadata 'origin' is not three numbers: '" + it->second + "'");
    p.origin = o;
  }
  const dem::SphereParticles& q = s.scene.particles;
  for (int i = 0; i < q.size(); ++i) {
    p.ids.push_back(i + 1);
    p.types.push_back(1);
    p.positions.push_back(p.cell.wrap(Eigen::Vector3d(q.x[3 * i], q.x[3 * i + 1], q.x[3 * i + 2])));
    p.radii.push_back(q.radius[i]);
  }
  return p;
}

dem::Snapshot read_any_packing(const std::string& path, const ImportOptions& opt) {
  if (dem::is_snapshot_file(path)) return dem::read_snapshot(path);
  return snapshot_from_packing(io::read_lammps_dump(path), opt);
}

PackingFormat packing_format_from_name(const std::string& name) {
  if (name == "snapshot") return PackingFormat::Snapshot;
  if (name == "lammps-dump") return PackingFormat::LammpsDump;
  if (name == "lammps-data") return PackingFormat::LammpsData;
  throw ConfigError("--to: unknown format '" + name + "' (snapshot, lammps-dump, lammps-data)");
}

ConvertSummary convert_packing(const std::string& in, const std::string& out, PackingFormat format,
                               const ImportOptions& opt, const io::LammpsWriteOptions& wopt) {
  opt.validate();
  wopt.validate();
  ConvertSummary sum;
  sum.input_kind = dem::is_snapshot_file(in) ? "snapshot" : "lammps-dump";
  const dem::Snapshot s = read_any_packing(in, opt);
  sum.n_particles = s.scene.particles.size();
  sum.output = out;
  if (format == PackingFormat::Snapshot) {
    dem::write_snapshot(out, s);
    return sum;
  }
  io::SpherePacking p = packing_from_snapshot(s, in);
  io::LammpsWriteOptions w = wopt;
  auto d = s.metadata.find("density");
  if (d != s.metadata.end()) {
    char* end = nullptr;
    const double rho = std::strtod(d->second.c_str(), &end);
    if (end != d->second.c_str() && rho > 0) w.density = rho;
  }
  if (format == PackingFormat::LammpsDump) io::write_lammps_dump(out, p, w);
  else io::write_lammps_data(out, p, w);
  return sum;
}

}  // namespace polyelastic::interop
