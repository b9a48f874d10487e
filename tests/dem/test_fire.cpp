// FIRE velocity mixing on the DEM engine (fire.hpp) and its use in the hold
// phase of isotropic compaction (protocol.hpp). Speed is measured in
// bench/RESULTS.md, not here: the tests check that the relaxer reaches the
// static state and that the state is the physical one.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/fire.hpp"
#include "polyelastic/dem/protocol.hpp"
#include "polyelastic/micro/microstructure.hpp"
#include "support/fcc.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

namespace {

Scene fcc(int nc, double spacing) { return test::fcc_crystal(nc, spacing); }

// Largest displacement of engine positions from the reference, after removing
// the mean displacement (a rigid translation costs no energy).
double max_displacement(const Engine& e, const Scene& ref) {
  const auto& p = e.particles();
  const int n = p.size();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> d(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d x(p.x[3 * i], p.x[3 * i + 1], p.x[3 * i + 2]);
    const Eigen::Vector3d x0(ref.particles.x[3 * i], ref.particles.x[3 * i + 1], ref.particles.x[3 * i + 2]);
    d[i] = e.cell().minimum_image(x - x0);
    mean += d[i] / n;
  }
  double m = 0;
  for (const auto& di : d) m = std::max(m, (di - mean).norm());
  return m;
}

}  // namespace

TEST(Fire, RejectsBadOptions) {
  int line = 0;
  auto bad = [&line](auto f) {
    FireOptions o;
    f(o);
    ++line;
    EXPECT_THROW(o.validate(), ConfigError) << "option set " << line;
  };
  bad([](FireOptions& o) { o.n_min = -1; });
  bad([](FireOptions& o) { o.f_inc = 0.9; });
  bad([](FireOptions& o) { o.f_dec = 0; });
  bad([](FireOptions& o) { o.alpha_start = 1; });
  bad([](FireOptions& o) { o.f_alpha = 1.5; });
  bad([](FireOptions& o) { o.max_dt_factor = 0.5; });
  bad([](FireOptions& o) { o.min_dt_factor = 2; });
  EXPECT_NO_THROW(FireOptions().validate());
  EXPECT_THROW(parse_relax("damped"), ConfigError);
  EXPECT_EQ(parse_relax("fire"), IsotropicOptions::Relax::Fire);
}

// An exactly static packing (compressed FCC at rest) stays where it is: the
// mixing has nothing to mix and adds no motion of its own.
TEST(Fire, StaticCrystalStaysPut) {
  const Scene s = fcc(3, 0.999);
  EngineOptions opt;
  Engine eng(s, opt);
  const Eigen::Matrix3d sigma0 = eng.stress();
  FireOptions fo;
  fo.max_dt_factor = 2;
  FireRelaxer fire(eng, fo);
  eng.run(3000);
  ASSERT_FALSE(eng.failed()) << eng.failure();
  EXPECT_LT(max_displacement(eng, s), 1e-12);
  EXPECT_LT(eng.kinetic_energy(), 1e-25);
  EXPECT_EQ(eng.n_contacts(), 6 * eng.n_particles());
  EXPECT_LT((eng.stress() - sigma0).norm(), 1e-12 * sigma0.norm());
}

// A perturbed crystal has one energy minimum near it, the lattice (up to a
// rigid translation): FIRE at fixed cell returns every sphere to its site, and
// its time step stays within the stability bound.
TEST(Fire, PerturbedCrystalRelaxesToTheLattice) {
  const Scene s = fcc(3, 0.99);
  Scene p = s;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-2e-3, 2e-3);
  for (double& x : p.particles.x) x += u(rng);
  EngineOptions opt;
  opt.restitution = 1.0;  // no contact damping: FIRE alone removes the energy
  Engine eng(p, opt);
  ASSERT_GT(max_displacement(eng, s), 1e-3);
  FireOptions fo;
  fo.max_dt_factor = 3;
  FireRelaxer fire(eng, fo);
  for (int k = 0; k < 40 && max_displacement(eng, s) > 1e-10; ++k) eng.run(500);
  ASSERT_FALSE(eng.failed()) << eng.failure();
  EXPECT_LT(max_displacement(eng, s), 1e-10);
  EXPECT_LT(eng.unbalanced_force_ratio(), 1e-8);
  EXPECT_GT(fire.stats().restarts, 0);  // the undamped crystal overshoots at least once
  EXPECT_LE(fire.stats().dt, eng.critical_dt());
  EXPECT_LE(fire.dt_max(), 3 * opt.dt_fraction * eng.time_unit() * (1 + 1e-12));
}

// With friction the rotations are degrees of freedom too: spins given to the
// spheres of a crystal are relaxed away with the translations (power
// P = F.v + T.omega), to a state where forces and torques balance.
TEST(Fire, FrictionalCrystalWithSpinsComesToRest) {
  Scene s = fcc(3, 0.99);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1e-3, 1e-3);
  for (double& x : s.particles.x) x += u(rng);
  for (double& w : s.particles.w) w = 10 * u(rng);
  EngineOptions opt;
  opt.mu = 0.5;
  opt.restitution = 1.0;
  Engine eng(s, opt);
  FireRelaxer fire(eng, FireOptions{});
  eng.run(20000);
  ASSERT_FALSE(eng.failed()) << eng.failure();
  EXPECT_LT(eng.kinetic_energy(), 1e-14 * eng.elastic_energy());
  EXPECT_LT(eng.unbalanced_force_ratio(), 1e-6);
  const auto& w = eng.particles().w;
  double wmax = 0;
  for (double x : w) wmax = std::max(wmax, std::abs(x));
  EXPECT_LT(wmax, 1e-8);
}

// The acceptance case of the hold phase at test size: N = 150 frictionless
// spheres compacted to p/E* = 1e-4 with the servo alone and with FIRE. Both
// must reach every static criterion; the FIRE packing must be the physical
// one (bounds as in test_isotropic.cpp: isostatic Z of the non-rattlers,
// 6 - 4/N' = 5.97 at N' ~ 145, plus Delta Z ~ sqrt(p/E*) and finite-size
// noise; Phi near random close packing). Steps go to the test log; the speed
// comparison is bench/RESULTS.md's.
TEST(Fire, IsotropicHoldReachesTheStaticStateWithFireAndWithServo) {
  IsotropicOptions opt;
  opt.n_particles = 150;
  opt.seed = 4;
  opt.pressure = 1e-4;
  for (auto relax : {IsotropicOptions::Relax::Fire, IsotropicOptions::Relax::Servo}) {
    opt.relax = relax;
    const IsotropicSummary s = run_isotropic(opt);
    SCOPED_TRACE(to_string(relax));
    ASSERT_EQ(s.status, RunStatus::Converged) << s.message;
    EXPECT_NEAR(s.p_over_estar / opt.pressure, 1.0, opt.pressure_tol);
    EXPECT_LT(s.ke_ratio, opt.ke_tol);
    EXPECT_LT(s.unbalanced, opt.unbalanced_tol);
    EXPECT_GE(s.micro.z_nonrattler, 5.95);
    EXPECT_LE(s.micro.z_nonrattler, 6.35);
    EXPECT_GE(s.phi, 0.61);
    EXPECT_LE(s.phi, 0.65);
    EXPECT_LT(s.micro.n_rattlers, 0.1 * opt.n_particles);
    if (relax == IsotropicOptions::Relax::Fire) EXPECT_GT(s.fire_restarts, 0);
    else EXPECT_EQ(s.fire_restarts, 0);
    std::printf("[ relax %s ] hold %lld steps, total %lld, %.2f s, Z' %.4f, phi %.5f, restarts %lld\n",
                to_string(relax), static_cast<long long>(s.hold_steps), static_cast<long long>(s.steps),
                s.wall_seconds, s.micro.z_nonrattler, s.phi, static_cast<long long>(s.fire_restarts));
  }
}

// Preload: compressed to 1e-3 and made static there, then decompressed to
// the target 1e-4. Physics asserted: the packing stays jammed through the
// decompression (static, isostatic Z' at the target), it dilates (Phi below
// the preload's), and it loses contacts as p falls (Z - Z_iso ~ sqrt(p/E*),
// O'Hern et al. 2003: Z' at 1e-3 above Z' at 1e-4).
TEST(Fire, PreloadThenDecompressionEndsStaticAtTheTarget) {
  IsotropicOptions opt;
  opt.n_particles = 150;
  opt.seed = 4;
  opt.pressure = 1e-4;
  opt.preload_pressure = 1e-3;
  std::vector<StateRow> rows;
  const IsotropicSummary s = run_isotropic(opt, [&](const StateRow& r) { rows.push_back(r); });
  ASSERT_EQ(s.status, RunStatus::Converged) << s.message;
  EXPECT_GT(s.preload_steps, 0);
  EXPECT_LT(s.preload_steps, s.steps);
  EXPECT_NEAR(s.p_over_estar / opt.pressure, 1.0, opt.pressure_tol);
  EXPECT_LT(s.ke_ratio, opt.ke_tol);
  EXPECT_LT(s.unbalanced, opt.unbalanced_tol);
  EXPECT_GE(s.micro.z_nonrattler, 5.95);
  EXPECT_LE(s.micro.z_nonrattler, 6.35);
  EXPECT_GT(s.preload_zc, s.micro.z_nonrattler);
  EXPECT_LT(s.phi, s.preload_phi);
  std::printf("[ preload ] static at 1e-3 after %lld steps (Z' %.4f, phi %.5f); at 1e-4 after %lld (Z' %.4f, phi %.5f)\n",
              static_cast<long long>(s.preload_steps), s.preload_zc, s.preload_phi,
              static_cast<long long>(s.steps), s.micro.z_nonrattler, s.phi);

  // What the progress rows say a hold waits for (StateRow::waiting): nothing
  // before the first check of a hold; never "all met" (that check ends the
  // hold); in each of the two holds something at some row, since neither was
  // static at its first check.
  ASSERT_FALSE(rows.empty());
  bool waited[5] = {false, false, false, false, false};
  for (const StateRow& r : rows) {
    if (r.phase < 3) {
      EXPECT_EQ(r.waiting, -1) << "step " << r.steps;
    }
    EXPECT_NE(r.waiting, 0) << "step " << r.steps;
    EXPECT_LE(r.waiting, kWaitKineticEnergy | kWaitUnbalanced | kWaitPressure | kWaitContacts);
    if (r.waiting > 0) waited[r.phase] = true;
  }
  EXPECT_TRUE(waited[3]);
  EXPECT_TRUE(waited[4]);
  EXPECT_EQ(waiting_names(kWaitKineticEnergy | kWaitContacts), "E_k/E_el contacts");
  EXPECT_EQ(waiting_names(kWaitUnbalanced | kWaitPressure), "unbalanced p");
  EXPECT_EQ(waiting_names(0), "");
  EXPECT_EQ(waiting_names(-1), "");

  IsotropicOptions bad = opt;
  bad.preload_pressure = 0.5e-4;  // below the target: not a preload
  EXPECT_THROW(bad.validate(), ConfigError);
  bad.preload_pressure = 2e-2;  // above the rigid-particle bound
  EXPECT_THROW(bad.validate(), ConfigError);
}
