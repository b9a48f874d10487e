#include "polyelastic/interop/export_vtk.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/packing.hpp"

namespace polyelastic::interop {

namespace fs = std::filesystem;

namespace {

// Frames of a series: <stem>-NNNN-*.vtp ("instance" for the triaxial
// instances, "compaction" for the state rows of the isotropic compaction).
std::string frame_name(int k, const std::string& stem = "instance") {
  char b[32];
  std::snprintf(b, sizeof b, "-%04d", k);
  return stem + b;
}

// Frame numbers present in `folder` (<stem>-NNNN-particles.vtp).
std::vector<int> frames_in(const fs::path& folder, const std::string& stem = "instance") {
  std::vector<int> k;
  if (!fs::is_directory(folder)) return k;
  const std::string head = stem + "-", tail = "-particles.vtp";
  for (const auto& e : fs::directory_iterator(folder)) {
    const std::string n = e.path().filename().string();
    if (n.size() <= head.size() + tail.size() || n.rfind(head, 0) != 0 ||
        n.compare(n.size() - tail.size(), tail.size(), tail) != 0)
      continue;
    const std::string mid = n.substr(head.size(), n.size() - head.size() - tail.size());
    if (mid.empty() || mid.find_first_not_of("0123456789") != std::string::npos) continue;
    k.push_back(std::stoi(mid));
  }
  std::sort(k.begin(), k.end());
  return k;
}

// pvd_prefix: "" gives particles.pvd and contacts.pvd (the triaxial series).
void write_collections(const fs::path& folder, const std::string& stem = "instance",
                       const std::string& pvd_prefix = "") {
  const std::vector<int> frames = frames_in(folder, stem);
  std::vector<vis::PvdEntry> parts, links;
  for (int k : frames) {
    parts.push_back({static_cast<double>(k), frame_name(k, stem) + "-particles.vtp"});
    if (fs::exists(folder / (frame_name(k, stem) + "-contacts.vtp")))
      links.push_back({static_cast<double>(k), frame_name(k, stem) + "-contacts.vtp"});
  }
  write_file_atomic((folder / (pvd_prefix + "particles.pvd")).string(), vis::pvd(parts));
  write_file_atomic((folder / (pvd_prefix + "contacts.pvd")).string(), vis::pvd(links));
}

}  // namespace

void ExportOptions::validate() const {
  vtk.validate();
  micro.validate();
  import.validate();
}

void VtkSeriesOptions::validate() const {
  if (every < 1) throw ConfigError("--vtk: EVERY must be a positive number of instances");
  export_options.validate();
}

namespace {

// Frame and analysed network of `scene`, the state `eng` runs (velocities are
// the peculiar ones; time in tau).
LoadedPacking frame_of(const dem::Engine& eng, const dem::Scene& scene, const ExportOptions& opt) {
  LoadedPacking out;
  out.network = eng.contact_network();
  out.micro = analyze(out.network, opt.micro);
  vis::ParticleFrame& f = out.frame;
  const dem::SphereParticles& p = scene.particles;
  f.cell = scene.cell;
  f.time = scene.time / eng.time_unit();
  for (int i = 0; i < p.size(); ++i) {
    f.positions.emplace_back(p.x[3 * i], p.x[3 * i + 1], p.x[3 * i + 2]);
    f.velocities.emplace_back(p.v[3 * i], p.v[3 * i + 1], p.v[3 * i + 2]);
    f.angular_velocities.emplace_back(p.w[3 * i], p.w[3 * i + 1], p.w[3 * i + 2]);
    f.radii.push_back(p.radius[i]);
  }
  add_polyhedra(scene, f);  // export_vtk.hpp: a no-op for sphere-only scenes
  return out;
}

}  // namespace

LoadedPacking load_snapshot_for_vtk(const dem::Snapshot& snap, const std::string& path, const ExportOptions& opt) {
  opt.validate();
  dem::EngineOptions eo;
  eo.kn = dem::metadata_number(snap.metadata, "kn", eo.kn, path);
  eo.alpha_t = dem::metadata_number(snap.metadata, "alpha_t", eo.alpha_t, path);
  eo.mu = dem::metadata_number(snap.metadata, "mu", 0.0, path);
  eo.restitution = dem::metadata_number(snap.metadata, "restitution", eo.restitution, path);
  eo.tangential_damping = dem::metadata_number(snap.metadata, "tangential_damping", eo.tangential_damping, path);
  eo.density = dem::metadata_number(snap.metadata, "density", eo.density, path);
  eo.dt_fraction = dem::metadata_number(snap.metadata, "dt_tau", eo.dt_fraction, path);
  const dem::Engine eng(snap.scene, eo);
  LoadedPacking out = frame_of(eng, snap.scene, opt);
  out.kind = "snapshot";
  return out;
}

LoadedPacking load_engine_for_vtk(const dem::Engine& eng, const ExportOptions& opt) {
  opt.validate();
  LoadedPacking out = frame_of(eng, eng.scene(), opt);
  out.kind = "engine";
  return out;
}

dem::IsotropicSummary run_isotropic_with_vtk(dem::IsotropicOptions opt, const VtkSeriesOptions& vtk,
                                             const dem::ProgressFn& progress) {
  vtk.validate();
  opt.validate();
  if (opt.out_dir.empty()) throw ConfigError("--vtk needs an output directory (--out)");
  const fs::path folder = vtk.folder.empty() ? fs::path(opt.out_dir) / "vtk" : fs::path(vtk.folder);
  fs::create_directories(folder);
  for (int k : frames_in(folder, "compaction"))  // a new compaction: its own frames only
    for (const char* part : {"-particles.vtp", "-contacts.vtp", "-cell.vtp"})
      fs::remove(folder / (frame_name(k, "compaction") + part));
  int rows = 0;
  const bool c = vtk.export_options.contacts;
  opt.on_state = [&](const dem::Engine& eng, const dem::StateRow&) {
    if (++rows % vtk.every != 0) return;
    const LoadedPacking lp = load_engine_for_vtk(eng, vtk.export_options);
    vis::write_frame((folder / frame_name(rows, "compaction")).string(), lp.frame, c ? &lp.network : nullptr,
                     c ? &lp.micro : nullptr, vtk.export_options.vtk);
  };
  const dem::IsotropicSummary s = dem::run_isotropic(opt, progress);
  write_collections(folder, "compaction", "compaction-");
  return s;
}

LoadedPacking load_for_vtk(const std::string& path, const ExportOptions& opt) {
  opt.validate();
  if (dem::is_snapshot_file(path)) return load_snapshot_for_vtk(dem::read_snapshot(path), path, opt);
  const io::SpherePacking pk = io::read_lammps_dump(path);
  io::SphereNetworkOptions no;
  no.frictional = opt.frictional_dump;
  LoadedPacking out;
  out.kind = "lammps-dump";
  out.network = io::sphere_network(pk, no);
  out.micro = analyze(out.network, opt.micro);
  vis::ParticleFrame& f = out.frame;
  f.cell = pk.cell;
  f.origin = pk.origin;
  f.time = static_cast<double>(pk.timestep);
  f.positions = pk.positions;
  f.radii = pk.radii;
  f.ids = pk.ids;
  return out;
}

ExportSummary export_vtk(const std::string& path, const std::string& prefix, const ExportOptions& opt) {
  const LoadedPacking lp = load_for_vtk(path, opt);
  ExportSummary s;
  s.kind = lp.kind;
  s.paths = vis::write_frame(prefix, lp.frame, opt.contacts ? &lp.network : nullptr,
                             opt.contacts ? &lp.micro : nullptr, opt.vtk);
  s.n_particles = lp.frame.size();
  s.n_pairs = static_cast<int>(lp.micro.pairs.size());
  s.n_simple = lp.micro.n_simple;
  s.n_double = lp.micro.n_double;
  s.n_triple = lp.micro.n_triple;
  s.n_rattlers = lp.micro.n_rattlers;
  return s;
}

dem::TriaxialSummary run_triaxial_with_vtk(dem::TriaxialOptions opt, const VtkSeriesOptions& vtk) {
  vtk.validate();
  opt.validate();
  if (opt.out_dir.empty()) throw ConfigError("--vtk needs an output directory (--out)");
  const fs::path folder = vtk.folder.empty() ? fs::path(opt.out_dir) / "vtk" : fs::path(vtk.folder);
  const fs::path snap_path = fs::path(opt.out_dir) / "snapshot.txt";
  auto frame = [&](const std::string& snapshot, int k) {
    const dem::Snapshot s = dem::read_snapshot(snapshot);
    const LoadedPacking lp = load_snapshot_for_vtk(s, snapshot, vtk.export_options);
    const bool c = vtk.export_options.contacts;
    vis::write_frame((folder / frame_name(k)).string(), lp.frame, c ? &lp.network : nullptr,
                     c ? &lp.micro : nullptr, vtk.export_options.vtk);
  };
  if (!fs::exists(snap_path)) {
    if (opt.from.empty()) throw ConfigError("--from: an isotropic snapshot is required");
    frame(opt.from, 0);  // the starting state
  }
  dem::TriaxialSummary total;
  bool first = true;
  for (;;) {
    opt.stop_after = vtk.every;
    dem::TriaxialSummary s = dem::run_triaxial(opt);
    if (first) total.resumed_from = s.resumed_from;
    first = false;
    total.rows.insert(total.rows.end(), s.rows.begin(), s.rows.end());
    total.wall_seconds += s.wall_seconds;
    total.status = s.status;
    total.message = s.message;
    total.instances_done = s.instances_done;
    total.eps_rate = s.eps_rate;
    total.p_lateral = s.p_lateral;
    total.steps = s.steps;
    total.trajectory_path = s.trajectory_path;
    total.snapshot_path = s.snapshot_path;
    if (s.status == dem::RunStatus::Failed) break;
    if (!s.rows.empty()) frame(snap_path.string(), s.instances_done);
    if (s.status == dem::RunStatus::Converged || s.rows.empty() || s.instances_done >= opt.instances) break;
    if (opt.stop && opt.stop()) break;  // interrupted: the summary says so
  }
  write_collections(folder);
  return total;
}

}  // namespace polyelastic::interop
