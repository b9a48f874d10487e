// calibrate --from-packings (issue 7, "Interoperability"): the triaxial runs of
// a campaign start from given isotropic packings instead of a compaction. Here
// two of the shipped LAMMPS dumps (data/packings: 1000 frictionless spheres
// jammed at p/E* = 1e-4), a tiny loading (3 instances to eps_q = 0.005, 200 tau
// of relaxation at most per instance). The two-rank campaign from project
// snapshots is tests/scaleout/calibrate_mpi.sh.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "polyelastic/campaign/calibrate.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/io/lammps_dump.hpp"
#include "polyelastic/model/trajectory.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;
namespace fs = std::filesystem;

namespace {

const std::string kPackings = std::string(POLYELASTIC_SOURCE_DIR) + "/data/packings/";

CalibrateOptions from_dumps(const std::string& dir) {
  CalibrateOptions o;
  o.frictions = {0.2, 0.4};
  o.from_packings = {kPackings + "isotropic-N1000-1.dump", kPackings + "isotropic-N1000-3.dump"};
  o.seeds = 2;
  o.scene.pressure = 1e-4;  // the dumps' pressure
  o.scene.instances = 3;
  o.scene.max_strain = 0.005;
  o.scene.inertial_number = 1e-2;
  o.scene.relax_max_time = 200;
  o.jobs = 2;
  o.out_dir = dir;
  o.command_line = "test";
  return o;
}

}  // namespace

TEST(CalibrateFromPackings, LammpsDumpsSkipTheCompaction) {
  const std::string dir = polyelastic::test::temp_path("from_packings_", "dir");
  fs::remove_all(dir);
  const CalibrateSummary s = calibrate(from_dumps(dir));
  ASSERT_EQ(s.status, CampaignStatus::kCompleted) << s.message;
  EXPECT_EQ(s.scene.particles, 1000);  // N from the packings (the preset's is 500)
  EXPECT_EQ(s.packing_seconds, 0.0);   // nothing compacted
  ASSERT_EQ(s.runs.size(), 4u);
  for (int k = 0; k < 2; ++k) {
    const std::string snap = dir + "/work/packing-seed" + std::to_string(k + 1) + "/snapshot.txt";
    ASSERT_TRUE(fs::exists(snap));
    EXPECT_FALSE(fs::exists(dir + "/work/packing-seed" + std::to_string(k + 1) + "/state.csv"));
    const dem::Snapshot imported = dem::read_snapshot(snap);
    EXPECT_EQ(imported.metadata.at("protocol"), "imported");
    EXPECT_EQ(imported.scene.particles.size(), 1000);
  }
  for (const auto& r : s.runs) {
    EXPECT_EQ(r.status, "done") << r.label;
    const Trajectory t = read_trajectory(r.trajectory);
    ASSERT_EQ(t.rows.size(), 3u) << r.label;
    // The first instance is the given packing with friction switched on: its
    // solid fraction (N pi d^3 / 6 over the dump's box) and a jammed contact
    // network (Z about 6 on the non-rattlers for frictionless-made packings).
    const io::SpherePacking p = io::read_lammps_dump(from_dumps(dir).from_packings[r.seed - 1]);
    const double phi = p.size() * M_PI / 6 / std::abs(p.cell.h().determinant());
    EXPECT_NEAR(t.rows[0].phi, phi, 1e-3) << r.label;
    EXPECT_GT(t.rows[0].z, 5.5) << r.label;
    EXPECT_EQ(t.rows[0].n_particles, 1000) << r.label;
    EXPECT_GT(t.rows[0].K, 0) << r.label;
  }
  EXPECT_TRUE(s.calibration.has_value());
  EXPECT_TRUE(fs::exists(dir + "/calibration.json"));

  // Rerun: packings and runs reused; another packing list is another campaign.
  const CalibrateSummary again = calibrate(from_dumps(dir));
  ASSERT_EQ(again.status, CampaignStatus::kCompleted) << again.message;
  for (const auto& r : again.runs) EXPECT_EQ(r.status, "reused") << r.label;
  CalibrateOptions other = from_dumps(dir);
  other.from_packings[1] = kPackings + "isotropic-N1000-4.dump";
  EXPECT_THROW(calibrate(other), ConfigError);
  CalibrateOptions compact = from_dumps(dir);
  compact.from_packings.clear();
  compact.scene.particles = 1000;
  EXPECT_THROW(calibrate(compact), ConfigError);  // the folder's runs started from the given packings
  fs::remove_all(dir);
}

TEST(CalibrateFromPackings, OnePackingPerSeedAndReadableFiles) {
  CalibrateOptions o = from_dumps("x");
  o.seeds = 3;
  EXPECT_THROW(o.validate(), ConfigError);
  const std::string dir = polyelastic::test::temp_path("from_packings_", "bad");
  CalibrateOptions missing = from_dumps(dir);
  missing.from_packings[0] = dir + "/none.dump";
  EXPECT_THROW(calibrate(missing), InputError);
  fs::remove_all(dir);
}
