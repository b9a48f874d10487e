#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "polyelastic/common/error.hpp"
#include "polyelastic/geometry/convex_polyhedron.hpp"
#include "polyelastic/geometry/polyhedron_contact.hpp"
#include "polyelastic/io/lammps_dump.hpp"
#include "polyelastic/micro/microstructure.hpp"
#include "polyelastic/micro/polyhedron_points.hpp"
#include "polyelastic/vis/vtk.hpp"
#include "vis/vtk_reader.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;
using polyelastic::test::read_vtp;

namespace {

std::string tmpdir(const std::string& name) {
  const std::string d = polyelastic::test::temp_path("vtk_", name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

// Three spheres in a cubic cell of side 4: 0-1 touch inside the cell, 1-2 touch
// across the x boundary (2 sits at x = 3.95, its image at -0.05).
struct Spheres {
  PeriodicCell cell = PeriodicCell::cubic(4.0);
  std::vector<Eigen::Vector3d> x = {{1.0, 2.0, 2.0}, {0.5, 2.0, 2.05}, {3.95, 2.0, 2.0}};
  std::vector<double> r = {0.3, 0.26, 0.3};
};

}  // namespace

TEST(Vtk, SpheresAndPeriodicContactsReadBackByVtk) {
  POLYELASTIC_REQUIRE_VTK(py);
  Spheres s;
  io::SphereNetworkOptions no;
  const ContactNetwork net = io::sphere_network(s.cell, s.x, s.r, no);
  MicroOptions mo;
  mo.rattler_min_contacts = 1;  // nobody is a rattler in this tiny scene
  const Microstructure m = analyze(net, mo);
  ASSERT_EQ(m.pairs.size(), 2u);

  vis::ParticleFrame f;
  f.cell = s.cell;
  f.positions = s.x;
  f.radii = s.r;
  f.time = 12.5;
  f.ids = {10, 20, 30};
  f.velocities = {{0.1, 0, 0}, {0, -0.2, 0}, {0, 0, 0.3}};
  vis::VtkOptions vo;
  vo.precision = 17;
  const std::string dir = tmpdir("spheres");
  const vis::FramePaths p = vis::write_frame(dir + "/frame", f, &net, &m, vo);
  const auto j = read_vtp(py, {p.particles, p.contacts, p.cell});
  ASSERT_FALSE(j.is_null()) << "VTK could not read the files";

  const auto& parts = j[p.particles];
  EXPECT_EQ(parts["n_points"], 3);
  EXPECT_EQ(parts["n_verts"], 3);
  EXPECT_EQ(parts["point_data"]["id"]["values"], (std::vector<double>{10, 20, 30}));
  // Int64 ids: VTK names the type after the C type ("long long" here), 8 bytes.
  EXPECT_EQ(parts["point_data"]["id"]["type_size"], 8);
  EXPECT_EQ(parts["point_data"]["radius"]["type"], "double");
  const std::vector<double> radius = parts["point_data"]["radius"]["values"];
  const std::vector<double> diam = parts["point_data"]["diameter"]["values"];
  const std::vector<double> vel = parts["point_data"]["velocity"]["values"];
  const std::vector<double> pts = parts["points"];
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(radius[i], s.r[i]);
    EXPECT_EQ(diam[i], 2 * s.r[i]);
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(pts[3 * i + k], s.x[i][k]);  // inside the cell: wrapping leaves them
      EXPECT_EQ(vel[3 * i + k], f.velocities[i][k]);
    }
  }
  EXPECT_EQ(parts["field_data"]["TimeValue"]["values"][0], 12.5);
  const std::vector<double> contacts_per = parts["point_data"]["contacts"]["values"];
  EXPECT_EQ(contacts_per, (std::vector<double>{1, 2, 1}));

  const auto& links = j[p.contacts];
  EXPECT_EQ(links["n_lines"], 2);
  EXPECT_EQ(links["n_points"], 4);
  const std::vector<double> fn = links["cell_data"]["normal_force"]["values"];
  const std::vector<double> type = links["cell_data"]["contact_type"]["values"];
  const std::vector<double> len = links["cell_data"]["branch_length"]["values"];
  const std::vector<double> lp = links["points"];
  for (std::size_t k = 0; k < 2; ++k) {
    const ContactPair& cp = m.pairs[k];
    EXPECT_NEAR(fn[k], cp.normal_force, 1e-15);
    EXPECT_EQ(type[k], 1);
    // Each line runs from the centre of i to the image of j it touches: its
    // length is the branch length, below r_i + r_j (never across the box).
    const Eigen::Vector3d a(lp[6 * k], lp[6 * k + 1], lp[6 * k + 2]);
    const Eigen::Vector3d b(lp[6 * k + 3], lp[6 * k + 4], lp[6 * k + 5]);
    EXPECT_NEAR((b - a).norm(), len[k], 1e-14);
    EXPECT_LT(len[k], s.r[cp.i] + s.r[cp.j]);
    EXPECT_NEAR(fn[k], s.r[cp.i] + s.r[cp.j] - len[k], 1e-14);  // k_n = 1: f = overlap
  }
  const auto& box = j[p.cell];
  EXPECT_EQ(box["n_points"], 8);
  EXPECT_EQ(box["n_lines"], 12);
}

TEST(Vtk, PolyhedraAsRealFacesWithTripleContact) {
  POLYELASTIC_REQUIRE_VTK(py);
  // Two cubes of edge ~0.806 (unit equal-volume diameter) face to face along
  // z, slightly overlapping: one triple contact (>= 3 non-collinear points).
  const ConvexPolyhedron cube = shape_by_name("cube").normalized();
  const SpheroPolyhedron sp = make_sphero_polyhedron(cube, 0.02);
  double top = 0;  // half height of the core along z
  for (const Eigen::Vector3d& v : sp.core.vertices()) top = std::max(top, v.z());
  Pose a, b;
  a.position = {1.5, 1.5, 1.0};
  b.position = {1.5, 1.5, 1.0 + 2 * (top + sp.radius) - 0.005};
  b.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  std::vector<ContactFeature> feats;
  polyhedron_contacts(sp, a, sp, b, feats);
  ASSERT_GE(feats.size(), 3u);
  ContactNetwork net;
  net.cell = PeriodicCell::cubic(3.0);
  net.positions = {a.position, b.position};
  net.volumes = {sp.volume, sp.volume};
  append_contact_points(0, 1, b.position - a.position, feats, net.points);
  MicroOptions mo;
  mo.rattler_min_contacts = 1;
  const Microstructure m = analyze(net, mo);
  ASSERT_EQ(m.pairs.size(), 1u);
  ASSERT_EQ(m.pairs[0].type, PairType::Triple);

  vis::ParticleFrame f;
  f.cell = net.cell;
  f.positions = net.positions;
  f.shapes = {sp.core};
  f.orientations = {a.orientation, b.orientation};
  const std::string dir = tmpdir("poly");
  const vis::FramePaths p = vis::write_frame(dir + "/cubes", f, &net, &m);
  const auto j = read_vtp(py, {p.particles, p.contacts});
  ASSERT_FALSE(j.is_null());
  const auto& parts = j[p.particles];
  EXPECT_EQ(parts["n_points"], 16);  // 8 vertices each
  EXPECT_EQ(parts["n_polys"], 12);   // 6 square faces each, not 12 triangles
  for (const auto& poly : parts["polys"]) EXPECT_EQ(poly.size(), 4u);
  EXPECT_EQ(parts["cell_data"]["id"]["values"].size(), 12u);
  // The second cube's vertices are the rotated, translated body vertices.
  const std::vector<double> pts = parts["points"];
  const Eigen::Matrix3d rb = b.orientation.toRotationMatrix();
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d want = b.position + rb * sp.core.vertices()[k];
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(pts[3 * (8 + k) + c], want[c], 1e-9);
  }
  const auto& links = j[p.contacts];
  EXPECT_EQ(links["n_lines"], 1);
  EXPECT_EQ(links["cell_data"]["contact_type"]["values"][0], 3);
  EXPECT_EQ(links["cell_data"]["n_points"]["values"][0], static_cast<double>(feats.size()));
  EXPECT_NEAR(links["cell_data"]["normal_force"]["values"][0].get<double>(), m.pairs[0].normal_force,
              1e-9 * m.pairs[0].normal_force);
}

TEST(Vtk, CollectionAndBadFramesAreRefused) {
  const std::string c = vis::pvd({{0, "a.vtp"}, {2, "b.vtp"}});
  EXPECT_NE(c.find("type=\"Collection\""), std::string::npos);
  EXPECT_NE(c.find("timestep=\"2\" group=\"\" part=\"0\" file=\"b.vtp\""), std::string::npos);

  vis::ParticleFrame f;
  f.positions = {{0, 0, 0}, {1, 1, 1}};
  EXPECT_THROW(vis::particles_vtp(f), ConfigError);  // neither radii nor shapes
  f.radii = {0.5};
  EXPECT_THROW(vis::particles_vtp(f), ConfigError);  // one radius for two particles
  f.radii = {0.5, -1};
  EXPECT_THROW(vis::particles_vtp(f), ConfigError);
  f.radii = {0.5, 0.5};
  f.velocities = {{0, 0, 0}};
  EXPECT_THROW(vis::particles_vtp(f), ConfigError);
  f.velocities.clear();
  vis::VtkOptions bad;
  bad.precision = 2;
  EXPECT_THROW(vis::particles_vtp(f, bad), ConfigError);
  EXPECT_NO_THROW(vis::particles_vtp(f));

  // A microstructure of another network.
  Spheres s;
  const ContactNetwork net = io::sphere_network(s.cell, s.x, s.r, {});
  Microstructure m = analyze(net);
  m.pairs.push_back({0, 2, PairType::Simple, 1, Eigen::Vector3d::UnitX(), 1.0});
  EXPECT_THROW(vis::contacts_vtp(net, m), ConfigError);
}
