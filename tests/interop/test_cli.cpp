// export-vtk, convert and simulate triaxial --from DUMP --vtk through the executable.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "polyelastic/interop/export_vtk.hpp"
#include "support/run_exe.hpp"
#include "vis/vtk_reader.hpp"
#include "support/temp_path.hpp"

namespace {

const std::string kDump = std::string(POLYELASTIC_SOURCE_DIR) + "/data/examples/jammed-spheres-N250.dump";

std::string tmpdir(const std::string& name) {
  const std::string d = polyelastic::test::temp_path("interop_", name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

int number_after(const std::string& text, const std::string& pattern) {
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(pattern + R"(\s+(\d+))"))) return -1;
  return std::stoi(m[1]);
}

}  // namespace

TEST(ExportVtk, LammpsDumpReadBackByVtk) {
  POLYELASTIC_REQUIRE_VTK(py);
  const std::string dir = tmpdir("export");
  const auto r = polyelastic::test::run_exe("export-vtk '" + kDump + "' --out '" + dir + "/n250'");
  ASSERT_EQ(r.status, 0) << r.err;
  const int pairs = number_after(r.out, "contacts");
  ASSERT_GT(pairs, 250) << r.out;  // jammed: Z ~ 6 over non-rattlers
  const std::string parts = dir + "/n250-particles.vtp", links = dir + "/n250-contacts.vtp";
  const auto j = polyelastic::test::read_vtp(py, {parts, links});
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j[parts]["n_points"], 250);
  EXPECT_EQ(j[parts]["n_verts"], 250);
  for (double d : j[parts]["point_data"]["diameter"]["values"]) EXPECT_EQ(d, 1.0);
  EXPECT_EQ(j[links]["n_lines"], pairs);
  // Frictionless spheres at p = 1e-4 k_n/d: every line is a simple contact
  // carrying a normal force of order p d^2 (positive, well below k_n d).
  for (double t : j[links]["cell_data"]["contact_type"]["values"]) EXPECT_EQ(t, 1);
  for (double f : j[links]["cell_data"]["normal_force"]["values"]) {
    EXPECT_GT(f, 0);
    EXPECT_LT(f, 1e-2);
  }
}

TEST(ExportVtk, ErrorsAreClear) {
  const std::string dir = tmpdir("errors");
  {
    std::ofstream f(dir + "/bad.dump");
    f << "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff pp pp\n0 1\n0 1\n0 1\n";
  }
  auto r = polyelastic::test::run_exe("export-vtk '" + dir + "/bad.dump' --out '" + dir + "/x'");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("bad.dump:5"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/x-particles.vtp"));
  r = polyelastic::test::run_exe("convert '" + kDump + "' --to xyz --out '" + dir + "/y'");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("unknown format 'xyz'"), std::string::npos) << r.err;
}

TEST(SimulateTriaxial, FromLammpsDumpWithVtkFrames) {
  const std::string dir = tmpdir("triaxial");
  // The shipped N = 250 LAMMPS packing (frictionless, p = 1e-4), sheared a
  // little: two instances, a VTK frame after each.
  const auto r = polyelastic::test::run_exe(
      "simulate triaxial --from '" + kDump + "' --friction 0.3 --instances 2 --max-strain 0.0005 "
      "--inertial-number 1e-2 --relax-max-time 200 --quiet --vtk 1 --out '" + dir + "/tri'");
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir + "/tri/from-lammps-snapshot.txt"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/tri/trajectory.csv"));
  for (const char* f : {"instance-0000", "instance-0001", "instance-0002"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/tri/vtk/" + std::string(f) + "-particles.vtp")) << f;
    EXPECT_TRUE(std::filesystem::exists(dir + "/tri/vtk/" + std::string(f) + "-contacts.vtp")) << f;
  }
  std::ifstream pvd(dir + "/tri/vtk/particles.pvd");
  std::stringstream ss;
  ss << pvd.rdbuf();
  EXPECT_NE(ss.str().find("timestep=\"2\" group=\"\" part=\"0\" file=\"instance-0002-particles.vtp\""),
            std::string::npos) << ss.str();
  const std::string py = polyelastic::test::vtk_python();
  if (py.empty()) GTEST_SKIP() << "VTK's Python module is missing: frames not read back";
  const std::string last = dir + "/tri/vtk/instance-0002-particles.vtp";
  const auto j = polyelastic::test::read_vtp(py, {last});
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j[last]["n_points"], 250);
}

TEST(SimulateIsotropic, VtkOfTheFinalPackingMatchesItsSnapshot) {
  const std::string dir = tmpdir("isotropic");
  const auto r = polyelastic::test::run_exe("simulate isotropic --particles 64 --pressure 1e-3 --seed 4 --quiet --vtk 1 "
                                            "--out '" + dir + "/iso'");
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string parts = dir + "/iso/vtk/isotropic-particles.vtp", links = dir + "/iso/vtk/isotropic-contacts.vtp";
  ASSERT_TRUE(std::filesystem::exists(parts));
  ASSERT_TRUE(std::filesystem::exists(links));
  // export-vtk of the same snapshot writes the same particles file.
  const auto e = polyelastic::test::run_exe("export-vtk '" + dir + "/iso/snapshot.txt' --out '" + dir + "/again'");
  ASSERT_EQ(e.status, 0) << e.err;
  std::ifstream a(parts), b(dir + "/again-particles.vtp");
  std::stringstream sa, sb;
  sa << a.rdbuf();
  sb << b.rdbuf();
  EXPECT_EQ(sa.str(), sb.str());
  const std::string py = polyelastic::test::vtk_python();
  if (py.empty()) GTEST_SKIP() << "VTK's Python module is missing: files not read back";
  const auto j = polyelastic::test::read_vtp(py, {parts, links});
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j[parts]["n_points"], 64);
  EXPECT_EQ(j[parts]["point_data"]["velocity"]["components"], 3);
  EXPECT_EQ(j[parts]["point_data"]["angular_velocity"]["components"], 3);
  // The printed rattler count is the number of particles flagged in the file.
  int rattlers = 0;
  for (double v : j[parts]["point_data"]["rattler"]["values"]) rattlers += v > 0.5;
  EXPECT_EQ(rattlers, number_after(e.out, "particles,")) << e.out;
  EXPECT_GT(j[links]["n_lines"].get<int>(), 64);
}

TEST(SimulateIsotropic, VtkFramesDuringTheCompaction) {
  // --vtk 2 with a state row every 100 tau: a frame every second row, in
  // row order in the collection, each with every particle; the cell shrinks
  // from frame to frame (the compaction).
  const std::string dir = tmpdir("isotropic_frames");
  const auto r = polyelastic::test::run_exe("simulate isotropic --particles 64 --pressure 1e-3 --seed 4 --quiet --vtk 2 "
                                            "--state-interval 100 --out '" + dir + "/iso'");
  ASSERT_EQ(r.status, 0) << r.err;
  int rows = -1;  // data rows of state.csv (after the header)
  {
    std::ifstream f(dir + "/iso/state.csv");
    for (std::string line; std::getline(f, line);)
      if (!line.empty() && line[0] != '#') ++rows;
  }
  ASSERT_GE(rows, 4);
  std::vector<std::string> frames;
  for (int k = 2; k <= rows; k += 2) {
    char name[64];
    std::snprintf(name, sizeof name, "/iso/vtk/compaction-%04d", k);
    frames.push_back(dir + name);
    EXPECT_TRUE(std::filesystem::exists(frames.back() + "-particles.vtp")) << frames.back();
    EXPECT_TRUE(std::filesystem::exists(frames.back() + "-contacts.vtp")) << frames.back();
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/iso/vtk/compaction-0001-particles.vtp"));
  char over[64];
  std::snprintf(over, sizeof over, "/iso/vtk/compaction-%04d-particles.vtp", rows / 2 * 2 + 2);
  EXPECT_FALSE(std::filesystem::exists(dir + over));
  std::ifstream pvd(dir + "/iso/vtk/compaction-particles.pvd");
  std::stringstream ps;
  ps << pvd.rdbuf();
  std::size_t at = 0;
  for (const auto& f : frames) {
    const std::string name = std::filesystem::path(f + "-particles.vtp").filename().string();
    const std::size_t p = ps.str().find(name, at);
    EXPECT_NE(p, std::string::npos) << name << " missing or out of order in the collection";
    if (p != std::string::npos) at = p;
  }
  EXPECT_TRUE(std::filesystem::exists(dir + "/iso/vtk/isotropic-particles.vtp"));  // the final packing, as before
  POLYELASTIC_REQUIRE_VTK(py);
  const std::string first = frames.front() + "-particles.vtp", last = frames.back() + "-particles.vtp";
  const std::string first_cell = frames.front() + "-cell.vtp", last_cell = frames.back() + "-cell.vtp";
  const auto j = polyelastic::test::read_vtp(py, {first, last});
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j[first]["n_points"], 64);
  EXPECT_EQ(j[last]["n_points"], 64);
  const auto c = polyelastic::test::read_vtp(py, {first_cell, last_cell});
  ASSERT_FALSE(c.is_null());
  const auto extent = [](const nlohmann::json& cell) {  // along x; points are x y z x y z ...
    double lo = 1e300, hi = -1e300;
    const auto& p = cell["points"];
    for (std::size_t k = 0; k < p.size(); k += 3) {
      lo = std::min(lo, p[k].get<double>());
      hi = std::max(hi, p[k].get<double>());
    }
    return hi - lo;
  };
  EXPECT_GT(extent(c[first_cell]), 0);
  EXPECT_LT(extent(c[last_cell]), extent(c[first_cell]));
}

namespace {
// The polyhedral Scene of branch polyengine, as far as the VTK export uses it.
struct MockPolyScene {
  std::string shape = "cube";
  double rounding = 0.02;
  struct {
    std::vector<double> q;
  } particles;
  bool polyhedral() const { return shape != "sphere"; }
};
}  // namespace

TEST(ExportVtk, PolyhedralScenesBecomeFaces) {
  static_assert(polyelastic::interop::HasPolyhedra<MockPolyScene>::value, "mock has the polyhedral fields");
  MockPolyScene s;
  const double h = std::sqrt(0.5);
  s.particles.q = {1, 0, 0, 0, h, 0, 0, h};  // identity; 90 degrees about z
  polyelastic::vis::ParticleFrame f;
  f.cell = polyelastic::PeriodicCell::cubic(3);
  f.positions = {{1, 1, 1}, {2, 2, 2}};
  f.radii = {0.9, 0.9};  // the engine's bounding radii, replaced by the shape
  polyelastic::interop::add_polyhedra(s, f);
  ASSERT_TRUE(f.polyhedral());
  EXPECT_TRUE(f.radii.empty());
  ASSERT_EQ(f.orientations.size(), 2u);
  EXPECT_NEAR(f.orientations[1].w(), h, 1e-15);
  EXPECT_NEAR(f.orientations[1].z(), h, 1e-15);
  EXPECT_EQ(f.shapes[0].n_faces(), 6);
  EXPECT_NEAR(f.shapes[0].volume(), M_PI / 6, 1e-12);  // d = 1
  const std::string xml = polyelastic::vis::particles_vtp(f);
  EXPECT_NE(xml.find("NumberOfPoints=\"16\""), std::string::npos);
  EXPECT_NE(xml.find("NumberOfPolys=\"12\""), std::string::npos);
  s.particles.q.pop_back();
  polyelastic::vis::ParticleFrame g = f;
  g.shapes.clear();
  g.orientations.clear();
  g.radii = {0.9, 0.9};
  EXPECT_THROW(polyelastic::interop::add_polyhedra(s, g), polyelastic::ConfigError);
}
