// `polyelastic simulate isotropic --contact-normal`: the choice reaches the
// snapshot, a run --from it keeps it unless told otherwise, and spheres refuse it.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "support/json_line.hpp"
#include "support/run_exe.hpp"
#include "support/snapshot_line.hpp"
#include "support/temp_path.hpp"

namespace {

using Result = polyelastic::test::ExeResult;

Result run(const std::string& args) { return polyelastic::test::run_exe(args); }

using polyelastic::test::last_json_line;

using polyelastic::test::snapshot_shape_line;

}  // namespace

TEST(AppContactNormal, PairNormalIsWrittenAndKeptByFrom) {
  const std::string dir = polyelastic::test::temp_path("app_contact_normal_", "dir");
  std::filesystem::remove_all(dir);
  // A short, unfinished compaction of 50 dodecahedra: enough to write a snapshot.
  Result r = run("simulate isotropic --shape dodecahedron --particles 50 --pressure 1e-3 --contact-normal pair "
                 "--max-steps 2000 --quiet --json --out " + dir + "/a");
  ASSERT_TRUE(std::filesystem::exists(dir + "/a/snapshot.txt")) << r.out << r.err;
  EXPECT_EQ(last_json_line(r.out)["contact_normal"], "pair") << r.out;
  EXPECT_NE(r.out.find("contact normal per pair"), std::string::npos) << r.out;
  EXPECT_NE(snapshot_shape_line(dir + "/a/snapshot.txt").find(" pair"), std::string::npos);

  r = run("simulate isotropic --from " + dir + "/a/snapshot.txt --pressure 1e-3 --max-steps 500 --quiet --json --out " +
          dir + "/b");
  ASSERT_TRUE(std::filesystem::exists(dir + "/b/snapshot.txt")) << r.out << r.err;
  EXPECT_EQ(last_json_line(r.out)["contact_normal"], "pair");
  EXPECT_NE(snapshot_shape_line(dir + "/b/snapshot.txt").find(" pair"), std::string::npos);

  // Told otherwise, the run goes on with per-point normals; the default line is the old one.
  r = run("simulate isotropic --from " + dir + "/a/snapshot.txt --contact-normal point --pressure 1e-3 "
          "--max-steps 500 --quiet --json --out " + dir + "/c");
  ASSERT_TRUE(std::filesystem::exists(dir + "/c/snapshot.txt")) << r.out << r.err;
  EXPECT_EQ(last_json_line(r.out)["contact_normal"], "point");
  EXPECT_EQ(snapshot_shape_line(dir + "/c/snapshot.txt").find(" pair"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(AppContactNormal, SpheresAndUnknownValuesAreRefused) {
  const std::string dir = polyelastic::test::temp_path("app_contact_normal_", "bad");
  Result r = run("simulate isotropic --particles 20 --contact-normal pair --out " + dir);
  EXPECT_NE(r.status, 0);
  EXPECT_NE((r.out + r.err).find("--contact-normal applies to polyhedral shapes only"), std::string::npos)
      << r.out << r.err;
  r = run("simulate isotropic --shape cube --particles 20 --contact-normal mean --out " + dir);
  EXPECT_NE(r.status, 0);
  EXPECT_NE((r.out + r.err).find("--contact-normal"), std::string::npos) << r.out << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/snapshot.txt"));
  std::filesystem::remove_all(dir);
}
