#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "test_helpers.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

namespace {

Engine frictional_run(Engine eng) {
  eng.set_velocity_gradient(-8e-4 / eng.time_unit() * Eigen::Matrix3d::Identity());
  eng.run(2500);
  return eng;
}

EngineOptions frictional() {
  EngineOptions o;
  o.mu = 0.3;
  return o;
}

}  // namespace

TEST(Snapshot, RoundTripIsExactAndResumeContinuesTheRun) {
  Engine eng = frictional_run(Engine(dem::testing::agitated_gas(200, 0.34, 0.3, 4, 0.02), frictional()));
  ASSERT_FALSE(eng.failed());
  Snapshot snap;
  snap.scene = eng.scene();
  snap.metadata["seed"] = "4";
  snap.metadata["density"] = "1";
  ASSERT_GT(snap.scene.contacts.size(), 20u);
  int with_history = 0;
  for (const auto& c : snap.scene.contacts) with_history += c.history.norm() > 0;
  EXPECT_GT(with_history, 20);

  const std::string path = polyelastic::test::temp_path("snapshot_", "roundtrip.txt");
  write_snapshot(path, snap);
  const Snapshot back = read_snapshot(path);
  std::remove(path.c_str());
  const Scene& a = snap.scene;
  const Scene& b = back.scene;
  EXPECT_EQ(back.metadata.at("seed"), "4");
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.time, b.time);
  EXPECT_EQ(a.cell.h(), b.cell.h());
  EXPECT_EQ(a.velocity_gradient, b.velocity_gradient);
  EXPECT_EQ(a.particles.x, b.particles.x);
  EXPECT_EQ(a.particles.v, b.particles.v);
  EXPECT_EQ(a.particles.w, b.particles.w);
  EXPECT_EQ(a.particles.radius, b.particles.radius);
  EXPECT_EQ(a.force, b.force);
  EXPECT_EQ(a.torque, b.torque);
  ASSERT_EQ(a.contacts.size(), b.contacts.size());
  for (std::size_t k = 0; k < a.contacts.size(); ++k) {
    EXPECT_EQ(a.contacts[k].i, b.contacts[k].i);
    EXPECT_EQ(a.contacts[k].j, b.contacts[k].j);
    EXPECT_EQ(a.contacts[k].history, b.contacts[k].history);
    EXPECT_EQ(a.contacts[k].force, b.contacts[k].force);
  }

  // Resuming from the file follows the uninterrupted run (the saved forces and
  // history make it exact; the resumed engine's immediate neighbour rebuild
  // may wrap a particle by a lattice vector, hence the modulo and the 1e-12).
  Engine resumed(back.scene, frictional());
  auto max_dx = [&]() {
    double dx = 0;
    for (int k = 0; k < 3 * eng.n_particles(); ++k)
      dx = std::max(dx, std::abs(std::remainder(eng.particles().x[k] - resumed.particles().x[k],
                                                eng.cell().h()(0, 0))));
    return dx;
  };
  for (int k : {1, 9, 40}) {
    eng.run(k);
    resumed.run(k);
  }
  EXPECT_LT(max_dx(), 1e-12);
  EXPECT_NEAR(eng.pressure(), resumed.pressure(), 1e-10 * eng.pressure());
  EXPECT_EQ(eng.steps(), resumed.steps());
}

TEST(Snapshot, ResumeWithoutHistoryDiffers) {
  // The history matters: the same state without it has no tangential forces.
  Engine eng = frictional_run(Engine(dem::testing::agitated_gas(200, 0.34, 0.3, 4, 0.02), frictional()));
  Scene s = eng.scene();
  Scene bare = s;
  bare.contacts.clear();
  Engine with(s, frictional()), without(bare, frictional());
  const ContactNetwork a = eng.contact_network(), b = with.contact_network(),
                       c = without.contact_network();
  ASSERT_EQ(a.points.size(), b.points.size());
  ASSERT_EQ(a.points.size(), c.points.size());
  double dt_with = 0, ft_without = 0, ft = 0;
  for (std::size_t k = 0; k < a.points.size(); ++k) {
    const Eigen::Vector3d n = a.points[k].normal;
    auto tangential = [&](const ContactPoint& p) { return Eigen::Vector3d(p.force - p.force.dot(n) * n); };
    ft += tangential(a.points[k]).norm();
    dt_with += (tangential(a.points[k]) - tangential(b.points[k])).norm();
    ft_without += (tangential(a.points[k]) - tangential(c.points[k])).norm();
  }
  EXPECT_GT(ft, 0);
  EXPECT_LT(dt_with, 1e-12 * ft);
  EXPECT_GT(ft_without, 0.5 * ft);  // only the (velocity) dashpot is left, if any
}

TEST(Snapshot, MalformedFilesNameTheLine) {
  Snapshot snap;
  snap.scene = random_gas(30, 0.3, 0, 1);
  const std::string good = format_snapshot(snap);
  EXPECT_NO_THROW(parse_snapshot(good, "good"));
  auto broken = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const auto p = t.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    t.replace(p, from.size(), to);
    return t;
  };
  try {
    parse_snapshot(broken("polyelastic-snapshot 1", "polyelastic-snapshot 7"), "v.txt");
    FAIL() << "version not checked";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 1u);
    EXPECT_NE(std::string(e.what()).find("version"), std::string::npos);
  }
  try {
    parse_snapshot(broken("particles 30\n0 ", "particles 30\n0 nan"), "nan.txt");
    FAIL() << "bad number accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "nan.txt");
    EXPECT_GT(e.line(), 5u);
  }
  EXPECT_THROW(parse_snapshot(broken("particles 30", "particles 31"), "n.txt"), InputError);
  EXPECT_THROW(parse_snapshot(good.substr(0, good.size() / 2), "cut.txt"), InputError);
  EXPECT_THROW(read_snapshot("/nonexistent/snapshot.txt"), InputError);
}

// A relaxed packing can hold subnormal velocities (measured: -2.4703282292062327e-323
// in the snapshot of an N = 150 dodecahedra packing, whose four runs then
// failed to read it). strtod flags their underflow with ERANGE; they are
// finite numbers and must read back exactly, in the scene and the metadata.
TEST(Snapshot, SubnormalNumbersReadBackExactly) {
  Scene sc = dem::testing::agitated_gas(20, 0.2, 0.3, 4, 0.0);
  const double tiny = -2.4703282292062327e-323;
  ASSERT_TRUE(std::fpclassify(tiny) == FP_SUBNORMAL);
  sc.particles.v[9] = tiny;  // particle 3, x
  sc.particles.v[11] = 5e-324;
  Snapshot snap;
  snap.scene = sc;
  snap.metadata["servo_integral_x"] = format_exact(tiny);
  const Snapshot back = parse_snapshot(format_snapshot(snap), "subnormal.txt");
  EXPECT_EQ(back.scene.particles.v, sc.particles.v);
  EXPECT_EQ(back.scene.particles.v[9], tiny);
  EXPECT_EQ(metadata_number(back.metadata, "servo_integral_x", 0), tiny);
}

TEST(Snapshot, MetadataNumbersReadBackOrFailWithTheKeyAndFile) {
  const std::map<std::string, std::string> md = {{"kn", "1"}, {"mu", "0.29999999999999999"}, {"seed", "3x"},
                                                 {"dt_tau", ""}, {"huge", "1e999"}};
  EXPECT_EQ(metadata_number(md, "kn", 7), 1.0);
  EXPECT_EQ(metadata_number(md, "mu", 7), 0.3);
  EXPECT_EQ(metadata_number(md, "absent", 7), 7.0);
  for (const char* bad : {"seed", "dt_tau", "huge"}) {
    try {
      metadata_number(md, bad, 0, "run/snapshot.txt");
      ADD_FAILURE() << bad << " was read as a number";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(bad), std::string::npos) << what;
      EXPECT_NE(what.find("run/snapshot.txt"), std::string::npos) << what;
    }
  }
}
