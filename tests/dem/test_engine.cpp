#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include "support/fcc.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/micro/microstructure.hpp"
#include "test_helpers.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;
using polyelastic::dem::testing::agitated_gas;
using polyelastic::dem::testing::momentum;

TEST(Engine, LinearMomentumIsConservedWithFrictionAndPolydispersity) {
  EngineOptions opt;
  opt.mu = 0.3;
  opt.restitution = 0.6;
  opt.tangential_damping = 0.5;
  Engine eng(agitated_gas(200, 0.33, 0.4, 3, 0.01), opt);
  const Eigen::Vector3d p0 = momentum(eng);
  double pscale = 0;
  for (int i = 0; i < eng.n_particles(); ++i)
    pscale += eng.particles().mass[i] * std::abs(eng.particles().v[3 * i]);
  eng.run(4000);
  ASSERT_FALSE(eng.failed()) << eng.failure();
  EXPECT_GT(eng.neighbor_builds(), 1);  // particles moved far enough to rebuild
  EXPECT_LT((momentum(eng) - p0).norm(), 1e-13 * pscale);
}

TEST(Engine, EnergyIsConservedWithoutDampingAndDecaysWithIt) {
  auto run = [](double e, std::vector<double>& energy) {
    EngineOptions opt;
    opt.mu = 0;
    opt.restitution = e;
    opt.dt_fraction = 0.02;
    opt.max_overlap = 0.2;  // elastic collisions of fast small spheres overlap deeper
    Engine eng(agitated_gas(150, 0.3, 0.2, 5, 0.04), opt);
    for (int k = 0; k <= 20; ++k) {
      energy.push_back(eng.kinetic_energy() + eng.elastic_energy());
      eng.run(500);
    }
    EXPECT_FALSE(eng.failed()) << eng.failure();
  };
  std::vector<double> elastic, damped;
  run(1.0, elastic);
  run(0.5, damped);
  for (double E : elastic) EXPECT_NEAR(E / elastic.front(), 1.0, 2e-3);
  for (std::size_t k = 1; k < damped.size(); ++k)
    EXPECT_LE(damped[k], damped[k - 1] * (1 + 2e-3));  // non-increasing up to the Verlet ripple
  EXPECT_LT(damped.back(), 0.5 * damped.front());
}

TEST(Engine, DragDecaysAFreeParticleExponentially) {
  EngineOptions opt;
  opt.drag = 0.01;
  Scene s;
  s.cell = PeriodicCell::cubic(10.0);
  s.particles.add({1, 1, 1}, 0.5, 1.0);
  s.particles.add({6, 6, 6}, 0.5, 1.0);
  s.particles.v[0] = 0.01;
  Engine eng(s, opt);
  eng.run(1000);
  const double t_tau = eng.time() / eng.time_unit();
  EXPECT_NEAR(eng.particles().v[0] / 0.01, std::exp(-0.01 * t_tau), 1e-12);
}

// The engine's contacts are exactly the overlapping pairs found by brute force,
// at every sample of a run in a cell being sheared and compressed, which
// exercises the rebuild criterion under deformation.
TEST(Engine, ContactsEqualBruteForceUnderShearAndCompression) {
  EngineOptions opt;
  opt.mu = 0.3;
  opt.skin = 0.05;
  Scene s = agitated_gas(300, 0.34, 0.3, 11, 0.01);
  Engine eng(s, opt);
  Eigen::Matrix3d L = Eigen::Matrix3d::Zero();
  L(0, 1) = 1e-3;
  L(2, 0) = -5e-4;
  L(0, 0) = L(1, 1) = L(2, 2) = -2e-4;
  eng.set_velocity_gradient(L / eng.time_unit());
  int checked = 0;
  for (int k = 0; k < 30; ++k) {
    eng.run(200);
    ASSERT_FALSE(eng.failed()) << eng.failure();
    const auto& p = eng.particles();
    std::set<std::pair<int, int>> brute, mine;
    for (const auto& ij : brute_force_pairs(eng.cell(), p.x.data(), p.radius.data(), p.size(), 0.0))
      brute.insert({ij[0], ij[1]});
    for (const auto& c : eng.contact_network().points) mine.insert({c.i, c.j});
    EXPECT_EQ(mine, brute) << "sample " << k;
    checked += static_cast<int>(brute.size());
  }
  EXPECT_GT(checked, 300);
  EXPECT_GT(eng.neighbor_builds(), 3);
  EXPECT_GT(std::abs(eng.cell().h()(0, 1)), 0.05 * eng.cell().h()(0, 0));  // really sheared
}

TEST(Engine, ContactNetworkStressEqualsEngineStressAndLeverArmsClose) {
  EngineOptions opt;
  opt.mu = 0.3;
  Scene s = agitated_gas(200, 0.34, 0.2, 2, 0.0);
  Engine eng0(s, opt);
  eng0.set_velocity_gradient(-3e-3 / eng0.time_unit() * Eigen::Matrix3d::Identity());
  eng0.run(3000);  // compress into contact
  Scene sc = eng0.scene();
  for (double& v : sc.particles.v) v = 0;
  for (double& v : sc.particles.w) v = 0;
  sc.velocity_gradient.setZero();
  Engine eng(sc, opt);  // at rest: forces are those of the springs alone
  const ContactNetwork net = eng.contact_network();
  ASSERT_GT(net.points.size(), 50u);
  EXPECT_LT((contact_stress(net) - eng.contact_stress()).norm(), 1e-12 * eng.contact_stress().norm());
  for (const auto& c : net.points) {
    EXPECT_LT((c.ri - c.rj - c.branch).norm(), 1e-12);  // x_i + r_i = x_j + r_j
    EXPECT_NEAR(c.branch.normalized().dot(c.normal), 1.0, 1e-14);
    EXPECT_GT(c.force.dot(c.normal), 0);
  }
}

TEST(Engine, BlowUpStopsWithADiagnostic) {
  EngineOptions opt;
  opt.max_overlap = 0.05;
  Scene s;
  s.cell = PeriodicCell::cubic(10.0);
  s.particles.add({4, 5, 5}, 0.5, 1.0);
  s.particles.add({5.1, 5, 5}, 0.5, 1.0);
  s.particles.v[0] = 5.0;  // hits far beyond the overlap bound
  Engine eng(s, opt);
  eng.run(1000);
  ASSERT_TRUE(eng.failed());
  EXPECT_NE(eng.failure().find("overlap"), std::string::npos) << eng.failure();
  EXPECT_LT(eng.steps(), 1000);
}

// The overlap bound is relative to the pair's reduced diameter 2 d_i d_j /
// (d_i + d_j). Scene: two spheres of d = 1.8 and two of d = 0.2 (mean d = 1),
// far apart in pairs, at rest. Big pair overlapping by 0.06 d: 0.033 of its
// reduced diameter 1.8, a static state that the former absolute bound
// (0.05 mean diameters) rejected; small pair by 0.024 d: 0.12 of its reduced
// diameter 0.2, beyond the bound (0.1) although below 0.05 d.
TEST(Engine, OverlapBoundIsRelativeToThePairsReducedDiameter) {
  auto scene = [](double small_overlap) {
    Scene s;
    s.cell = PeriodicCell::cubic(12.0);
    s.particles.add({3, 6, 6}, 0.9, 1.0);
    s.particles.add({3 + 1.8 - 0.06, 6, 6}, 0.9, 1.0);
    s.particles.add({9, 6, 6}, 0.1, 1.0);
    s.particles.add({9 + 0.2 - small_overlap, 6, 6}, 0.1, 1.0);
    return s;
  };
  EngineOptions opt;
  opt.dt_fraction = 0.02;  // below the limit of the d = 0.2 spheres
  {
    Engine eng(scene(0.001), opt);
    eng.run(5);
    ASSERT_FALSE(eng.failed()) << eng.failure();
    EXPECT_GT(eng.max_overlap(), 0.05);  // mean d = 1: beyond the former absolute bound
    EXPECT_NEAR(eng.max_relative_overlap(), 0.06 / 1.8, 1e-3);
  }
  Engine eng(scene(0.024), opt);
  eng.run(5);
  ASSERT_TRUE(eng.failed());
  EXPECT_EQ(eng.steps(), 1);  // the overlap only relaxes by ~5 % in a step
  EXPECT_GT(eng.max_relative_overlap(), opt.max_overlap);
  EXPECT_LT(eng.max_relative_overlap(), 0.12);
  const std::string& m = eng.failure();
  EXPECT_NE(m.find("blow-up at step 1: overlap 0.11"), std::string::npos) << m;
  EXPECT_NE(m.find("of the reduced diameter"), std::string::npos) << m;
  EXPECT_TRUE(m.find("particles 2 and 3") != std::string::npos ||
              m.find("particles 3 and 2") != std::string::npos) << m;
  EXPECT_NE(m.find("diameters 0.2 d and 0.2 d"), std::string::npos) << m;
}

// A genuine blow-up of unequal spheres is still caught: a d = 0.2 sphere hits
// a d = 1.8 one (mean d = 1) at 0.8 d/tau, too fast for the contact: the
// elastic collision would press v sqrt(m*/k_n) = 0.072 d into it, 0.2 of the
// reduced diameter 0.36; time step 0.9 of the limit of the small sphere.
TEST(Engine, FastCollisionOfUnequalSpheresStopsWithTheReducedDiameterDiagnostic) {
  EngineOptions opt;
  opt.restitution = 1.0;
  Scene s;
  s.cell = PeriodicCell::cubic(10.0);
  s.particles.add({4, 5, 5}, 0.9, 1.0);
  s.particles.add({5.01, 5, 5}, 0.1, 1.0);
  s.particles.v[3] = -0.8 / std::sqrt(M_PI / 6);  // d/tau in code units
  opt.dt_fraction = 0.9 * critical_time_step(opt, 4.0 / 3.0 * M_PI * 0.001) / std::sqrt(M_PI / 6);
  Engine eng(s, opt);
  eng.run(2000);
  ASSERT_TRUE(eng.failed());
  const std::string& m = eng.failure();
  EXPECT_NE(m.find("blow-up"), std::string::npos) << m;
  EXPECT_NE(m.find("reduced diameter"), std::string::npos) << m;
  EXPECT_TRUE(m.find("particles 0 and 1") != std::string::npos ||
              m.find("particles 1 and 0") != std::string::npos) << m;
  EXPECT_GE(eng.max_relative_overlap(), opt.max_overlap);
  EXPECT_LT(eng.max_overlap(), 0.05);  // the former absolute bound would not have caught it yet
}

TEST(Engine, RejectsInvalidOptions) {
  Scene s = random_gas(50, 0.3, 0, 1);
  auto with = [&](auto f) {
    EngineOptions o;
    f(o);
    return o;
  };
  EXPECT_THROW(Engine(s, with([](EngineOptions& o) { o.alpha_t = 1.5; })), ConfigError);
  EXPECT_THROW(Engine(s, with([](EngineOptions& o) { o.alpha_t = -0.1; })), ConfigError);
  EXPECT_THROW(Engine(s, with([](EngineOptions& o) { o.mu = -0.1; })), ConfigError);
  EXPECT_THROW(Engine(s, with([](EngineOptions& o) { o.restitution = 0; })), ConfigError);
  EXPECT_THROW(Engine(s, with([](EngineOptions& o) { o.dt_fraction = 0.5; })), ConfigError);
  // Frictional scenes have a smaller limit (tangential stiffness on rotations).
  EXPECT_NO_THROW(Engine(s, with([](EngineOptions& o) { o.dt_fraction = 0.3; })));
  EXPECT_THROW(Engine(s, with([](EngineOptions& o) { o.dt_fraction = 0.3; o.mu = 0.3; })), ConfigError);
  EXPECT_THROW(random_gas(1, 0.3, 0, 1), ConfigError);
  EXPECT_THROW(random_gas(100, 0.5, 0, 1), ConfigError);
  Scene tiny = random_gas(2, 0.3, 0, 1);  // cell narrower than twice the cut-off
  EXPECT_THROW(Engine(tiny, EngineOptions{}), ConfigError);
}

// The bound is for 12 contacts per sphere (Gershgorin); an FCC crystal has
// exactly 12 and is in equilibrium by symmetry, so a tiny perturbation tests
// the linear stability of the network: at 0.9 of the bound the undamped
// energy stays put (the crystal's true limit is sqrt(3) times higher: its top
// mode has omega^2 = 8 k/m against the bound's 24 k/m).
TEST(Engine, CriticalTimeStepIsStableForTwelveContactsPerSphere) {
  const int nc = 4;
  Scene s = test::fcc_crystal(nc, 0.999);  // nearest neighbours at 0.999 d
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1e-5, 1e-5);
  for (double& v : s.particles.v) v = u(rng);
  EngineOptions opt;
  opt.restitution = 1.0;
  const double tau = std::sqrt(M_PI / 6);
  opt.dt_fraction = 0.9 * critical_time_step(opt, M_PI / 6) / tau;
  Engine eng(s, opt);
  EXPECT_EQ(eng.n_contacts(), 6 * eng.n_particles());
  const double e0 = eng.kinetic_energy() + eng.elastic_energy();
  for (int k = 0; k < 5; ++k) {
    eng.run(2000);
    ASSERT_FALSE(eng.failed()) << eng.failure();
    EXPECT_NEAR((eng.kinetic_energy() + eng.elastic_energy()) / e0, 1.0, 0.05);
  }
  EXPECT_EQ(eng.n_contacts(), 6 * eng.n_particles());
  opt.dt_fraction *= 1.2;
  EXPECT_THROW(Engine(s, opt), ConfigError);
}

#ifdef _OPENMP
TEST(Engine, TwoThreadsMatchOneThreadToRounding) {
  // Pair loop and neighbour build on 2 threads (parallel_min_particles = 0:
  // no serial fallback at this size), under compression and shear so that the
  // list is rebuilt (threaded) many times during the run.
  EngineOptions opt;
  opt.mu = 0.3;
  opt.skin = 0.05;
  Scene s = agitated_gas(400, 0.34, 0.2, 9, 0.01);
  EngineOptions o2 = opt;
  o2.threads = 2;
  o2.parallel_min_particles = 0;
  Engine a(s, opt), b(s, o2);
  Eigen::Matrix3d L = Eigen::Matrix3d::Zero();
  L(0, 1) = 1e-3;
  L(0, 0) = L(1, 1) = L(2, 2) = -2e-4;
  a.set_velocity_gradient(L / a.time_unit());
  b.set_velocity_gradient(L / b.time_unit());
  a.run(3000);
  b.run(3000);
  ASSERT_FALSE(a.failed()) << a.failure();
  ASSERT_FALSE(b.failed()) << b.failure();
  EXPECT_GT(b.neighbor_builds(), 3);
  EXPECT_EQ(a.neighbor_builds(), b.neighbor_builds());
  EXPECT_GT(b.n_contacts(), 0);
  double dx = 0, dv = 0, dw = 0;
  for (int k = 0; k < 3 * a.n_particles(); ++k) {
    dx = std::max(dx, std::abs(a.particles().x[k] - b.particles().x[k]));
    dv = std::max(dv, std::abs(a.particles().v[k] - b.particles().v[k]));
    dw = std::max(dw, std::abs(a.particles().w[k] - b.particles().w[k]));
  }
  EXPECT_LT(dx, 1e-12);
  EXPECT_LT(dv, 1e-12);
  EXPECT_LT(dw, 1e-12);
  EXPECT_NEAR(a.pressure(), b.pressure(), 1e-12 * std::abs(a.pressure()) + 1e-18);

  // Below parallel_min_particles a sphere scene runs on one thread: bit for
  // bit the serial run.
  EngineOptions o3 = opt;
  o3.threads = 2;
  o3.parallel_min_particles = 1000;
  Engine c(s, o3);
  c.set_velocity_gradient(L / c.time_unit());
  c.run(3000);
  EXPECT_EQ(a.particles().x, c.particles().x);
  EXPECT_EQ(a.particles().v, c.particles().v);
  o3.parallel_min_particles = -1;
  EXPECT_THROW(o3.validate(), ConfigError);
}
#endif
