#include <gtest/gtest.h>

#include <cmath>

#include "polyelastic/micro/microstructure.hpp"

using namespace polyelastic;

namespace {

ContactPoint point(int i, int j, const Eigen::Vector3d& branch, const Eigen::Vector3d& ri,
                   double fn) {
  ContactPoint c;
  c.i = i;
  c.j = j;
  c.branch = branch;
  c.normal = branch.normalized();
  c.ri = ri;
  c.rj = ri - branch;
  c.overlap = 0.01;
  c.force = fn * c.normal;
  return c;
}

// Simple cubic lattice of unit spheres, slightly overlapping: Z = 6, F = I/3.
ContactNetwork cubic_lattice(int n) {
  ContactNetwork net;
  const double a = 0.99;
  net.cell = PeriodicCell::cubic(n * a);
  for (int x = 0; x < n; ++x)
    for (int y = 0; y < n; ++y)
      for (int z = 0; z < n; ++z) {
        net.positions.emplace_back(x * a, y * a, z * a);
        net.volumes.push_back(M_PI / 6);
      }
  auto id = [n](int x, int y, int z) { return ((x + n) % n * n + (y + n) % n) * n + (z + n) % n; };
  for (int x = 0; x < n; ++x)
    for (int y = 0; y < n; ++y)
      for (int z = 0; z < n; ++z)
        for (int d = 0; d < 3; ++d) {
          Eigen::Vector3d b = Eigen::Vector3d::Zero();
          b[d] = a;
          const int j = id(x + (d == 0), y + (d == 1), z + (d == 2));
          net.points.push_back(point(id(x, y, z), j, b, 0.5 * b, 1.0));
        }
  net.frictional = false;
  net.rotations = false;
  return net;
}

}  // namespace

TEST(Micro, CubicLatticeIsIsotropicWithZ6) {
  const auto net = cubic_lattice(4);
  const auto ms = analyze(net);
  EXPECT_EQ(ms.n_particles, 64);
  EXPECT_EQ(ms.n_rattlers, 0);
  EXPECT_DOUBLE_EQ(ms.z, 6.0);
  EXPECT_DOUBLE_EQ(ms.zc, 6.0);
  EXPECT_DOUBLE_EQ(ms.z_nonrattler, 6.0);
  EXPECT_EQ(ms.n_simple, 192);
  EXPECT_NEAR(ms.ac, 0.0, 1e-14);
  EXPECT_NEAR(ms.fabric.trace(), 1.0, 1e-14);
  EXPECT_NEAR(ms.phi, 64 * M_PI / 6 / std::pow(4 * 0.99, 3), 1e-12);
  EXPECT_NEAR(ms.mean_l2, 0.99 * 0.99, 1e-12);
  // Love-Weber stress of unit forces: sigma_xx = N_x-contacts * a / V.
  const Eigen::Matrix3d s = contact_stress(net);
  EXPECT_NEAR(s(0, 0), 64 * 0.99 / net.cell.volume(), 1e-12);
  EXPECT_NEAR(s(0, 1), 0.0, 1e-14);
}

TEST(Micro, AnisotropyFollowsEq8) {
  // Remove every x contact: the remaining y and z contacts give F_zz = 1/2,
  // F_xx + F_yy = 1/2, so a_c = 5/2 (1/2 - 1/4) = 5/8.
  auto net = cubic_lattice(3);
  std::vector<ContactPoint> kept;
  for (const auto& c : net.points)
    if (std::abs(c.branch.x()) < 1e-12) kept.push_back(c);
  net.points = kept;
  MicroOptions opt;
  opt.rattler_min_contacts = 1;
  const auto ms = analyze(net, opt);
  EXPECT_NEAR(ms.ac, 0.625, 1e-14);
  EXPECT_DOUBLE_EQ(ms.z, 4.0);
  // Equal forces: the force-weighted fabric is the fabric.
  EXPECT_NEAR(ms.af, 0.625, 1e-14);
}

TEST(Micro, ForceWeightedFabricCarriesTheForceAnisotropy) {
  // Isotropic contacts (a_c = 0) with twice the normal force along z: chi_zz =
  // 2 / (1 + 1 + 2) = 1/2, chi_xx = chi_yy = 1/4, so a_f = 5/2 (1/2 - 1/4) = 5/8,
  // which here is all a_n (the stress-force-fabric a_c + a_n).
  auto net = cubic_lattice(3);
  for (auto& c : net.points)
    if (std::abs(c.branch.z()) > 1e-12) c.force *= 2.0;
  const auto ms = analyze(net);
  EXPECT_NEAR(ms.ac, 0.0, 1e-14);
  EXPECT_NEAR(ms.af, 0.625, 1e-14);
  EXPECT_NEAR(ms.force_fabric.trace(), 1.0, 1e-14);
  EXPECT_NEAR(ms.force_fabric(0, 1), 0.0, 1e-14);
}

TEST(Micro, RattlersAreRemovedIteratively) {
  // A chain 0-1-2 with 2 attached to nothing else: with the rule "fewer than 2",
  // 0 goes first (1 contact), then 1 (left with 1), then 2.
  ContactNetwork net;
  net.cell = PeriodicCell::cubic(10);
  for (int k = 0; k < 3; ++k) {
    net.positions.emplace_back(k * 0.99, 0, 0);
    net.volumes.push_back(M_PI / 6);
  }
  const Eigen::Vector3d b(0.99, 0, 0);
  net.points.push_back(point(0, 1, b, 0.5 * b, 1));
  net.points.push_back(point(1, 2, b, 0.5 * b, 1));
  net.frictional = true;
  const auto ms = analyze(net);
  EXPECT_EQ(ms.rattler_min_contacts, 2);
  EXPECT_EQ(ms.n_rattlers, 3);
  EXPECT_DOUBLE_EQ(ms.z_nonrattler, 0.0);
}

TEST(Micro, PointsOfOnePairAreClassifiedSimpleDoubleTriple) {
  ContactNetwork net;
  net.cell = PeriodicCell::cubic(10);
  net.mean_diameter = 1;
  for (int k = 0; k < 6; ++k) {
    net.positions.emplace_back(2.0 * k, 0, 0);
    net.volumes.push_back(1);
  }
  const Eigen::Vector3d b(0, 0, 1);
  // pair 0-1: one point; pair 2-3: two points on a line (edge on face);
  // pair 4-5: four points on the corners of a square (face on face).
  net.points.push_back(point(0, 1, b, {0, 0, 0.5}, 1));
  net.points.push_back(point(2, 3, b, {-0.3, 0, 0.5}, 1));
  net.points.push_back(point(2, 3, b, {0.3, 0, 0.5}, 1));
  for (double x : {-0.3, 0.3})
    for (double y : {-0.3, 0.3}) net.points.push_back(point(4, 5, b, {x, y, 0.5}, 1));
  MicroOptions opt;
  opt.rattler_min_contacts = 1;
  const auto ms = analyze(net, opt);
  EXPECT_EQ(ms.n_simple, 1);
  EXPECT_EQ(ms.n_double, 1);
  EXPECT_EQ(ms.n_triple, 1);
  EXPECT_DOUBLE_EQ(ms.zc, 2.0 * (1 + 2 + 3) / 6);  // Eq. 12
  EXPECT_DOUBLE_EQ(ms.z, 2.0 * 3 / 6);
  EXPECT_NEAR(ms.fabric(2, 2), 1.0, 1e-14);
}

TEST(Micro, TensilePointsBearNoForce) {
  auto net = cubic_lattice(2);
  for (auto& c : net.points) c.force = -c.force;
  const auto ms = analyze(net);
  EXPECT_TRUE(ms.pairs.empty());
  EXPECT_EQ(ms.n_rattlers, 8);
}
