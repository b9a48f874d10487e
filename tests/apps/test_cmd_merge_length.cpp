// `--merge-length` of `simulate isotropic` and `calibrate`: polyhedra merge
// near-coincident points within dem::kDefaultMergeLength unless told otherwise
// (the default since 2026-12-24); 0 is the paper's one spring per point and
// writes the snapshot line of the files made before; a run --from a snapshot
// keeps the snapshot's merge length, so that those files go on as they were made;
// spheres refuse the option.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "support/json_line.hpp"
#include "support/run_exe.hpp"
#include "support/snapshot_line.hpp"
#include "support/temp_path.hpp"

namespace {

using polyelastic::test::last_json_line;
using polyelastic::test::run_exe;

using polyelastic::test::snapshot_shape_line;

// A short, unfinished compaction of 30 dodecahedra: enough to write a snapshot.
const char* kShort = " --pressure 1e-3 --max-steps 300 --quiet --json --out ";

}  // namespace

TEST(AppMergeLength, PolyhedraMergeByDefaultAndAFromRunKeepsTheSnapshots) {
  const std::string dir = polyelastic::test::temp_path("app_merge_length_", "dir");
  std::filesystem::remove_all(dir);
  auto r = run_exe("simulate isotropic --shape dodecahedron --particles 30" + std::string(kShort) + dir + "/a");
  ASSERT_TRUE(std::filesystem::exists(dir + "/a/snapshot.txt")) << r.out << r.err;
  EXPECT_DOUBLE_EQ(last_json_line(r.out)["merge_length"].get<double>(), 0.05) << r.out;
  EXPECT_NE(r.out.find("points merged within 0.05 d"), std::string::npos) << r.out;
  EXPECT_NE(snapshot_shape_line(dir + "/a/snapshot.txt").find(" merge 0.05"), std::string::npos)
      << snapshot_shape_line(dir + "/a/snapshot.txt");

  // One spring per point: the snapshot's shape line is that of the files written before merging existed.
  r = run_exe("simulate isotropic --shape dodecahedron --particles 30 --merge-length 0" + std::string(kShort) + dir +
              "/b");
  ASSERT_TRUE(std::filesystem::exists(dir + "/b/snapshot.txt")) << r.out << r.err;
  EXPECT_EQ(last_json_line(r.out)["merge_length"].get<double>(), 0.0);
  EXPECT_NE(r.out.find("one spring per point"), std::string::npos) << r.out;
  const std::string line_b = snapshot_shape_line(dir + "/b/snapshot.txt");
  EXPECT_EQ(line_b.find("merge"), std::string::npos) << line_b;

  // --from such a snapshot goes on without merging, whatever the default; told otherwise, it merges.
  r = run_exe("simulate isotropic --from " + dir + "/b/snapshot.txt" + kShort + dir + "/c");
  ASSERT_TRUE(std::filesystem::exists(dir + "/c/snapshot.txt")) << r.out << r.err;
  EXPECT_EQ(last_json_line(r.out)["merge_length"].get<double>(), 0.0);
  r = run_exe("simulate isotropic --from " + dir + "/b/snapshot.txt --merge-length 0.03" + kShort + dir + "/d");
  ASSERT_TRUE(std::filesystem::exists(dir + "/d/snapshot.txt")) << r.out << r.err;
  EXPECT_DOUBLE_EQ(last_json_line(r.out)["merge_length"].get<double>(), 0.03);
  std::filesystem::remove_all(dir);
}

TEST(AppMergeLength, SpheresRefuseItAndIgnoreTheDefault) {
  const std::string dir = polyelastic::test::temp_path("app_merge_length_", "sphere");
  std::filesystem::remove_all(dir);
  auto r = run_exe("simulate isotropic --particles 20 --merge-length 0.05 --out " + dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--merge-length applies to polyhedral shapes only"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/snapshot.txt"));
  r = run_exe("calibrate --merge-length 0.05 --out " + dir + "/cal");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--merge-length applies to polyhedral shapes only"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/cal"));

  r = run_exe("simulate isotropic --particles 20 --pressure 1e-3 --max-steps 200 --quiet --json --out " + dir + "/s");
  ASSERT_TRUE(std::filesystem::exists(dir + "/s/snapshot.txt")) << r.out << r.err;
  EXPECT_EQ(last_json_line(r.out)["merge_length"].get<double>(), 0.0);
  EXPECT_EQ(snapshot_shape_line(dir + "/s/snapshot.txt"), "shape sphere");
  std::filesystem::remove_all(dir);
}
