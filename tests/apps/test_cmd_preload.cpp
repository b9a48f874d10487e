// `polyelastic simulate isotropic --preload`: the default `auto` preloads
// polyhedra below p/E* = 1e-3 as calibrate does (dem::default_preload_pressure),
// and nothing else; a number is taken as given; anything else is refused.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "support/json_line.hpp"
#include "support/run_exe.hpp"
#include "support/temp_path.hpp"

namespace {

using polyelastic::test::last_json_line;
using polyelastic::test::run_exe;

// The preload a short, unfinished compaction reports in its JSON (0 when it has none).
double preload_of(const std::string& args, const std::string& dir) {
  std::filesystem::remove_all(dir);
  const auto r = run_exe("simulate isotropic " + args + " --max-steps 200 --quiet --json --out " + dir);
  EXPECT_NE(r.out.find("status"), std::string::npos) << r.out << r.err;
  const nlohmann::json j = last_json_line(r.out);
  std::filesystem::remove_all(dir);
  return j.contains("preload") ? j["preload"].get<double>() : 0.0;
}

}  // namespace

TEST(AppPreload, AutoPreloadsPolyhedraBelow1e3Only) {
  const std::string dir = polyelastic::test::temp_path("app_preload_", "dir");
  EXPECT_DOUBLE_EQ(preload_of("--shape dodecahedron --particles 30 --pressure 1e-4", dir), 1e-3);
  EXPECT_DOUBLE_EQ(preload_of("--shape dodecahedron --particles 30 --pressure 2e-3", dir), 0.0);
  EXPECT_DOUBLE_EQ(preload_of("--shape dodecahedron --particles 30 --pressure 1e-4 --preload 0", dir), 0.0);
  EXPECT_DOUBLE_EQ(preload_of("--shape dodecahedron --particles 30 --pressure 1e-4 --preload 5e-4", dir), 5e-4);
  EXPECT_DOUBLE_EQ(preload_of("--particles 64 --pressure 1e-4", dir), 0.0);
}

TEST(AppPreload, RefusesWhatIsNotAPressure) {
  const std::string dir = polyelastic::test::temp_path("app_preload_", "bad");
  const auto r = run_exe("simulate isotropic --shape dodecahedron --particles 30 --preload fast --out " + dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("expected auto or a pressure"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir));
}
