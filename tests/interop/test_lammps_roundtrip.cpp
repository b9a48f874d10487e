// LAMMPS -> polyelastic -> LAMMPS: LAMMPS (Debian's lammps, /usr/bin/lmp) makes
// and dumps a bidisperse packing; polyelastic reads the dump into its own
// snapshot and writes it out again as a LAMMPS data file and dump; LAMMPS reads
// those back (read_data, read_dump) and dumps them; positions, radii and the
// box must agree with LAMMPS' original to rounding. Skipped when lmp is absent.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "polyelastic/interop/packing_files.hpp"
#include "polyelastic/io/lammps_dump.hpp"
#include "support/run_exe.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;

namespace {

std::string find_lmp() {
  for (const char* p : {"/usr/bin/lmp", "/usr/local/bin/lmp"})
    if (std::filesystem::exists(p)) return p;
  return std::system("command -v lmp > /dev/null 2>&1") == 0 ? "lmp" : "";
}

bool run_lammps(const std::string& lmp, const std::string& dir, const std::string& script) {
  {
    std::ofstream f(dir + "/in.test");
    f << script;
  }
  const std::string cmd = "cd '" + dir + "' && " + lmp + " -in in.test -log log.lammps -screen none > lmp.out 2>&1";
  return std::system(cmd.c_str()) == 0;
}

std::map<long long, std::pair<Eigen::Vector3d, double>> by_id(const io::SpherePacking& p) {
  std::map<long long, std::pair<Eigen::Vector3d, double>> m;
  for (int i = 0; i < p.size(); ++i) m[p.ids[i]] = {p.origin + p.positions[i], p.radii[i]};
  return m;
}

void expect_same(const io::SpherePacking& a, const io::SpherePacking& b, const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  EXPECT_TRUE(a.cell.h().isApprox(b.cell.h(), 1e-14)) << what;
  EXPECT_TRUE(a.origin.isApprox(b.origin, 1e-14)) << what;
  const auto ma = by_id(a), mb = by_id(b);
  double worst = 0;
  for (const auto& [id, v] : ma) {
    ASSERT_TRUE(mb.count(id)) << what << ": id " << id << " lost";
    const auto& w = mb.at(id);
    EXPECT_EQ(v.second, w.second) << what << ": radius of id " << id;
    // Same point up to a periodic image (either side may wrap differently).
    worst = std::max(worst, a.cell.minimum_image(v.first - w.first).norm());
  }
  EXPECT_LT(worst, 1e-12) << what << ": largest position difference";
}

}  // namespace

TEST(LammpsRoundTrip, DumpToSnapshotToDataAndDumpBackInLammps) {
  const std::string lmp = find_lmp();
  if (lmp.empty()) GTEST_SKIP() << "LAMMPS (lmp) is not installed: round trip not run";
  const std::string dir = polyelastic::test::temp_path("lammps_rt_", "dir");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  // A bidisperse packing in a box that does not start at 0.
  ASSERT_TRUE(run_lammps(lmp, dir,
                         "units lj\natom_style sphere\nboundary p p p\n"
                         "region box block -1 5 0 6 0.5 6.5\ncreate_box 2 box\n"
                         "create_atoms 1 random 40 1234 NULL\ncreate_atoms 2 random 40 4321 NULL\n"
                         "set type 1 diameter 1.0\nset type 2 diameter 0.8\n"
                         "pair_style soft 1.0\npair_coeff * * 10.0\n"
                         "minimize 0 1e-8 200 2000\n"
                         "write_dump all custom orig.dump id type x y z radius modify format float %.17g\n"))
      << "LAMMPS failed making the packing, see " << dir << "/log.lammps";

  auto r = test::run_exe("convert '" + dir + "/orig.dump' --to snapshot --out '" + dir + "/p.snap'");
  ASSERT_EQ(r.status, 0) << r.err;
  r = test::run_exe("convert '" + dir + "/p.snap' --to lammps-data --out '" + dir + "/p.data'");
  ASSERT_EQ(r.status, 0) << r.err;
  r = test::run_exe("convert '" + dir + "/p.snap' --to lammps-dump --out '" + dir + "/p.dump'");
  ASSERT_EQ(r.status, 0) << r.err;

  // read_data gives LAMMPS positions, diameters and the box; read_dump
  // replaces the positions from polyelastic's dump (it carries no radii). The
  // dump keeps the timestep of LAMMPS' original, which read_dump must name.
  const long long step = io::read_lammps_dump(dir + "/p.dump").timestep;
  EXPECT_EQ(step, io::read_lammps_dump(dir + "/orig.dump").timestep);
  ASSERT_TRUE(run_lammps(lmp, dir,
                         "units lj\natom_style sphere\nboundary p p p\n"
                         "read_data p.data\n"
                         "write_dump all custom back-data.dump id type x y z radius modify format float %.17g\n"
                         "displace_atoms all move 0.25 0.25 0.25 units box\n"
                         "read_dump p.dump " + std::to_string(step) + " x y z box yes\n"
                         "write_dump all custom back-dump.dump id type x y z radius modify format float %.17g\n"))
      << "LAMMPS failed reading polyelastic's files, see " << dir << "/log.lammps";

  const io::SpherePacking orig = io::read_lammps_dump(dir + "/orig.dump");
  ASSERT_EQ(orig.size(), 80);
  expect_same(orig, io::read_lammps_dump(dir + "/back-data.dump"), "read_data");
  expect_same(orig, io::read_lammps_dump(dir + "/back-dump.dump"), "read_dump");
  // And the snapshot in between holds the packing (id order, radii).
  const dem::Snapshot s = interop::read_any_packing(dir + "/p.snap");
  ASSERT_EQ(s.scene.particles.size(), 80);
  EXPECT_EQ(s.scene.particles.radius[0], 0.5);
  EXPECT_EQ(s.scene.particles.radius[79], 0.4);
}

TEST(LammpsRoundTrip, TriclinicCellKeepsTiltAndOrigin) {
  io::SpherePacking p;
  Eigen::Matrix3d h;
  h << 5, 0.5, -0.3, 0, 4, 0.2, 0, 0, 6;
  p.cell = PeriodicCell(h);
  p.origin = {-1, 2, 0.5};
  p.triclinic = true;
  p.ids = {3, 1};
  p.positions = {{0.1, 0.2, 0.3}, {4.0, 3.0, 5.0}};
  p.radii = {0.5, 0.45};
  p.source = "unit";
  std::istringstream in(io::format_lammps_dump(p));
  const io::SpherePacking back = io::parse_lammps_dump(in, "roundtrip.dump");
  EXPECT_TRUE(back.triclinic);
  EXPECT_TRUE(back.cell.h().isApprox(h, 1e-15));
  EXPECT_TRUE(back.origin.isApprox(p.origin, 1e-15));
  ASSERT_EQ(back.size(), 2);
  const dem::Snapshot s = interop::snapshot_from_packing(back);
  // Sorted by id: particle 0 is id 1.
  EXPECT_EQ(s.scene.particles.radius[0], 0.45);
  const io::SpherePacking again = interop::packing_from_snapshot(s);
  EXPECT_TRUE(again.origin.isApprox(p.origin, 1e-15));
  EXPECT_EQ(again.ids, (std::vector<long long>{1, 2}));
  // A data file carries the tilt factors.
  const std::string data = io::format_lammps_data(again);
  EXPECT_NE(data.find("0.5 -0.29999999999999999 0.20000000000000001 xy xz yz"), std::string::npos) << data;
  // A cell LAMMPS cannot hold (lower triangle) is refused.
  Eigen::Matrix3d g = h;
  g(1, 0) = 0.1;
  p.cell = PeriodicCell(g);
  EXPECT_THROW(io::format_lammps_dump(p), ConfigError);
}

TEST(LammpsRoundTrip, LiggghtsStyleDumpKeepsTimestepAndRadii) {
  // LIGGGHTS' usual `dump custom ... id type type x y z ix iy iz vx vy vz fx fy fz
  // omegax omegay omegaz radius`: repeated and extra columns are ignored.
  std::istringstream in(
      "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 4\n0 4\n0 4\n"
      "ITEM: ATOMS id type type x y z ix iy iz vx vy vz fx fy fz omegax omegay omegaz radius\n"
      "2 1 1 1.9 1 1 0 0 0 0 0 0 0 0 0 0 0 0 0.45\n1 1 1 1 1 1 0 0 0 0 0 0 0 0 0 0 0 0 0.5\n");
  const io::SpherePacking p = io::parse_lammps_dump(in, "liggghts.dump");
  const dem::Snapshot s = interop::snapshot_from_packing(p);
  ASSERT_EQ(s.scene.particles.size(), 2);
  EXPECT_EQ(s.scene.particles.radius[0], 0.5);   // id 1 first
  EXPECT_EQ(s.scene.particles.radius[1], 0.45);
  const std::string out = io::format_lammps_dump(interop::packing_from_snapshot(s));
  EXPECT_EQ(out.rfind("ITEM: TIMESTEP\n100\n", 0), 0u) << out;
  EXPECT_NE(out.find("2 1 1.8999999999999999 1 1 0.45000000000000001\n"), std::string::npos) << out;
}
