#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <Eigen/Geometry>

#include "polyelastic/micro/microstructure.hpp"
#include "polyelastic/micro/polyhedron_points.hpp"

using namespace polyelastic;
using Eigen::AngleAxisd;
using Eigen::Quaterniond;
using Eigen::Vector3d;

namespace {

const std::string kShapes = std::string(POLYELASTIC_SOURCE_DIR) + "/data/shapes";

// Two cubes (edge 2, r = 0.1 added) in a large cell; returns the analysis.
Microstructure analyze_pair(const Pose& pa, const Pose& pb, int* n_points) {
  const auto cube = make_sphero_polyhedron(shape_by_name("cube", kShapes), 0.1, SpheroSizing::AddRadius);
  std::vector<ContactFeature> c;
  polyhedron_contacts(cube, pa, cube, pb, c);
  *n_points = static_cast<int>(c.size());
  ContactNetwork net;
  net.cell = PeriodicCell::cubic(20);
  net.positions = {pa.position, pb.position};
  net.volumes = {cube.volume, cube.volume};
  net.mean_diameter = cube.core.equal_volume_diameter();
  append_contact_points(0, 1, pb.position - pa.position, c, net.points);
  MicroOptions opt;
  opt.rattler_min_contacts = 1;  // a lone pair: keep both particles
  return analyze(net, opt);
}

Pose pose(const Vector3d& x, const Quaterniond& q = Quaterniond::Identity()) {
  Pose p;
  p.position = x;
  p.orientation = q;
  return p;
}

const double kGap = 0.19;  // overlap 0.01

}  // namespace

TEST(PolyhedronPoints, FaceFaceIsTriple) {
  for (const Vector3d& shift : {Vector3d(0, 0, 0), Vector3d(0.5, 0.3, 0)}) {
    int np = 0;
    const auto ms = analyze_pair(pose({0, 0, 0}), pose(shift + Vector3d(0, 0, 2 + kGap)), &np);
    EXPECT_EQ(np, 4);
    ASSERT_EQ(ms.pairs.size(), 1u);
    EXPECT_EQ(ms.pairs[0].type, PairType::Triple);
    EXPECT_EQ(ms.n_triple, 1);
    EXPECT_NEAR(ms.zc, 2.0 * 3 / 2, 1e-12);  // Eq. 12 for one triple over 2 particles
    EXPECT_LT((ms.pairs[0].normal - Vector3d::UnitZ()).norm(), 1e-12);
    EXPECT_NEAR(ms.pairs[0].normal_force, 4 * 0.01, 1e-12);
  }
}

TEST(PolyhedronPoints, EdgeFaceIsDoubleAndVertexFaceSimple) {
  int np = 0;
  const Quaterniond qx(AngleAxisd(M_PI / 4, Vector3d::UnitX()));
  auto ms = analyze_pair(pose({0.5, 0, 1 + std::sqrt(2.0) + kGap}, qx), pose({0, 0, 0}), &np);
  EXPECT_EQ(np, 2);
  ASSERT_EQ(ms.pairs.size(), 1u);
  EXPECT_EQ(ms.pairs[0].type, PairType::Double);
  EXPECT_EQ(ms.n_double, 1);

  const Quaterniond qv = Quaterniond::FromTwoVectors(Vector3d(1, 1, 1), Vector3d(0, 0, -1));
  ms = analyze_pair(pose({0.2, -0.1, 1 + std::sqrt(3.0) + kGap}, qv), pose({0, 0, 0}), &np);
  EXPECT_EQ(np, 1);
  ASSERT_EQ(ms.pairs.size(), 1u);
  EXPECT_EQ(ms.pairs[0].type, PairType::Simple);
}
