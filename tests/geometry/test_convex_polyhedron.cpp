#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "polyelastic/common/error.hpp"
#include "polyelastic/geometry/convex_polyhedron.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;
using Eigen::Matrix3d;
using Eigen::Vector3d;

namespace {

const std::string kShapes = std::string(POLYELASTIC_SOURCE_DIR) + "/data/shapes";
const double kPhi = (1 + std::sqrt(5.0)) / 2;

std::map<int, int> face_sizes(const ConvexPolyhedron& p) {
  std::map<int, int> m;
  for (const auto& f : p.faces()) ++m[static_cast<int>(f.v.size())];
  return m;
}

std::string write_temp(const std::string& name, const std::string& text) {
  // In a folder of this process: the file's stem is the shape's name.
  static const std::string dir = [] {
    const std::string d = polyelastic::test::temp_path("convex_polyhedron_", "shapes");
    std::filesystem::create_directories(d);
    return d;
  }();
  const std::string path = dir + "/" + name;
  std::ofstream(path) << text;
  return path;
}

// Expects an InputError naming the file and the line, with a message part.
void expect_input_error(const std::string& path, std::size_t line, const std::string& part) {
  try {
    read_shape_file(path);
    FAIL() << "no error for " << path;
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

// Regular solids: file name, V, E, F, face size, edge length in the file,
// volume / a^3 and the isotropic moment I / (M a^2) in closed form.
struct Regular {
  const char* name;
  int nv, ne, nf, sides;
  double edge, vol_a3, inertia_ma2;
};

const Regular kRegular[] = {
    {"tetrahedron", 4, 6, 4, 3, 2 * std::sqrt(2.0), 1 / (6 * std::sqrt(2.0)), 1.0 / 20},
    {"cube", 8, 12, 6, 4, 2.0, 1.0, 1.0 / 6},
    {"octahedron", 6, 12, 8, 3, std::sqrt(2.0), std::sqrt(2.0) / 3, 1.0 / 10},
    {"dodecahedron", 20, 30, 12, 5, 2 / kPhi, (15 + 7 * std::sqrt(5.0)) / 4, (95 + 39 * std::sqrt(5.0)) / 300},
    {"icosahedron", 12, 30, 20, 3, 2.0, 5 * (3 + std::sqrt(5.0)) / 12, kPhi * kPhi / 10},
};

}  // namespace

TEST(ConvexPolyhedron, RegularSolidsTopologyAndMassAgainstClosedForms) {
  for (const auto& r : kRegular) {
    SCOPED_TRACE(r.name);
    const ConvexPolyhedron p = shape_by_name(r.name, kShapes);
    EXPECT_EQ(p.name(), r.name);
    EXPECT_EQ(p.n_vertices(), r.nv);
    EXPECT_EQ(p.n_edges(), r.ne);
    EXPECT_EQ(p.n_faces(), r.nf);
    EXPECT_EQ(face_sizes(p), (std::map<int, int>{{r.sides, r.nf}}));
    for (const auto& e : p.edges())
      EXPECT_NEAR((p.vertices()[e.v[0]] - p.vertices()[e.v[1]]).norm(), r.edge, 1e-12);
    const double V = r.vol_a3 * std::pow(r.edge, 3);
    EXPECT_NEAR(p.volume(), V, 1e-12 * V);
    EXPECT_LT(p.centroid().norm(), 1e-14);
    const Matrix3d Iexp = r.inertia_ma2 * V * r.edge * r.edge * Matrix3d::Identity();
    EXPECT_LT((p.inertia() - Iexp).norm(), 1e-12 * Iexp.norm()) << p.inertia();
    // Faces: outward unit normals, every vertex of a face on its plane, every
    // other vertex behind it; the loop is counter-clockwise seen from outside.
    for (const auto& f : p.faces()) {
      EXPECT_NEAR(f.normal.norm(), 1, 1e-14);
      for (int v = 0; v < p.n_vertices(); ++v) EXPECT_LE(f.normal.dot(p.vertices()[v]) - f.offset, 1e-12);
      for (int v : f.v) EXPECT_NEAR(f.normal.dot(p.vertices()[v]), f.offset, 1e-12);
      const Vector3d a = p.vertices()[f.v[0]], b = p.vertices()[f.v[1]], c = p.vertices()[f.v[2]];
      EXPECT_GT((b - a).cross(c - b).dot(f.normal), 0);
    }
    // Each edge joins two faces, v0 -> v1 counter-clockwise in f[0].
    for (int k = 0; k < p.n_edges(); ++k) {
      const auto& e = p.edges()[k];
      ASSERT_GE(e.f[1], 0);
      EXPECT_NE(e.f[0], e.f[1]);
      const auto& f0 = p.faces()[e.f[0]].v;
      const auto it = std::find(f0.begin(), f0.end(), e.v[0]);
      ASSERT_NE(it, f0.end());
      EXPECT_EQ(*(std::next(it) == f0.end() ? f0.begin() : std::next(it)), e.v[1]);
    }
  }
}

TEST(ConvexPolyhedron, NormalizedHasUnitDiameterCentroidAtOriginPrincipalAxes) {
  for (const auto& r : kRegular) {
    SCOPED_TRACE(r.name);
    const ConvexPolyhedron p = shape_by_name(r.name, kShapes);
    const ConvexPolyhedron n = p.normalized();
    EXPECT_NEAR(n.equal_volume_diameter(), 1.0, 1e-13);
    EXPECT_NEAR(n.volume(), M_PI / 6, 1e-13);
    EXPECT_LT(n.centroid().norm(), 1e-14);
    // Isotropic inertia: the file axes are kept (no arbitrary rotation).
    for (int v = 0; v < p.n_vertices(); ++v)
      EXPECT_LT((n.vertices()[v] - p.vertices()[v] / p.equal_volume_diameter()).norm(), 1e-14);
    EXPECT_NEAR(n.circumradius(), p.circumradius() / p.equal_volume_diameter(), 1e-14);
  }
  // Cube of edge 2: circumradius sqrt(3) and d = (48/pi)^(1/3).
  const auto cube = shape_by_name("cube", kShapes);
  EXPECT_NEAR(cube.circumradius(), std::sqrt(3.0), 1e-14);
  EXPECT_NEAR(cube.equal_volume_diameter(), std::cbrt(48 / M_PI), 1e-14);
  EXPECT_NEAR(cube.surface_area(), 24, 1e-13);
  EXPECT_NEAR(cube.mean_width_term(), 12 * 2 * (M_PI / 2) / 2, 1e-13);
}

TEST(ConvexPolyhedron, BoxInPrincipalAxesAfterRotationAndShift) {
  // A 1 x 2 x 3 box, rotated and shifted: normalized() brings it back to its
  // principal axes (moments ascending: longest axis first) with the analytic moments.
  const Matrix3d Q = Eigen::AngleAxisd(0.7, Vector3d(1, 2, -0.5).normalized()).toRotationMatrix();
  const Vector3d shift(3, -1, 2);
  std::vector<Vector3d> pts;
  for (int i = 0; i < 8; ++i)
    pts.push_back(Q * Vector3d((i & 1 ? 0.5 : -0.5), (i & 2 ? 1 : -1), (i & 4 ? 1.5 : -1.5)) + shift);
  const auto box = ConvexPolyhedron::from_points(pts);
  EXPECT_EQ(box.n_faces(), 6);
  EXPECT_NEAR(box.volume(), 6, 1e-12);
  EXPECT_LT((box.centroid() - shift).norm(), 1e-12);
  const double M = 6;
  const Vector3d moments(M / 12 * (4 + 9), M / 12 * (1 + 9), M / 12 * (1 + 4));  // about x, y, z of the box
  const Vector3d want(moments[2], moments[1], moments[0]);                       // ascending
  EXPECT_LT((box.mass().principal_moments - want).norm(), 1e-12);
  const auto n = box.normalized();
  const double d = box.equal_volume_diameter();
  const Matrix3d In = n.inertia();
  EXPECT_LT((In - Matrix3d(want.asDiagonal()) / std::pow(d, 5)).norm(), 1e-12);
  EXPECT_NEAR(n.equal_volume_diameter(), 1, 1e-13);
  EXPECT_NEAR(n.mass().principal_axes.determinant(), 1, 1e-12);
}

TEST(ConvexPolyhedron, HullOfRandomPointsOnSphereAndInBox) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g;
  std::vector<Vector3d> sphere;
  for (int i = 0; i < 200; ++i) sphere.push_back(Vector3d(g(rng), g(rng), g(rng)).normalized());
  const auto hs = ConvexPolyhedron::from_points(sphere);
  EXPECT_EQ(hs.n_vertices(), 200);  // every point on a sphere is a vertex
  EXPECT_EQ(hs.n_vertices() - hs.n_edges() + hs.n_faces(), 2);
  for (const auto& f : hs.faces())
    for (const auto& x : sphere) EXPECT_LE(f.normal.dot(x) - f.offset, 1e-9);
  EXPECT_LT(hs.volume(), 4 * M_PI / 3);
  EXPECT_GT(hs.volume(), 0.9 * 4 * M_PI / 3);

  // Box corners plus points inside, on faces and on edges: the hull is the box.
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Vector3d> pts;
  for (int i = 0; i < 300; ++i) pts.push_back(Vector3d(u(rng), u(rng), u(rng)));
  for (int i = 0; i < 50; ++i) pts.push_back(Vector3d(1, u(rng), u(rng)));       // on a face
  for (int i = 0; i < 50; ++i) pts.push_back(Vector3d(-1, -1, u(rng)));          // on an edge
  for (int i = 0; i < 8; ++i) pts.push_back(Vector3d(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1));
  const auto hb = ConvexPolyhedron::from_points(pts);
  EXPECT_EQ(hb.n_vertices(), 8);
  EXPECT_EQ(hb.n_faces(), 6);
  EXPECT_EQ(face_sizes(hb), (std::map<int, int>{{4, 6}}));
  EXPECT_NEAR(hb.volume(), 8, 1e-12);
}

TEST(ConvexPolyhedron, GivenFacesAreValidatedAndMerged) {
  // Cube with faces given as 12 triangles in mixed orientation: merged to 6 squares.
  const std::string path = write_temp("cube_tri.txt",
                                      "# cube, triangulated faces\n"
                                      "-1 -1 -1\n1 -1 -1\n1 1 -1\n-1 1 -1\n-1 -1 1\n1 -1 1\n1 1 1\n-1 1 1\n"
                                      "f 0 1 2\nf 0 2 3\nf 4 6 5\nf 4 7 6\nf 0 4 5\nf 0 5 1\n"
                                      "f 1 5 6\nf 1 6 2\nf 2 6 7\nf 2 7 3\nf 3 7 4\nf 3 4 0\n");
  // Orientation of every given face is fixed outward, so flip half of them.
  const auto p = read_shape_file(path);
  EXPECT_EQ(p.n_faces(), 6);
  EXPECT_EQ(p.n_edges(), 12);
  EXPECT_NEAR(p.volume(), 8, 1e-12);
  EXPECT_EQ(p.name(), "cube_tri");
}

TEST(ConvexPolyhedron, BadShapeFilesNameFileAndLine) {
  try {
    read_shape_file("/nonexistent/shape.txt");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos);
  }
  expect_input_error(write_temp("three.txt", "0 0 0\n1 0 0\n0 1 0\n"), 0, "at least 4 points");
  expect_input_error(write_temp("flat.txt", "# flat\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n2 3 0\n"), 0, "coplanar");
  expect_input_error(write_temp("line.txt", "0 0 0\n1 1 1\n2 2 2\n3 3 3\n"), 0, "collinear");
  expect_input_error(write_temp("dup.txt", "0 0 0\n1 0 0\n0 1 0\n# again\n1 0 0\n0 0 1\n"), 5, "duplicate point");
  expect_input_error(write_temp("num.txt", "0 0 0\n1 0 x\n"), 2, "vertex coordinate");
  expect_input_error(write_temp("cols.txt", "0 0 0\n1 0\n"), 2, "expected a vertex");
  expect_input_error(write_temp("inner.txt", "0 0 0\n1 0 0\n0 1 0\n0 0 1\n0.1 0.1 0.1\n"), 5,
                     "not a vertex");
  expect_input_error(write_temp("range.txt", "0 0 0\n1 0 0\n0 1 0\n0 0 1\nf 0 1 2\nf 0 1 7\n"), 6,
                     "out of range");
  expect_input_error(write_temp("open.txt", "0 0 0\n1 0 0\n0 1 0\n0 0 1\nf 0 2 1\nf 0 1 3\nf 0 3 2\n"), 6,
                     "not closed");
  // Octahedron with the top vertex pushed inside: a dent, given as faces.
  expect_input_error(write_temp("dent.txt",
                                "1 0 0\n0 1 0\n-1 0 0\n0 -1 0\n0 0 -1\n0 0 -0.5\n"
                                "f 0 1 5\nf 1 2 5\nf 2 3 5\nf 3 0 5\nf 1 0 4\nf 2 1 4\nf 3 2 4\nf 0 3 4\n"),
                     7, "not convex");
  try {
    shape_by_name("rhombicosidodecahedron", kShapes);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown shape"), std::string::npos);
  }
}
