// `polyelastic simulate triaxial` and `polyelastic moduli --packing SNAPSHOT`:
// runs the built executable on a small packing (exit status, files, JSON names).
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "support/json_line.hpp"
#include "support/run_exe.hpp"

#include "polyelastic/model/trajectory.hpp"
#include "support/temp_path.hpp"

namespace {

using Result = polyelastic::test::ExeResult;

Result run(const std::string& args) { return polyelastic::test::run_exe(args); }

using polyelastic::test::last_json_line;

}  // namespace

TEST(AppTriaxial, RunsResumesAndItsSnapshotIsMeasurable) {
  const std::string dir = polyelastic::test::temp_path("app_triaxial_", "dir");
  std::filesystem::remove_all(dir);
  Result r = run("simulate isotropic --particles 64 --pressure 1e-3 --seed 4 --quiet --out " + dir + "/iso");
  ASSERT_EQ(r.status, 0) << r.out;
  const std::string tri = "simulate triaxial --from " + dir + "/iso/snapshot.txt --friction 0.3 --instances 3 "
                          "--max-strain 0.002 --inertial-number 1e-2 --quiet --json --out " + dir + "/tri";
  r = run(tri);
  ASSERT_EQ(r.status, 0) << r.out;
  nlohmann::json j = last_json_line(r.out);
  EXPECT_EQ(j["instances_done"], 3);
  const polyelastic::Trajectory t = polyelastic::read_trajectory(dir + "/tri/trajectory.csv");
  ASSERT_EQ(t.rows.size(), 3u);
  for (const char* k : {"shape", "alpha_t", "k_n", "d_definition", "p_over_estar", "seed", "mu", "version"})
    EXPECT_TRUE(t.meta(k).has_value()) << k;
  // The same command again: nothing left to do, nothing lost.
  r = run(tri);
  ASSERT_EQ(r.status, 0) << r.out;
  j = last_json_line(r.out);
  EXPECT_EQ(j["resumed_from"], 3);
  EXPECT_EQ(polyelastic::read_trajectory(dir + "/tri/trajectory.csv").rows.size(), 3u);

  r = run("moduli --packing " + dir + "/tri/snapshot.txt --method both --probe-relax-time 50 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  j = nlohmann::json::parse(r.out);
  for (const char* k : {"voigt", "ti", "sym_residual", "phi", "z", "zc", "ac", "xi", "n_contacts", "method", "probe"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["method"], "both");
  EXPECT_EQ(j["input"], "snapshot");
  EXPECT_EQ(j["voigt"].size(), 6u);
  EXPECT_EQ(j["sym_residual_axes"].size(), 3u);
  EXPECT_DOUBLE_EQ(j["sym_residual_axes"][2].get<double>(), j["sym_residual"].get<double>());
  EXPECT_EQ(j["probe"]["scheme"], "components");
  // The paper's Eqs. 4-5 scheme, compared also with the same scheme applied to the linear response.
  r = run("moduli --packing " + dir + "/tri/snapshot.txt --method both --probe-scheme paper "
          "--probe-relax-time 50 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["probe"]["scheme"], "paper");
  for (const char* k : {"ti", "lsq_residual", "max_held_stress", "linear_same_scheme", "max_rel_diff_same_scheme"})
    EXPECT_TRUE(j["probe"].contains(k)) << k;
  for (const char* k : {"xi", "xi_literal", "xi_affine", "xi_nonaffine", "xi_mean", "xi_top_percent_share"})
    EXPECT_TRUE(j.contains(k)) << k;
  r = run("moduli --packing " + dir + "/tri/snapshot.txt --method probe --probe-scheme other --json");
  EXPECT_EQ(r.status, 2);
  // A file that is neither a snapshot nor a LAMMPS dump: input error, exit 2.
  r = run("moduli --packing " + std::string(POLYELASTIC_SOURCE_DIR) + "/tests/dem/CMakeLists.txt --json");
  EXPECT_EQ(r.status, 2);
  std::filesystem::remove_all(dir);
}
