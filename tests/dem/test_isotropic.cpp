#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include <unistd.h>

#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/protocol.hpp"
#include "support/folder_busy.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

// Frictionless isotropic compaction of N = 250 spheres to p/E* = 1e-4 (the
// acceptance run uses N = 1000; see bench/RESULTS.md). Bounds, and why:
//  - Z over non-rattlers >= 5.95: a frictionless periodic packing that is
//    rigid needs N_c >= 3 (N' - 1) + 1 contacts among its N' non-rattlers,
//    i.e. Z >= 6 - 4/N' = 5.98 at N' ~ 245 (isostaticity); <= 6.30: the excess
//    Delta Z ~ sqrt(p/E*) above isostaticity is ~0.1 at 1e-4 (O'Hern et al.
//    2003 scaling), plus finite-size fluctuations of order 1/sqrt(N').
//  - Phi in [0.615, 0.650]: random close packing 0.637 of large systems, with
//    the jamming density of N = 250 packings spread over +-0.01 (the width of
//    the Phi_J distribution falls as N^-1/2) and shifted down at small N.
TEST(Isotropic, FrictionlessCompactionOf250SpheresIsIsostaticNearRcp) {
  IsotropicOptions opt;
  opt.n_particles = 250;
  opt.seed = 2;
  opt.pressure = 1e-4;
  const IsotropicSummary s = run_isotropic(opt);
  ASSERT_EQ(s.status, RunStatus::Converged) << s.message;
  EXPECT_NEAR(s.p_over_estar / opt.pressure, 1.0, opt.pressure_tol);
  EXPECT_LT(s.ke_ratio, opt.ke_tol);
  EXPECT_LT(s.unbalanced, opt.unbalanced_tol);
  EXPECT_EQ(s.micro.rattler_min_contacts, 4);
  EXPECT_GE(s.micro.z_nonrattler, 5.95);
  EXPECT_LE(s.micro.z_nonrattler, 6.30);
  EXPECT_GE(s.phi, 0.615);
  EXPECT_LE(s.phi, 0.650);
  EXPECT_LT(s.micro.n_rattlers, 0.1 * 250);
  EXPECT_LT(std::abs(s.micro.ac), 0.1);  // isotropic fabric, up to sampling noise
  // Frictionless spheres: Z_c = Z (simple contacts only).
  EXPECT_DOUBLE_EQ(s.micro.zc_nonrattler, s.micro.z_nonrattler);
}

// Stiff end of the stability suite (docs/stability-dem.md): p/E* = 1e-7,
// N = 100 (seeds 1-6 measured, Release: 57-367 k steps, 0.9-6.2 s). At p N^2 = 1e-3 << 1
// a frictionless packing is in the single-excess-contact regime (Goodrich,
// Liu and Nagel, PRL 109, 095704 (2012)): its non-rattlers carry exactly the
// d (N' - 1) + 1 contacts of minimal rigidity, or barely more (Delta Z ~
// sqrt(p/E*) ~ 3e-4 gives N' Delta Z / 2 << 1 excess contacts).
TEST(Isotropic, StiffCompactionToOneInTenMillionIsMinimallyRigid) {
  for (std::uint64_t seed : {1, 2}) {
    SCOPED_TRACE(seed);
    IsotropicOptions opt;
    opt.n_particles = 100;
    opt.seed = seed;
    opt.pressure = 1e-7;
    opt.max_steps = 2000000;
    const IsotropicSummary s = run_isotropic(opt);
    ASSERT_EQ(s.status, RunStatus::Converged) << s.message;
    EXPECT_NEAR(s.p_over_estar / opt.pressure, 1.0, opt.pressure_tol);
    EXPECT_LT(s.ke_ratio, opt.ke_tol);
    EXPECT_LT(s.unbalanced, opt.unbalanced_tol);
    const int np = s.micro.n_particles - s.micro.n_rattlers;
    const long contacts = std::lround(s.micro.z_nonrattler * np / 2);
    EXPECT_GE(contacts, 3 * (np - 1) + 1);
    EXPECT_LE(contacts, 3 * (np - 1) + 2);
    EXPECT_GE(s.phi, 0.60);
    EXPECT_LE(s.phi, 0.65);
  }
}

// Soft end of the suite with the widest sizes and full friction: p/E* = 1e-2,
// w = 0.8, mu = 1 (fast compression to Phi = 0.5 only, below frictional
// jamming), at the suite's time step, 0.8 of the frictional limit of the
// smallest spheres. Its static overlaps exceed 0.05 mean diameters on the
// largest spheres (the former absolute bound, which failed this case);
// relative to the pairs' reduced diameters they stay below 0.05 (measured
// 0.0405), half the engine's guard.
TEST(Isotropic, SoftWidePolydisperseFrictionalCompactionStaysWithinTheRelativeOverlapBound) {
  IsotropicOptions opt;
  opt.n_particles = 250;
  opt.seed = 1;
  opt.pressure = 1e-2;
  opt.polydispersity = 0.8;
  opt.engine.mu = 1;
  opt.phi_fast = 0.5;
  EngineOptions frictional = opt.engine;
  const double dmin = 1 - opt.polydispersity;
  opt.engine.dt_fraction =
      0.8 * critical_time_step(frictional, M_PI / 6 * dmin * dmin * dmin) / std::sqrt(M_PI / 6);
  opt.out_dir = polyelastic::test::temp_path("isotropic_", "soft_wide");
  std::filesystem::create_directories(opt.out_dir);
  const IsotropicSummary s = run_isotropic(opt);
  ASSERT_EQ(s.status, RunStatus::Converged) << s.message;
  EXPECT_NEAR(s.p_over_estar / opt.pressure, 1.0, opt.pressure_tol);
  EXPECT_LT(s.ke_ratio, opt.ke_tol);
  const Engine eng(read_snapshot(s.snapshot_path).scene, opt.engine);
  EXPECT_GT(eng.max_overlap(), 0.05);  // mean d = 1: the former absolute bound
  EXPECT_LT(eng.max_relative_overlap(), 0.5 * opt.engine.max_overlap);
}

// A run cut by max_steps says which static criterion was missing and where
// it stood: here p/E* = 1e-7 stopped at 3000 steps, just after the fast
// compression (Phi 0.58), where the packing is still a gas.
TEST(Isotropic, NotConvergedRunNamesTheMissingCriteria) {
  IsotropicOptions opt;
  opt.n_particles = 100;
  opt.pressure = 1e-7;
  opt.max_steps = 3000;
  const IsotropicSummary s = run_isotropic(opt);
  ASSERT_EQ(s.status, RunStatus::NotConverged) << s.message;
  EXPECT_NE(s.message.find("max_steps reached"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("target 1e-07"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("E_kin/E_el"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("unbalanced"), std::string::npos) << s.message;
  EXPECT_NE(s.message.find("not jammed"), std::string::npos) << s.message;
  std::printf("[ message ] %s\n", s.message.c_str());
}

// Its output folder is locked while it runs: a second process on the same
// --out is refused before it reads or writes anything (folder_lock.hpp).
TEST(Isotropic, OutputFolderHeldByAnotherProcessIsRefused) {
  test::expect_folder_busy("isotropic", [](const std::string& dir) {
    IsotropicOptions o;
    o.n_particles = 50;
    o.out_dir = dir;
    run_isotropic(o);
  });
}

TEST(Isotropic, RejectsBadRequests) {
  int line = 0;
  auto bad = [&line](auto f) {
    IsotropicOptions o;
    f(o);
    ++line;
    EXPECT_THROW(o.validate(), ConfigError) << "request " << line;
  };
  bad([](IsotropicOptions& o) { o.n_particles = 1; });
  bad([](IsotropicOptions& o) { o.n_particles = 8; });  // cell too small for the cut-off
  bad([](IsotropicOptions& o) { o.pressure = 0; });
  bad([](IsotropicOptions& o) { o.pressure = -1e-4; });
  bad([](IsotropicOptions& o) { o.engine.mu = -0.2; });
  bad([](IsotropicOptions& o) { o.engine.alpha_t = 1.2; });
  bad([](IsotropicOptions& o) { o.phi_gas = 0.45; });  // too dense a gas
  bad([](IsotropicOptions& o) { o.engine.dt_fraction = 0.45; });
  // Spheres have one point per contact: they ignore the merge length, default or not (the
  // apps refuse --merge-length for them), as they ignore the rounding.
  {
    IsotropicOptions sphere;
    EXPECT_EQ(sphere.merge_length, polyelastic::dem::kDefaultMergeLength);
    EXPECT_NO_THROW(sphere.validate());
    sphere.merge_length = 0.3;
    EXPECT_NO_THROW(sphere.validate());
  }
  // A polyhedral request that is valid but for its merge length.
  auto polyhedral = [](IsotropicOptions& o, double ell) {
    o.shape = "dodecahedron";
    o.phi_gas = 0.2;
    o.engine.dt_fraction = 0.9 * polyhedron_dt_limit_tau(o.shape, o.rounding, o.engine);
    o.merge_length = ell;
  };
  for (double ell : {-0.01, 0.3}) bad([&](IsotropicOptions& o) { polyhedral(o, ell); });
  IsotropicOptions poly;
  polyhedral(poly, 0.05);
  EXPECT_NO_THROW(poly.validate());
}

TEST(Isotropic, BlowUpKeepsTheLastGoodSnapshot) {
  IsotropicOptions opt;
  opt.n_particles = 100;
  opt.engine.max_overlap = 2e-3;  // an artificially tight bound: the fast compression exceeds it
  opt.out_dir = polyelastic::test::temp_path("isotropic_", "blow_up");
  std::filesystem::create_directories(opt.out_dir);
  const IsotropicSummary s = run_isotropic(opt);
  ASSERT_EQ(s.status, RunStatus::Failed);
  EXPECT_NE(s.message.find("overlap"), std::string::npos) << s.message;
  const Snapshot snap = read_snapshot(s.snapshot_path);
  EXPECT_EQ(snap.metadata.at("status"), "failed");
  EXPECT_EQ(snap.scene.merge_length, 0);  // a sphere scene whatever the option's default
  EXPECT_EQ(snap.scene.steps, s.steps);
  EXPECT_GT(s.steps, 0);
  // The kept state is sound: an engine accepts it and its overlaps are within the bound.
  Engine eng(snap.scene, opt.engine);
  EXPECT_LT(eng.max_overlap(), opt.engine.max_overlap);
}

// A stop request (simulate isotropic's SIGINT/SIGTERM) ends the run at a
// check and keeps that state: the snapshot is the engine's state at the
// reported step, and an engine resumes from it.
TEST(Isotropic, StopRequestWritesTheStateOfThatCheck) {
  IsotropicOptions opt;
  opt.n_particles = 100;
  opt.out_dir = polyelastic::test::temp_path("isotropic_", "stop_request");
  std::filesystem::create_directories(opt.out_dir);
  int checks = 0;
  opt.stop = [&] { return ++checks > 3; };
  const IsotropicSummary s = run_isotropic(opt);
  EXPECT_EQ(s.status, RunStatus::NotConverged);
  EXPECT_NE(s.message.find("interrupted"), std::string::npos) << s.message;
  EXPECT_EQ(checks, 4);
  const Snapshot snap = read_snapshot(s.snapshot_path);
  EXPECT_EQ(snap.scene.steps, s.steps);
  EXPECT_GT(s.steps, 0);
  Engine eng(snap.scene, opt.engine);
  EXPECT_EQ(eng.steps(), s.steps);
}

TEST(Isotropic, FromAnInterruptedSnapshotTheHoldResumesAndEndsStatic) {
  IsotropicOptions opt;
  opt.n_particles = 100;
  const std::string dir = polyelastic::test::temp_path("isotropic_", "resume_from");
  std::filesystem::create_directories(dir + "/first");
  opt.out_dir = dir + "/first";
  int checks = 0;
  opt.stop = [&] { return ++checks > 3; };
  const IsotropicSummary first = run_isotropic(opt);
  ASSERT_EQ(first.status, RunStatus::NotConverged);
  const Snapshot snap = read_snapshot(first.snapshot_path);

  IsotropicOptions again = opt;
  again.stop = {};
  again.initial = snap.scene;
  std::filesystem::create_directories(dir + "/second");
  again.out_dir = dir + "/second";
  std::vector<StateRow> rows;
  const IsotropicSummary s = run_isotropic(again, [&](const StateRow& r) { rows.push_back(r); });
  ASSERT_EQ(s.status, RunStatus::Converged) << s.message;
  // It went on from the snapshot's step, in the hold only: no compaction phase.
  ASSERT_FALSE(rows.empty());
  EXPECT_GT(rows.front().steps, snap.scene.steps);
  for (const StateRow& r : rows) EXPECT_EQ(r.phase, 3);
  EXPECT_EQ(s.steps, snap.scene.steps + s.hold_steps);
  EXPECT_NEAR(s.p_over_estar, opt.pressure, opt.pressure_tol * opt.pressure);
  EXPECT_GT(s.micro.z_nonrattler, 5.9);  // a jammed frictionless packing
  const Snapshot out = read_snapshot(s.snapshot_path);
  EXPECT_EQ(out.metadata.at("resumed_from_step"), std::to_string(snap.scene.steps));

  // The scene must be what the options describe.
  IsotropicOptions wrong = again;
  wrong.n_particles = 99;
  EXPECT_THROW(wrong.validate(), ConfigError);
  wrong = again;
  wrong.shape = "cube";
  EXPECT_THROW(wrong.validate(), ConfigError);
}

// Exact checkpoints (calibrate's packings): a run stopped twice and resumed
// from its last checkpoint each time ends in the packing of the run never
// stopped, bit for bit: snapshot, state CSV and summary. With a preload, so
// that the checkpoints fall in the compression, in FIRE's hold at the
// preload and in the decompressed hold.
// ref_out: the summary of the run never stopped.
void check_stopped_twice_and_resumed(IsotropicOptions opt, const std::string& name, std::vector<int> limits,
                                     IsotropicSummary* ref_out = nullptr) {
  namespace fs = std::filesystem;
  const std::string dir = polyelastic::test::temp_path("isotropic_", "checkpoint_" + name);
  fs::remove_all(dir);
  auto in = [&](const std::string& sub) {
    IsotropicOptions o = opt;
    o.out_dir = dir + "/" + sub;
    o.checkpoint_path = o.out_dir + "/checkpoint.txt";
    fs::create_directories(o.out_dir);
    return o;
  };
  auto slurp = [](const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    std::ostringstream s;
    s << f.rdbuf();
    return s.str();
  };
  const IsotropicOptions ref_opt = in("ref");
  const IsotropicSummary ref = run_isotropic(ref_opt);
  if (ref_out) *ref_out = ref;
  ASSERT_NE(ref.status, RunStatus::Failed) << ref.message;

  IsotropicOptions o = in("stopped");
  int checks = 0;
  std::vector<std::int64_t> resumed_at;
  std::vector<int> resumed_phase;
  IsotropicSummary s;
  limits.push_back(1 << 30);
  for (int limit : limits) {
    checks = 0;
    o.stop = [&, limit] { return ++checks > limit; };
    s = run_isotropic(o);
    if (s.message.find("interrupted") == std::string::npos) break;
    ASSERT_NE(s.message.find("interrupted"), std::string::npos) << s.message;
    o.resume = read_snapshot(o.checkpoint_path);
    resumed_at.push_back(o.resume->scene.steps);
    resumed_phase.push_back(std::stoi(o.resume->metadata.at("iso_phase")));
  }
  ASSERT_EQ(s.status, ref.status) << s.message;
  EXPECT_EQ(s.message, ref.message);
  ASSERT_EQ(resumed_at.size(), 2u);
  EXPECT_LT(resumed_at[0], resumed_at[1]);
  EXPECT_GT(resumed_at[0], 0);
  std::printf("%s: resumed at steps %lld (phase %d) and %lld (phase %d); ended %s at step %lld (preload static at %lld)\n",
              name.c_str(), static_cast<long long>(resumed_at[0]), resumed_phase[0],
              static_cast<long long>(resumed_at[1]), resumed_phase[1], to_string(ref.status),
              static_cast<long long>(ref.steps), static_cast<long long>(ref.preload_steps));
  EXPECT_EQ(slurp(s.snapshot_path), slurp(ref.snapshot_path));
  EXPECT_EQ(slurp(s.state_path), slurp(ref.state_path));
  EXPECT_EQ(s.steps, ref.steps);
  EXPECT_EQ(s.hold_steps, ref.hold_steps);
  EXPECT_EQ(s.fire_restarts, ref.fire_restarts);
  EXPECT_EQ(s.preload_steps, ref.preload_steps);
  EXPECT_EQ(s.preload_zc, ref.preload_zc);
  EXPECT_EQ(s.micro.zc_nonrattler, ref.micro.zc_nonrattler);
  EXPECT_EQ(s.polish_step, ref.polish_step);

  // A checkpoint belongs to its run.
  IsotropicOptions other = o;
  other.seed = 2;
  EXPECT_THROW(other.validate(), ConfigError);
  other = o;
  other.initial = o.resume->scene;
  EXPECT_THROW(other.validate(), ConfigError);
  if (o.shape != "sphere") {  // nor with another merge length
    other = o;
    other.merge_length = o.merge_length + 0.05;
    EXPECT_THROW(other.validate(), ConfigError);
  }
}

TEST(Isotropic, CheckpointedRunStoppedTwiceAndResumedEqualsUninterrupted) {
  IsotropicOptions opt;
  opt.n_particles = 100;
  opt.preload_pressure = 1e-3;
  opt.checkpoint_interval = 100;
  // Static at step 32 500, the preload at 21 500: stopped once in each hold.
  IsotropicSummary ref;
  check_stopped_twice_and_resumed(opt, "spheres", {13, 40}, &ref);
  EXPECT_EQ(ref.status, RunStatus::Converged);
  EXPECT_GT(ref.preload_steps, 6000);
  EXPECT_LT(ref.preload_steps, 26000);
}

// A run resumed from a checkpoint that is already past the (smaller) step
// limit of this call -- calibrate --packing-max-steps lowered on a rerun --
// takes no step and fails at once. Its message says so and reports the state
// it was resumed in, not an unset row (before 2026-12-24 it read "p/E* 0 ...
// unbalanced 0").
TEST(Isotropic, ResumedPastASmallerStepLimitSaysSoWithTheStateThen) {
  namespace fs = std::filesystem;
  IsotropicOptions o;
  o.n_particles = 100;
  o.checkpoint_interval = 100;
  o.out_dir = polyelastic::test::temp_path("isotropic_", "past_limit");
  fs::remove_all(o.out_dir);
  fs::create_directories(o.out_dir);
  o.checkpoint_path = o.out_dir + "/checkpoint.txt";
  int checks = 0;
  o.stop = [&] { return ++checks > 13; };
  const IsotropicSummary stopped = run_isotropic(o);
  ASSERT_NE(stopped.message.find("interrupted"), std::string::npos) << stopped.message;
  o.resume = read_snapshot(o.checkpoint_path);
  const std::int64_t at = o.resume->scene.steps;
  ASSERT_GE(std::stoi(o.resume->metadata.at("iso_phase")), 3);  // in the hold: a pressure to report
  o.stop = {};
  o.max_steps = at / 2;
  const IsotropicSummary s = run_isotropic(o);
  ASSERT_EQ(s.status, RunStatus::NotConverged) << s.message;
  EXPECT_EQ(s.steps, at);
  EXPECT_NE(s.message.find("max_steps " + std::to_string(at / 2) + " was already reached when this call began, at step " +
                           std::to_string(at)),
            std::string::npos)
      << s.message;
  EXPECT_NE(s.message.find("state then: p/E* "), std::string::npos) << s.message;
  EXPECT_EQ(s.message.find("p/E* 0 for"), std::string::npos) << s.message;
  EXPECT_GT(s.p_over_estar, 0.0);
  std::printf("[ message ] %s\n", s.message.c_str());
  fs::remove_all(o.out_dir);
}

TEST(Isotropic, CheckpointedPolyhedralRunStoppedTwiceAndResumedEqualsUninterrupted) {
  IsotropicOptions opt;
  opt.shape = "dodecahedron";
  opt.n_particles = 40;
  opt.phi_gas = 0.2;  // as calibrate's packings of polyhedra
  opt.engine.dt_fraction = 0.9 * polyhedron_dt_limit_tau(opt.shape, opt.rounding, opt.engine);
  opt.preload_pressure = 1e-3;
  opt.checkpoint_interval = 100;
  // With the default merge length static at the preload at step 32 000 (one
  // spring per point: 80 000), stopped twice before it, in FIRE's hold (at
  // steps 6 000 and 26 000), and ended in the decompression at 50 000 steps.
  opt.max_steps = 50000;
  check_stopped_twice_and_resumed(opt, "dodecahedra", {13, 40});
}

TEST(Servo, IsotropicAndTriaxialSigns) {
  ServoOptions so;
  so.modulus = 0.1;
  so.time = 100;
  so.max_rate = 1e-3;
  const StressServo iso = StressServo::isotropic(1e-4, so);
  Eigen::Matrix3d sig = 2e-4 * Eigen::Matrix3d::Identity();
  Eigen::Matrix3d L = iso.velocity_gradient(sig);
  EXPECT_NEAR(L(0, 0), 1e-4 / (0.1 * 100), 1e-18);  // too much pressure: expand
  EXPECT_EQ(L(0, 0), L(2, 2));
  EXPECT_EQ(L(0, 1), 0);
  sig.setZero();
  EXPECT_LT(iso.velocity_gradient(sig)(1, 1), 0);  // no pressure: compress
  sig = 10 * Eigen::Matrix3d::Identity();
  EXPECT_EQ(iso.velocity_gradient(sig)(1, 1), 1e-3);  // bounded
  const StressServo tri = StressServo::triaxial(1e-4, 1e-5, so);
  sig = Eigen::Vector3d(1e-4, 0.5e-4, 3e-4).asDiagonal();
  L = tri.velocity_gradient(sig);
  EXPECT_EQ(L(0, 0), 0);
  EXPECT_LT(L(1, 1), 0);
  EXPECT_EQ(L(2, 2), -1e-5);  // imposed axial compression whatever sigma_zz
}

TEST(Isotropic, DefaultPreloadApproachesPolyhedraFromAbove) {
  using polyelastic::dem::default_preload_pressure;
  EXPECT_DOUBLE_EQ(default_preload_pressure(true, 1e-4), 1e-3);
  EXPECT_DOUBLE_EQ(default_preload_pressure(true, 4e-6), 4e-5);
  EXPECT_DOUBLE_EQ(default_preload_pressure(true, 9e-4), 9e-3);
  EXPECT_DOUBLE_EQ(default_preload_pressure(true, 1e-3), 0.0);  // polyhedra jam there from below
  EXPECT_DOUBLE_EQ(default_preload_pressure(false, 1e-4), 0.0);  // spheres become static from below
  // Whatever it returns is a valid preload for that pressure.
  for (double p : {1e-7, 1e-5, 1e-4, 5e-4, 9.99e-4}) {
    polyelastic::dem::IsotropicOptions o;
    o.shape = "dodecahedron";
    o.phi_gas = 0.2;  // as simulate and calibrate set it for polyhedra
    o.pressure = p;
    o.preload_pressure = default_preload_pressure(true, p);
    EXPECT_NO_THROW(o.validate()) << p;
  }
}

// The FIRE hold's volume step (fire_volume_step; docs/relaxation.md, "Holding
// the pressure"). The case it was changed for: a relaxed, jammed packing whose
// pressure fell by rearrangement since the last step, so that the secant
// -dp/d ln V is tiny (measured: N = 200 dodecahedra, p 0.63 of the target, a
// step of the full 3e-3 that took p to 15 times the target).
TEST(Isotropic, FireVolumeStepIsBoundedByTheAffineModulusOnceJammed) {
  using polyelastic::dem::fire_volume_step;
  IsotropicOptions o;
  const double target = 1e-4, k_aff = 0.8, scale = 1e-4;  // overlap scale: du that removes the mean overlap
  // A good secant (0.6 of K_aff) is used as it is: du = (p - p*) / K.
  EXPECT_DOUBLE_EQ(fire_volume_step(o, 0.8e-4, target, 0.48, k_aff, scale), (0.8e-4 - target) / 0.48);
  // A spoilt one (1 % of K_aff) at p >= p*/2: K is raised to fire_min_modulus_fraction K_aff, so an
  // affine (upper-bound) response overshoots the target by at most (1/0.5 - 1) times the deficit.
  const double p = 0.63e-4;
  const double du = fire_volume_step(o, p, target, 0.008, k_aff, scale);
  EXPECT_DOUBLE_EQ(du, (p - target) / (o.fire_min_modulus_fraction * k_aff));
  EXPECT_LE(p - k_aff * du, target + (1 / o.fire_min_modulus_fraction - 1) * (target - p) + 1e-18);
  EXPECT_GT(du, -o.fire_max_volume_step / 10);  // before: the whole clamp
  // Below half the target the step is taken before the relaxation ends and is not floored: an
  // unjammed packing is compressed by the largest step (spheres: jammed fast, unchanged).
  EXPECT_DOUBLE_EQ(fire_volume_step(o, 0.3e-4, target, 0.008, k_aff, scale), -o.fire_max_volume_step);
  // In a packing the run knows to be jammed (a decompression) such a dip is a rearrangement at
  // fixed volume: floored there as well, so the step cannot jump past the target.
  EXPECT_DOUBLE_EQ(fire_volume_step(o, 0.3e-4, target, 0.008, k_aff, scale, true),
                   (0.3e-4 - target) / (o.fire_min_modulus_fraction * k_aff));
  EXPECT_DOUBLE_EQ(fire_volume_step(o, 0.0, target, NAN, 0.0, 0.0, true), -o.fire_max_volume_step);
  // fire_floor_from = 0 floors it there too (quasi-static compaction near the target).
  IsotropicOptions qs;
  qs.fire_floor_from = 0;
  EXPECT_DOUBLE_EQ(fire_volume_step(qs, 0.3e-4, target, 0.008, k_aff, scale),
                   (0.3e-4 - target) / (qs.fire_min_modulus_fraction * k_aff));
  // No secant: K_aff; no contacts: the largest compression.
  EXPECT_DOUBLE_EQ(fire_volume_step(o, 0.8e-4, target, NAN, k_aff, scale), (0.8e-4 - target) / k_aff);
  EXPECT_DOUBLE_EQ(fire_volume_step(o, 0.0, target, NAN, 0.0, 0.0), -o.fire_max_volume_step);
  // An expansion removes at most fire_max_expansion_overlap of the mean overlap (the floor on K
  // applies to it as well: p above the target is a jammed packing).
  EXPECT_DOUBLE_EQ(fire_volume_step(o, 1e-3, target, 0.01, k_aff, scale), o.fire_max_expansion_overlap * scale);
  EXPECT_DOUBLE_EQ(fire_volume_step(o, 1.2e-4, target, 0.6, k_aff, 1.0), (1.2e-4 - target) / 0.6);
  // The option is checked.
  o.fire_min_modulus_fraction = 0;
  EXPECT_THROW(o.validate(), ConfigError);
  o.fire_min_modulus_fraction = 1.5;
  EXPECT_THROW(o.validate(), ConfigError);
  qs.fire_floor_from = -0.1;
  EXPECT_THROW(qs.validate(), ConfigError);
}
