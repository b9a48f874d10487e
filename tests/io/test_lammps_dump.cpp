#include <gtest/gtest.h>

#include <sstream>

#include "polyelastic/common/error.hpp"
#include "polyelastic/io/lammps_dump.hpp"
#include "polyelastic/micro/microstructure.hpp"
#include "support/net_forces.hpp"

using namespace polyelastic;
using namespace polyelastic::io;

namespace {

const std::string kShipped =
    std::string(POLYELASTIC_SOURCE_DIR) + "/data/examples/jammed-spheres-N250.dump";

SpherePacking parse(const std::string& text) {
  std::istringstream in(text);
  return parse_lammps_dump(in, "test.dump");
}

// Expects an InputError whose message names the file, the line and `what`.
void expect_error(const std::string& text, std::size_t line, const std::string& what) {
  try {
    parse(text);
    ADD_FAILURE() << "no error for: " << what;
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find("test.dump:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

const char* kHeader =
    "ITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n"
    "-1 3\n0 4\n0 5\n";

}  // namespace

TEST(LammpsDump, OrthogonalAnyColumnOrderExtraColumnsDiameter) {
  const auto p = parse(std::string(kHeader) +
                       "ITEM: ATOMS vx diameter z type y x id\n"
                       "0.1 1.0 1.5 2 0.5 0.25 12\n"
                       "0.2 1.2 4.5 1 3.5 -0.75 3\n");
  ASSERT_EQ(p.size(), 2);
  EXPECT_EQ(p.timestep, 7);
  EXPECT_FALSE(p.triclinic);
  EXPECT_EQ(p.ids[0], 12);
  EXPECT_EQ(p.types[0], 2);
  EXPECT_DOUBLE_EQ(p.radii[1], 0.6);
  EXPECT_DOUBLE_EQ(p.cell.volume(), 4.0 * 4.0 * 5.0);
  EXPECT_LT((p.positions[0] - Eigen::Vector3d(1.25, 0.5, 1.5)).norm(), 1e-14);
  EXPECT_LT((p.positions[1] - Eigen::Vector3d(0.25, 3.5, 4.5)).norm(), 1e-14);
}

TEST(LammpsDump, ScaledTriclinicAndLastSnapshot) {
  // Triclinic cell a = (4,0,0), b = (1,3,0), c = (0.5,-0.5,2) with origin 0:
  // LAMMPS writes the bounding box xlo_b = 0, xhi_b = 4 + 1 + 0.5, ylo_b = -0.5, yhi_b = 3.
  const std::string first = std::string(kHeader) + "ITEM: ATOMS id x y z radius\n1 0 0 0 0.5\n2 1 1 1 0.5\n";
  const std::string second =
      "ITEM: TIMESTEP\n9\nITEM: UNITS\nlj\nITEM: NUMBER OF ATOMS\n1\n"
      "ITEM: BOX BOUNDS xy xz yz pp pp pp\n0 5.5 1\n-0.5 3 0.5\n0 2 -0.5\n"
      "ITEM: ATOMS id xs ys zs radius\n5 0.5 0.5 0.5 0.4\n";
  const auto p = parse(first + second);
  EXPECT_EQ(p.timestep, 9);
  EXPECT_TRUE(p.triclinic);
  ASSERT_EQ(p.size(), 1);
  Eigen::Matrix3d h;
  h << 4, 1, 0.5, 0, 3, -0.5, 0, 0, 2;
  EXPECT_LT((p.cell.h() - h).norm(), 1e-14);
  EXPECT_LT((p.positions[0] - h * Eigen::Vector3d(0.5, 0.5, 0.5)).norm(), 1e-14);
}

TEST(LammpsDump, ErrorsNameFileLineAndProblem) {
  expect_error(std::string(kHeader) + "ITEM: ATOMS id x y z\n1 0 0 0\n2 1 1 1\n", 9, "radius");
  expect_error(std::string(kHeader) + "ITEM: ATOMS id x y z radius\n1 0 0 0 0.5\n2 1 1 0.5\n", 11,
               "columns");
  expect_error(std::string(kHeader) + "ITEM: ATOMS id x y z radius\n1 0 0 0 0.5\n2 1 nan 1 0.5\n",
               11, "coordinate");
  expect_error(std::string(kHeader) + "ITEM: ATOMS id x y z radius\n1 0 0 0 0.5\n1 1 1 1 0.5\n", 11,
               "duplicate");
  expect_error(std::string(kHeader) + "ITEM: ATOMS id x y z radius\n1 0 0 0 0.5\n", 10,
               "end of file");
  expect_error(std::string(kHeader) + "ITEM: ATOMS id x y z radius\n1 0 0 0 -0.5\n2 1 1 1 0.5\n", 10,
               "radius must be positive");
  expect_error("ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp ff pp\n", 5,
               "not periodic");
  expect_error("ITEM: TIMESTEP\n1\n", 2, "no complete snapshot");
  expect_error("hello\n", 1, "ITEM:");
  EXPECT_THROW(read_lammps_dump("/nonexistent/x.dump"), InputError);
}

TEST(SphereNetwork, OverlapsForcesAndGridMatchBruteForce) {
  const auto p = read_lammps_dump(kShipped);
  ASSERT_EQ(p.size(), 250);
  SphereNetworkOptions brute, grid;
  brute.grid_threshold = 1000000;
  grid.grid_threshold = 0;
  const auto a = sphere_network(p, brute), b = sphere_network(p, grid);
  ASSERT_GT(a.points.size(), 600u);
  ASSERT_EQ(a.points.size(), b.points.size());
  for (std::size_t k = 0; k < a.points.size(); ++k) {
    EXPECT_EQ(a.points[k].i, b.points[k].i);
    EXPECT_EQ(a.points[k].j, b.points[k].j);
  }
  // LAMMPS minimised this packing to a static state with the same linear
  // spring (k_n = 1): the rebuilt contact forces balance on every sphere and
  // give back its pressure, p = 1e-4 to the 1e-3 of the release loop.
  for (const auto& c : a.points) EXPECT_LT((c.ri - c.rj - c.branch).norm(), 1e-14);
  const auto forces = polyelastic::test::net_forces(a);
  const double fmean = forces.mean_contact_force;
  double fmax = 0;
  for (const auto& v : forces.total) fmax = std::max(fmax, v.norm());
  // LAMMPS interpolates its force table linearly in r^2: its forces differ
  // from k_n delta by ~2e-10 at delta ~ 1e-4, summed over ~6 contacts.
  EXPECT_LT(fmax / fmean, 1e-5);
  const double pressure = contact_stress(a).trace() / 3;
  // LAMMPS printed p = 9.996640e-05 (data/examples/jammed-spheres-N250.txt); its
  // tabulated force is 1.6e-5 relative above k_n delta at delta = 1e-4 (measured
  // with two spheres), so agreement is expected to ~1e-5, not to rounding.
  EXPECT_NEAR(pressure / 9.996640e-05, 1.0, 2e-5);
  EXPECT_TRUE(a.rotations);
  EXPECT_DOUBLE_EQ(a.mean_diameter, 1.0);
  EXPECT_DOUBLE_EQ(a.points[0].kt, 0.8);
  const auto ms = analyze(a);
  EXPECT_NEAR(ms.phi, 0.638888, 1e-6);  // as printed by LAMMPS for this run
}

TEST(SphereNetwork, TooSmallCellIsRejected) {
  SphereNetworkOptions opt;
  EXPECT_THROW(sphere_network(PeriodicCell::cubic(1.5), {Eigen::Vector3d::Zero()}, {0.5}, opt),
               ConfigError);
  opt.kn = 0;
  EXPECT_THROW(opt.validate(), ConfigError);
}
