#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "polyelastic/common/error.hpp"
#include "polyelastic/geometry/polyhedron_contact.hpp"

using namespace polyelastic;
using Eigen::AngleAxisd;
using Eigen::Matrix3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;
using FT = FeatureType;

namespace {

const std::string kShapes = std::string(POLYELASTIC_SOURCE_DIR) + "/data/shapes";

// Cube of edge 2 centred at the origin with r = 0.1 added (core = the file's cube),
// so that the analytic positions below are simple numbers.
const double kR = 0.1;
const double kDelta = 0.01;          // overlap imposed in every configuration
const double kGap = 2 * kR - kDelta;  // core distance

const SpheroPolyhedron& cube() {
  static const SpheroPolyhedron c = make_sphero_polyhedron(shape_by_name("cube", kShapes), kR, SpheroSizing::AddRadius);
  return c;
}

Pose pose(const Vector3d& x, const Quaterniond& q = Quaterniond::Identity()) {
  Pose p;
  p.position = x;
  p.orientation = q;
  return p;
}

std::vector<ContactFeature> contacts(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b,
                                     const Pose& pb) {
  std::vector<ContactFeature> out;
  const ContactSummary s = polyhedron_contacts(a, pa, b, pb, out);
  EXPECT_FALSE(s.cores_intersect);
  EXPECT_EQ(s.n_points, static_cast<int>(out.size()));
  std::sort(out.begin(), out.end(), [](const auto& x, const auto& y) { return x.id.key() < y.id.key(); });
  return out;
}

int count(const std::vector<ContactFeature>& c, FT ta, FT tb) {
  return static_cast<int>(std::count_if(c.begin(), c.end(), [&](const auto& x) {
    return x.id.type_a == ta && x.id.type_b == tb;
  }));
}

// Rank of the spread of the contact points: 0 one point, 1 a line, 2 a plane.
int spread_rank(const std::vector<ContactFeature>& c) {
  if (c.size() < 2) return 0;
  Vector3d mean = Vector3d::Zero();
  for (const auto& x : c) mean += x.point;
  mean /= static_cast<double>(c.size());
  Eigen::MatrixXd X(c.size(), 3);
  for (std::size_t k = 0; k < c.size(); ++k) X.row(k) = (c[k].point - mean).transpose();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(X);
  int r = 0;
  for (int k = 0; k < 3; ++k) r += svd.singularValues()[k] > 1e-9;
  return r;
}

// Every point: the expected normal, overlap, lever arms consistent with the point.
void expect_common(const std::vector<ContactFeature>& c, const Vector3d& normal, const Pose& pa, const Pose& pb) {
  for (const auto& x : c) {
    EXPECT_LT((x.normal - normal).norm(), 1e-12) << x.normal.transpose();
    EXPECT_NEAR(x.overlap, kDelta, 1e-12);
    EXPECT_NEAR(x.distance, kGap, 1e-12);
    EXPECT_LT((x.lever_a - (x.point - pa.position)).norm(), 1e-12);
    EXPECT_LT((x.lever_b - (x.point - pb.position)).norm(), 1e-12);
  }
}

// contacts(B, A) = contacts(A, B) with ids swapped and normals flipped, and
// the pruned search equals the all-features one.
void expect_symmetric_and_complete(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b,
                                   const Pose& pb) {
  const auto ab = contacts(a, pa, b, pb);
  auto ba = contacts(b, pb, a, pa);
  ASSERT_EQ(ab.size(), ba.size());
  for (auto& x : ba) x.id = x.id.swapped();
  std::sort(ba.begin(), ba.end(), [](const auto& x, const auto& y) { return x.id.key() < y.id.key(); });
  for (std::size_t k = 0; k < ab.size(); ++k) {
    EXPECT_EQ(ab[k].id, ba[k].id);
    EXPECT_LT((ab[k].point - ba[k].point).norm(), 1e-10);
    EXPECT_LT((ab[k].normal + ba[k].normal).norm(), 1e-10);
    EXPECT_NEAR(ab[k].overlap, ba[k].overlap, 1e-10);
    EXPECT_LT((ab[k].lever_a - ba[k].lever_b).norm(), 1e-10);
  }
  std::vector<ContactFeature> all;
  polyhedron_contacts_all_features(a, pa, b, pb, all);
  std::sort(all.begin(), all.end(), [](const auto& x, const auto& y) { return x.id.key() < y.id.key(); });
  ASSERT_EQ(all.size(), ab.size());
  for (std::size_t k = 0; k < ab.size(); ++k) {
    EXPECT_EQ(all[k].id, ab[k].id);
    EXPECT_LT((all[k].point - ab[k].point).norm(), 1e-12);
  }
}

// The same configuration moved rigidly by (Q, T) gives the same ids, with
// points, normals and lever arms transformed.
void expect_frame_invariant(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b, const Pose& pb) {
  const auto ref = contacts(a, pa, b, pb);
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  for (int trial = 0; trial < 5; ++trial) {
    const Quaterniond Q = Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
    const Vector3d T(10 * g(rng), 10 * g(rng), 10 * g(rng));
    const auto c = contacts(a, pose(Q * pa.position + T, Q * pa.orientation), b,
                            pose(Q * pb.position + T, Q * pb.orientation));
    ASSERT_EQ(c.size(), ref.size());
    for (std::size_t k = 0; k < c.size(); ++k) {
      EXPECT_EQ(c[k].id, ref[k].id);
      EXPECT_LT((c[k].point - (Q * ref[k].point + T)).norm(), 1e-10);
      EXPECT_LT((c[k].normal - Q * ref[k].normal).norm(), 1e-10);
      EXPECT_LT((c[k].lever_a - Q * ref[k].lever_a).norm(), 1e-10);
      EXPECT_NEAR(c[k].overlap, ref[k].overlap, 1e-10);
    }
  }
}

void expect_all_properties(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b, const Pose& pb) {
  expect_symmetric_and_complete(a, pa, b, pb);
  expect_frame_invariant(a, pa, b, pb);
}

const double kS2 = std::sqrt(2.0), kS3 = std::sqrt(3.0);

}  // namespace

TEST(SpheroPolyhedron, SteinerVolumeAndVolumePreservingCore) {
  const auto c = shape_by_name("cube", kShapes);
  const double r = 0.3;
  // Rounded cube of edge a: a^3 + 6 a^2 r + 3 pi a r^2 + 4 pi r^3 / 3.
  EXPECT_NEAR(sphero_volume(c, r), 8 + 24 * r + 6 * M_PI * r * r + 4 * M_PI / 3 * r * r * r, 1e-12);
  for (const char* name : {"dodecahedron", "icosahedron", "tetrahedron"}) {
    const auto n = shape_by_name(name, kShapes).normalized();
    const auto sp = make_sphero_polyhedron(n, 0.05);
    EXPECT_NEAR(sp.volume, M_PI / 6, 1e-12) << name;  // d = 1 kept
    EXPECT_LT(sp.core_scale, 1);
    EXPECT_NEAR(sp.core.volume(), std::pow(sp.core_scale, 3) * n.volume(), 1e-12);
    EXPECT_NEAR(sp.bounding_radius, sp.core_scale * n.circumradius() + 0.05, 1e-12);
  }
  EXPECT_THROW(make_sphero_polyhedron(c, -1), ConfigError);
  EXPECT_THROW(make_sphero_polyhedron(c.normalized(), 0.6), ConfigError);
}

TEST(PolyhedronContact, AlignedFacesGiveFourCornerPoints) {
  // Equal squares exactly on top of each other: every corner is a vertex
  // above a vertex, and the V-F, F-V, E-E candidates there all reduce to one
  // V-V pair (the degenerate rule), so 4 points, not 8 and not 0.
  const Pose pa = pose({0, 0, 0}), pb = pose({0, 0, 2 + kGap});
  const auto c = contacts(cube(), pa, cube(), pb);
  ASSERT_EQ(c.size(), 4u);
  EXPECT_EQ(count(c, FT::Vertex, FT::Vertex), 4);
  expect_common(c, Vector3d::UnitZ(), pa, pb);
  for (const auto& x : c) {
    EXPECT_NEAR(std::abs(x.point.x()), 1, 1e-12);
    EXPECT_NEAR(std::abs(x.point.y()), 1, 1e-12);
    EXPECT_NEAR(x.point.z(), 1 + kGap / 2, 1e-12);
  }
  EXPECT_EQ(spread_rank(c), 2);  // triple
  expect_all_properties(cube(), pa, cube(), pb);
}

TEST(PolyhedronContact, OffsetFacesGiveTheContactPolygonCorners) {
  // B shifted by (0.5, 0.3): the overlap of the faces is [-0.5, 1] x [-0.7, 1];
  // its corners are a vertex of A on B's face (1, 1), a vertex of B on A's face
  // (-0.5, -0.7), and two edge crossings (1, -0.7) and (-0.5, 1).
  const Pose pa = pose({0, 0, 0}), pb = pose({0.5, 0.3, 2 + kGap});
  const auto c = contacts(cube(), pa, cube(), pb);
  ASSERT_EQ(c.size(), 4u);
  EXPECT_EQ(count(c, FT::Vertex, FT::Face), 1);
  EXPECT_EQ(count(c, FT::Face, FT::Vertex), 1);
  EXPECT_EQ(count(c, FT::Edge, FT::Edge), 2);
  expect_common(c, Vector3d::UnitZ(), pa, pb);
  std::vector<Eigen::Vector2d> want = {{1, 1}, {-0.5, -0.7}, {1, -0.7}, {-0.5, 1}};
  for (const auto& w : want) {
    const auto it = std::find_if(c.begin(), c.end(), [&](const ContactFeature& x) { return (x.point.head<2>() - w).norm() < 1e-12; });
    EXPECT_NE(it, c.end()) << w.transpose();
  }
  for (const auto& x : c) {
    EXPECT_NEAR(x.point.z(), 1 + kGap / 2, 1e-12);
    if (x.id.type_a == FT::Vertex) {
      EXPECT_LT((x.point.head<2>() - Eigen::Vector2d(1, 1)).norm(), 1e-12);
    }
  }
  EXPECT_EQ(spread_rank(c), 2);
  expect_all_properties(cube(), pa, cube(), pb);
}

TEST(PolyhedronContact, RotatedSquareFacesGiveEightEdgeCrossings) {
  // B turned by 45 degrees about z: the faces overlap in a regular octagon
  // whose corners are all edge-edge crossings, at |x| or |y| = 1 and |x|+|y| = sqrt 2.
  const Pose pa = pose({0, 0, 0}), pb = pose({0, 0, 2 + kGap}, Quaterniond(AngleAxisd(M_PI / 4, Vector3d::UnitZ())));
  const auto c = contacts(cube(), pa, cube(), pb);
  ASSERT_EQ(c.size(), 8u);
  EXPECT_EQ(count(c, FT::Edge, FT::Edge), 8);
  expect_common(c, Vector3d::UnitZ(), pa, pb);
  for (const auto& x : c) {
    EXPECT_NEAR(std::max(std::abs(x.point.x()), std::abs(x.point.y())), 1, 1e-12);
    EXPECT_NEAR(std::abs(x.point.x()) + std::abs(x.point.y()), kS2, 1e-12);
  }
  expect_all_properties(cube(), pa, cube(), pb);
}

TEST(PolyhedronContact, EdgeOnFaceGivesTwoCollinearPoints) {
  // A above B, turned 45 degrees about x so that its lowest edge (along x,
  // y = 0) lies on B's top face, shifted by 0.5 in x: the edge end at
  // x = -0.5 is a vertex on the face, and the edge leaves the face across B's
  // edge x = 1 (an edge-edge crossing).
  const Quaterniond q(AngleAxisd(M_PI / 4, Vector3d::UnitX()));
  const Pose pa = pose({0.5, 0, 1 + kS2 + kGap}, q), pb = pose({0, 0, 0});
  const auto c = contacts(cube(), pa, cube(), pb);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(count(c, FT::Vertex, FT::Face), 1);
  EXPECT_EQ(count(c, FT::Edge, FT::Edge), 1);
  expect_common(c, -Vector3d::UnitZ(), pa, pb);
  for (const auto& x : c) {
    EXPECT_NEAR(x.point.y(), 0, 1e-12);
    EXPECT_NEAR(x.point.z(), 1 + kGap / 2, 1e-12);
    EXPECT_NEAR(x.point.x(), x.id.type_a == FT::Vertex ? -0.5 : 1.0, 1e-12);
  }
  EXPECT_EQ(spread_rank(c), 1);  // double
  expect_all_properties(cube(), pa, cube(), pb);
}

TEST(PolyhedronContact, EdgeSpanningTheFaceGivesTwoVertexEdgePoints) {
  // Same edge exactly over the face from x = -1 to 1: its ends lie above B's
  // edges, so they are vertex-edge contacts (neither V-F nor E-E, not both).
  const Quaterniond q(AngleAxisd(M_PI / 4, Vector3d::UnitX()));
  const Pose pa = pose({0, 0, 1 + kS2 + kGap}, q), pb = pose({0, 0, 0});
  const auto c = contacts(cube(), pa, cube(), pb);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(count(c, FT::Vertex, FT::Edge), 2);
  expect_common(c, -Vector3d::UnitZ(), pa, pb);
  for (const auto& x : c) EXPECT_NEAR(std::abs(x.point.x()), 1, 1e-12);
  EXPECT_EQ(spread_rank(c), 1);
  expect_all_properties(cube(), pa, cube(), pb);
}

TEST(PolyhedronContact, VertexOnFaceGivesOnePoint) {
  // A's body diagonal (1,1,1) turned to -z: that vertex points down onto B's face.
  const Quaterniond q = Quaterniond::FromTwoVectors(Vector3d(1, 1, 1), Vector3d(0, 0, -1));
  const Pose pa = pose({0.2, -0.1, 1 + kS3 + kGap}, q), pb = pose({0, 0, 0});
  const auto c = contacts(cube(), pa, cube(), pb);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].id.type_a, FT::Vertex);
  EXPECT_EQ(c[0].id.type_b, FT::Face);
  EXPECT_LT((cube().core.vertices()[c[0].id.index_a] - Vector3d(1, 1, 1)).norm(), 1e-12);
  EXPECT_NEAR(cube().core.faces()[c[0].id.index_b].normal.z(), 1, 1e-12);
  expect_common(c, -Vector3d::UnitZ(), pa, pb);
  EXPECT_LT((c[0].point - Vector3d(0.2, -0.1, 1 + kGap / 2)).norm(), 1e-12);
  EXPECT_LT((c[0].lever_a - Vector3d(0, 0, -kS3 - kGap / 2)).norm(), 1e-12);
  expect_all_properties(cube(), pa, cube(), pb);
}

TEST(PolyhedronContact, CrossedEdgesGiveOneEdgeEdgePoint) {
  // A's top edge along y (x = 0, z = sqrt 2) under B's bottom edge along x
  // (y = -0.2, z = sqrt 2 + gap): closest points (0, -0.2, sqrt 2) and (0, -0.2, sqrt 2 + gap).
  const Pose pa = pose({0, 0, 0}, Quaterniond(AngleAxisd(M_PI / 4, Vector3d::UnitY())));
  const Pose pb = pose({0.3, -0.2, 2 * kS2 + kGap}, Quaterniond(AngleAxisd(M_PI / 4, Vector3d::UnitX())));
  const auto c = contacts(cube(), pa, cube(), pb);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].id.type_a, FT::Edge);
  EXPECT_EQ(c[0].id.type_b, FT::Edge);
  expect_common(c, Vector3d::UnitZ(), pa, pb);
  EXPECT_LT((c[0].point - Vector3d(0, -0.2, kS2 + kGap / 2)).norm(), 1e-12);
  expect_all_properties(cube(), pa, cube(), pb);
}

TEST(PolyhedronContact, FeatureIdsStableUnderSmallMotions) {
  const Pose pa = pose({0, 0, 0}), pb = pose({0.5, 0.3, 2 + kGap});
  const auto ref = contacts(cube(), pa, cube(), pb);
  std::mt19937 rng(11);
  std::normal_distribution<double> g;
  for (int trial = 0; trial < 20; ++trial) {
    const Vector3d dx = 1e-4 * Vector3d(g(rng), g(rng), g(rng));
    const Quaterniond dq(AngleAxisd(1e-4 * std::abs(g(rng)), Vector3d(g(rng), g(rng), g(rng)).normalized()));
    const auto c = contacts(cube(), pa, cube(), pose(pb.position + dx, dq));
    ASSERT_EQ(c.size(), ref.size());
    for (std::size_t k = 0; k < c.size(); ++k) {
      EXPECT_EQ(c[k].id, ref[k].id);
      EXPECT_LT((c[k].point - ref[k].point).norm(), 1e-3);
    }
  }
}

TEST(PolyhedronContact, SeparatedPairsAreRejectedAndCacheWorks) {
  const Pose pa = pose({0, 0, 0});
  std::vector<ContactFeature> out;
  // Gap just above 2 r: no contact, rejected by GJK (bounding spheres overlap).
  const Pose pb = pose({0.5, 0.3, 2 + 2 * kR + 1e-6});
  SeparationCache cache;
  auto s = polyhedron_contacts(cube(), pa, cube(), pb, out, &cache);
  EXPECT_TRUE(out.empty());
  EXPECT_EQ(s.stage, ContactStage::Gjk);
  EXPECT_GE(s.core_distance, 2 * kR);
  EXPECT_NEAR(cache.axis.z(), 1, 1e-9);
  s = polyhedron_contacts(cube(), pa, cube(), pb, out, &cache);
  EXPECT_EQ(s.stage, ContactStage::CachedAxis);
  EXPECT_TRUE(out.empty());
  s = polyhedron_contacts(cube(), pa, cube(), pose({0, 0, 10}), out, &cache);
  EXPECT_EQ(s.stage, ContactStage::BoundingSphere);
  // Back in contact: the stale cache axis does not reject it.
  s = polyhedron_contacts(cube(), pa, cube(), pose({0.5, 0.3, 2 + kGap}), out, &cache);
  EXPECT_EQ(s.stage, ContactStage::Features);
  EXPECT_EQ(out.size(), 4u);
  EXPECT_NEAR(s.core_distance, kGap, 1e-12);
  EXPECT_NEAR(core_distance(cube(), pa, cube(), pose({0.5, 0.3, 2 + kGap})), kGap, 1e-12);
}

namespace {

// Brute-force core distance: vertex-face projections and all segment pairs.
double brute_distance(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b, const Pose& pb) {
  auto world = [](const SpheroPolyhedron& s, const Pose& p) {
    std::vector<Vector3d> v;
    for (const auto& x : s.core.vertices()) v.push_back(p.orientation * x + p.position);
    return v;
  };
  const auto va = world(a, pa), vb = world(b, pb);
  double best = 1e300;
  auto seg_point = [](const Vector3d& x, const Vector3d& p, const Vector3d& q) {
    const double t = std::clamp((x - p).dot(q - p) / (q - p).squaredNorm(), 0.0, 1.0);
    return (p + t * (q - p) - x).norm();
  };
  auto seg_seg = [&](const Vector3d& p0, const Vector3d& p1, const Vector3d& q0, const Vector3d& q1) {
    // Dense sampling refined by point-segment distances (independent of the library's formula).
    double d = std::min({seg_point(p0, q0, q1), seg_point(p1, q0, q1), seg_point(q0, p0, p1), seg_point(q1, p0, p1)});
    const Vector3d u = p1 - p0, v = q1 - q0, w = p0 - q0;
    const double A = u.dot(u), B = u.dot(v), C = v.dot(v), D = u.dot(w), E = v.dot(w), den = A * C - B * B;
    if (den > 1e-14 * A * C) {
      const double s = (B * E - C * D) / den, t = (A * E - B * D) / den;
      if (s > 0 && s < 1 && t > 0 && t < 1) d = std::min(d, (p0 + s * u - q0 - t * v).norm());
    }
    return d;
  };
  for (const auto& ea : a.core.edges())
    for (const auto& eb : b.core.edges()) best = std::min(best, seg_seg(va[ea.v[0]], va[ea.v[1]], vb[eb.v[0]], vb[eb.v[1]]));
  auto vf = [&](const std::vector<Vector3d>& v, const SpheroPolyhedron& o, const Pose& po) {
    for (const auto& x : v) {
      const Vector3d xb = po.orientation.inverse() * (x - po.position);
      for (const auto& f : o.core.faces()) {
        const double s = f.normal.dot(xb) - f.offset;
        if (s < 0) continue;
        bool in = true;
        for (std::size_t k = 0; k < f.side_normal.size(); ++k) in = in && f.side_normal[k].dot(xb) <= f.side_offset[k];
        if (in) best = std::min(best, s);
      }
    }
  };
  vf(va, b, pb);
  vf(vb, a, pa);
  return best;
}

}  // namespace

TEST(PolyhedronContact, RandomDodecahedronIcosahedronPairsMatchBruteForce) {
  std::mt19937 rng(2024);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0, 1);
  int touching = 0, multi = 0;
  for (const char* na : {"dodecahedron", "icosahedron"})
    for (const char* nb : {"dodecahedron", "icosahedron"})
      for (double r : {0.02, 0.05}) {
        const auto A = make_sphero_polyhedron(shape_by_name(na, kShapes).normalized(), r);
        const auto B = make_sphero_polyhedron(shape_by_name(nb, kShapes).normalized(), r);
        for (int trial = 0; trial < 150; ++trial) {
          const Pose pa = pose(Vector3d(g(rng), g(rng), g(rng)), Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized());
          const Quaterniond qb = Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
          const Vector3d dir = Vector3d(g(rng), g(rng), g(rng)).normalized();
          // Bisect the centre distance along dir for a core gap in (0, 3 r).
          const double target = 3 * r * u(rng);
          double lo = 0.3, hi = 2.0;
          for (int it = 0; it < 60; ++it) {
            const double mid = 0.5 * (lo + hi);
            (core_distance(A, pa, B, pose(pa.position + mid * dir, qb)) < target ? lo : hi) = mid;
          }
          const Pose pb = pose(pa.position + hi * dir, qb);
          const double bd = brute_distance(A, pa, B, pb);
          std::vector<ContactFeature> c;
          const auto s = polyhedron_contacts(A, pa, B, pb, c);
          ASSERT_FALSE(s.cores_intersect);
          if (bd < 2 * r - 1e-9) {
            ++touching;
            multi += c.size() > 1;
            ASSERT_FALSE(c.empty()) << "lost contact, brute distance " << bd;
            double dmin = 1e300;
            for (const auto& x : c) dmin = std::min(dmin, x.distance);
            EXPECT_NEAR(dmin, bd, 1e-9);
            EXPECT_NEAR(s.core_distance, bd, 1e-9);
          } else if (bd > 2 * r + 1e-9) {
            EXPECT_TRUE(c.empty());
          }
          for (std::size_t i = 0; i < c.size(); ++i) {
            EXPECT_NEAR(c[i].normal.norm(), 1, 1e-12);
            EXPECT_NEAR(c[i].overlap, 2 * r - c[i].distance, 1e-15);
            EXPECT_GT(c[i].overlap, 0);
            for (std::size_t j = 0; j < i; ++j) EXPECT_GT((c[i].point - c[j].point).norm(), 1e-7) << "double point";
          }
          std::vector<ContactFeature> all;
          polyhedron_contacts_all_features(A, pa, B, pb, all);
          ASSERT_EQ(all.size(), c.size());
          for (std::size_t k = 0; k < c.size(); ++k) EXPECT_EQ(all[k].id, c[k].id);
        }
      }
  EXPECT_GT(touching, 600);  // ~2/3 of the 1200 pairs have a gap below 2 r
  std::printf("random pairs: %d touching, %d with more than one point\n", touching, multi);
}

TEST(PolyhedronContact, FaceFaceDodecahedraGiveADecagonOfEdgeCrossings) {
  // The dodecahedron is centrally symmetric and its opposite faces are turned
  // by 36 degrees: B, unrotated, at (2 h + gap) n touches face 0 of A with its
  // opposite face, and two concentric pentagons turned by 36 degrees overlap
  // in a decagon whose 10 corners are edge crossings.
  const auto D = make_sphero_polyhedron(shape_by_name("dodecahedron", kShapes).normalized(), 0.02);
  const PolyFace& f = D.core.faces()[0];
  const double h = f.offset;  // inradius of the core
  const double gap = 0.04 - 0.001;
  const Pose pa = pose({0, 0, 0});
  const Pose pb = pose((2 * h + gap) * f.normal);
  std::vector<ContactFeature> c;
  polyhedron_contacts(D, pa, D, pb, c);
  int ee = 0;
  for (const auto& x : c) {
    EXPECT_LT((x.normal - f.normal).norm(), 1e-9);
    EXPECT_NEAR(x.overlap, 0.001, 1e-9);
    ee += x.id.type_a == FT::Edge && x.id.type_b == FT::Edge;
  }
  EXPECT_EQ(c.size(), 10u);
  EXPECT_EQ(ee, 10);
  expect_symmetric_and_complete(D, pa, D, pb);
}

// The warm start of SeparationCache (touching pairs skip GJK and run the
// feature tests along the cached axis) must give the same points as the
// uncached detection and as the unpruned reference, over slow random motions
// that take pairs in and out of contact (the cache is reset and re-warmed).
TEST(PolyhedronContact, WarmStartedCacheGivesTheSamePointsAsUncached) {
  std::mt19937 rng(77);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0, 1);
  int warm = 0, calls = 0, touching = 0, separations = 0;
  for (const char* na : {"dodecahedron", "icosahedron"})
    for (double r : {0.02, 0.05}) {
      const auto S = make_sphero_polyhedron(shape_by_name(na, kShapes).normalized(), r);
      for (int trial = 0; trial < 8; ++trial) {
        const Pose pa = pose(Vector3d(g(rng), g(rng), g(rng)), Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized());
        Quaterniond qb = Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
        const Vector3d dir = Vector3d(g(rng), g(rng), g(rng)).normalized();
        const double target = 2 * r * u(rng);
        double lo = 0.3, hi = 2.0;
        for (int it = 0; it < 60; ++it) {
          const double mid = 0.5 * (lo + hi);
          (core_distance(S, pa, S, pose(pa.position + mid * dir, qb)) < target ? lo : hi) = mid;
        }
        // Spin and wobble of B, and a slow opening of the gap by up to 3 r and back.
        const Vector3d spin = Vector3d(g(rng), g(rng), g(rng)).normalized();
        Vector3d wobble = Vector3d::Zero();
        SeparationCache cache;
        bool was_touching = false;
        for (int step = 0; step < 200; ++step) {
          qb = (Quaterniond(AngleAxisd(5e-4, spin)) * qb).normalized();
          wobble += 5e-5 * Vector3d(g(rng), g(rng), g(rng));
          const double open = 1.5 * r * (1 - std::cos(2 * M_PI * step / 100.0));
          const Pose pb = pose(pa.position + (hi + open) * dir + wobble, qb);
          std::vector<ContactFeature> cached, plain, all;
          const ContactSummary sc = polyhedron_contacts(S, pa, S, pb, cached, &cache);
          const ContactSummary sp = polyhedron_contacts(S, pa, S, pb, plain);
          polyhedron_contacts_all_features(S, pa, S, pb, all);
          if (sp.cores_intersect) break;  // the rotation drove the cores into each other: end of this walk
          ++calls;
          warm += sc.stage == ContactStage::CachedFeatures;
          EXPECT_EQ(cache.touching, !cached.empty());
          if (was_touching && cached.empty()) ++separations;
          was_touching = !cached.empty();
          touching += !plain.empty();
          ASSERT_EQ(cached.size(), plain.size());
          ASSERT_EQ(all.size(), plain.size());
          EXPECT_EQ(sc.n_points, sp.n_points);
          for (std::size_t k = 0; k < plain.size(); ++k) {
            EXPECT_EQ(cached[k].id, plain[k].id);
            EXPECT_EQ(all[k].id, plain[k].id);
            // The same feature rules on the same vertices: equal to rounding.
            EXPECT_LT((cached[k].point - plain[k].point).norm(), 1e-14);
            EXPECT_LT((cached[k].normal - plain[k].normal).norm(), 1e-14);
            EXPECT_NEAR(cached[k].overlap, plain[k].overlap, 1e-15);
          }
          if (!plain.empty()) {
            EXPECT_NEAR(sc.core_distance, sp.core_distance, 1e-9);
          }
        }
      }
    }
  std::printf("warm start: %d of %d calls, %d touching, %d separations\n", warm, calls, touching, separations);
  EXPECT_GT(calls, 2000);  // few walks end early
  EXPECT_GT(touching, calls / 4);
  EXPECT_GT(warm, touching / 2);  // most touching calls skip GJK
  EXPECT_GT(separations, 10);     // and the cache is exercised through losing contact
}

// Compatibility rows of one pair (frictionless): point c gives
// n.(u_b - u_a) + (r_b x n).theta_b - (r_a x n).theta_a, 12 columns; their rank
// is the number of independent constraints the pair puts on the two bodies.
Eigen::VectorXd pair_singular_values(const std::vector<ContactFeature>& c) {
  Eigen::MatrixXd G(c.size(), 12);
  for (std::size_t k = 0; k < c.size(); ++k) {
    const Vector3d& n = c[k].normal;
    G.block<1, 3>(k, 0) = -n.transpose();
    G.block<1, 3>(k, 3) = -c[k].lever_a.cross(n).transpose();
    G.block<1, 3>(k, 6) = n.transpose();
    G.block<1, 3>(k, 9) = c[k].lever_b.cross(n).transpose();
  }
  return Eigen::JacobiSVD<Eigen::MatrixXd>(G).singularValues();
}

TEST(PolyhedronContact, PairNormalMakesATiltedFaceFaceContactExactlyThreeConstraints) {
  // Two cubes face to face, B twisted by 0.3 rad (so that the contact polygon
  // has edge crossings) and tilted by 4 mrad (a real packing's faces are never
  // exactly parallel). Per-point normals: the E-E points carry e_a x e_b, not a
  // face normal, and the pair holds more than the 3 constraints of a face-face
  // contact (paper Sect. 2); the pair normal gives exactly 3.
  const Quaterniond qb(AngleAxisd(0.004, Vector3d::UnitX()) * AngleAxisd(0.3, Vector3d::UnitZ()));
  const Pose pa = pose({0, 0, 0}), pb = pose({0.1, -0.05, 2 + kGap}, qb);
  std::vector<ContactFeature> c = contacts(cube(), pa, cube(), pb);
  ASSERT_GE(c.size(), 6u);  // the corners of the contact polygon (not coplanar to 1e-9: the faces are tilted)
  EXPECT_GT(count(c, FT::Edge, FT::Edge), 0);
  const Eigen::VectorXd sp = pair_singular_values(c);
  // The three face-face constraints, then at least one more that is small but
  // far from rounding: the extra stiffness of the rounded model.
  EXPECT_GT(sp(2), 0.1 * sp(0));
  EXPECT_GT(sp(3), 1e-6 * sp(0)) << sp.transpose();

  Vector3d weighted = Vector3d::Zero();
  for (const auto& x : c) weighted += x.overlap * x.normal;
  const std::vector<ContactFeature> before = c;
  apply_pair_normal(c);
  ASSERT_EQ(c.size(), before.size());
  for (std::size_t k = 0; k < c.size(); ++k) {
    EXPECT_LT((c[k].normal - weighted.normalized()).norm(), 1e-15);
    EXPECT_NEAR(c[k].normal.norm(), 1, 1e-15);
    // Only the normal changes.
    EXPECT_EQ(c[k].overlap, before[k].overlap);
    EXPECT_EQ((c[k].point - before[k].point).norm(), 0);
    EXPECT_EQ(c[k].id, before[k].id);
  }
  // Close to both face normals (within the tilt).
  EXPECT_LT(std::acos(std::min(1.0, c[0].normal.dot(Vector3d::UnitZ()))), 0.004);
  const Eigen::VectorXd pp = pair_singular_values(c);
  std::printf("tilted face-face, %zu points: singular values 3, 4 / 1 per point %.3g %.3g, per pair %.3g %.3g\n",
              c.size(), sp(2) / sp(0), sp(3) / sp(0), pp(2) / pp(0), pp(3) / pp(0));
  EXPECT_GT(pp(2), 0.1 * pp(0));
  for (int k = 3; k < pp.size(); ++k) EXPECT_LT(pp(k), 1e-12 * pp(0)) << pp.transpose();
}

TEST(PolyhedronContact, PairNormalLeavesSinglePointsAloneAndNamesParse) {
  std::vector<ContactFeature> c(1);
  c[0].normal = Vector3d(0, 0.6, 0.8);
  c[0].overlap = 0.01;
  apply_pair_normal(c);
  EXPECT_EQ((c[0].normal - Vector3d(0, 0.6, 0.8)).norm(), 0);
  // Only the points from `first` on belong to the pair.
  c.push_back(c[0]);
  c.push_back(c[0]);
  c[2].normal = Vector3d(0, 0, 1);
  apply_pair_normal(c, 1);
  EXPECT_EQ((c[0].normal - Vector3d(0, 0.6, 0.8)).norm(), 0);
  EXPECT_LT((c[1].normal - c[2].normal).norm(), 1e-15);
  EXPECT_LT((c[1].normal - Vector3d(0, 0.6, 1.8).normalized()).norm(), 1e-15);

  EXPECT_EQ(parse_contact_normal("point"), ContactNormal::PerPoint);
  EXPECT_EQ(parse_contact_normal("pair"), ContactNormal::PerPair);
  EXPECT_STREQ(contact_normal_name(ContactNormal::PerPair), "pair");
  EXPECT_THROW(parse_contact_normal("mean"), ConfigError);
}

namespace {

// Sum of the pair's point forces k_n w delta n (k_n = 1) and their torque about A's centre.
std::pair<Vector3d, Vector3d> pair_force(const Pose& pa, const Pose& pb, double merge_length) {
  std::vector<ContactFeature> c;
  polyhedron_contacts(cube(), pa, cube(), pb, c);
  apply_point_merge(c, merge_length);
  Vector3d f = Vector3d::Zero(), t = Vector3d::Zero();
  for (const auto& x : c) {
    f += x.weight * x.overlap * x.normal;
    t += x.lever_a.cross(x.weight * x.overlap * x.normal);
  }
  return {f, t};
}

struct Sweep {
  double largest_jump = 0;   // of |F| between neighbouring positions
  double largest_tjump = 0;  // of the torque
  int events = 0;            // positions where the point count changed
};

// B, twisted by 0.3 rad and tilted by 1 mrad, slides along x over A's top face
// so that its corners and edges cross the edge x = 1 of that face one after
// the other: every crossing changes the corner count of the contact polygon.
Sweep slide(double merge_length, double h) {
  const Quaterniond qb(AngleAxisd(0.001, Vector3d::UnitX()) * AngleAxisd(0.3, Vector3d::UnitZ()));
  const Pose pa = pose({0, 0, 0});
  Sweep s;
  std::vector<ContactFeature> c;
  std::size_t last_n = 0;
  std::pair<Vector3d, Vector3d> last{Vector3d::Zero(), Vector3d::Zero()};
  for (int k = 0;; ++k) {
    const double x = 0.2 + k * h;
    if (x > 2.0) break;
    const Pose pb = pose({x, 0.15, 2 + kGap}, qb);
    c.clear();
    polyhedron_contacts(cube(), pa, cube(), pb, c);
    const auto ft = pair_force(pa, pb, merge_length);
    if (k > 0) {
      s.largest_jump = std::max(s.largest_jump, (ft.first - last.first).norm());
      s.largest_tjump = std::max(s.largest_tjump, (ft.second - last.second).norm());
      s.events += c.size() != last_n;
    }
    last = ft;
    last_n = c.size();
  }
  return s;
}

}  // namespace

TEST(PolyhedronContact, PointMergeWeighsCoincidentPointsAndLeavesDistantOnesAlone) {
  std::vector<ContactFeature> c(4);
  c[0].point = Vector3d(0, 0, 0);
  c[1].point = Vector3d(0, 0, 0);      // coincident with 0
  c[2].point = Vector3d(0.025, 0, 0);  // at half the merge length from 0 and 1
  c[3].point = Vector3d(1, 0, 0);      // far from all
  for (auto& x : c) x.overlap = 1e-3;
  std::vector<ContactFeature> none = c;
  apply_point_merge(none, 0);
  for (const auto& x : none) EXPECT_EQ(x.weight, 1);
  apply_point_merge(c, 0.05);
  const double k = (1 - 0.25) * (1 - 0.25);  // K(1/2)
  EXPECT_DOUBLE_EQ(c[0].weight, 1 / (2 + k));
  EXPECT_DOUBLE_EQ(c[1].weight, 1 / (2 + k));
  EXPECT_DOUBLE_EQ(c[2].weight, 1 / (1 + 2 * k));
  EXPECT_EQ(c[3].weight, 1);
  // Unequal overlaps: shares by delta^2, so a shallow point beside a deep one
  // takes little of the spring (here 1/10 of the overlap: 1/101 of the share).
  std::vector<ContactFeature> u(2);
  u[0].overlap = 1e-3;
  u[1].overlap = 1e-4;
  apply_point_merge(u, 0.05);
  EXPECT_DOUBLE_EQ(u[0].weight, 1 / 1.01);
  EXPECT_DOUBLE_EQ(u[1].weight, 0.01 / 1.01);
  // A point at the boundary of its rule (margin 0) has no share yet; half a merge
  // length inside it, smoothstep(1/2) = 1/2 of its energy share. Alone it keeps w = 1.
  u[1].overlap = 1e-3;
  u[1].margin = 0;
  apply_point_merge(u, 0.05);
  EXPECT_EQ(u[0].weight, 1);
  EXPECT_EQ(u[1].weight, 0);
  u[1].margin = 0.025;
  apply_point_merge(u, 0.05);
  EXPECT_DOUBLE_EQ(u[0].weight, 1 / 1.5);
  EXPECT_DOUBLE_EQ(u[1].weight, 0.5 / 1.5);
  std::vector<ContactFeature> alone(2);
  alone[0].overlap = alone[1].overlap = 1e-3;
  alone[0].margin = 0.01;
  alone[1].point = Vector3d(1, 0, 0);
  apply_point_merge(alone, 0.05);
  EXPECT_EQ(alone[0].weight, 1);
  // Only the points from `first` on are the pair's.
  std::vector<ContactFeature> d(3);
  for (auto& x : d) x.overlap = 1e-3;
  apply_point_merge(d, 0.05, 1);
  EXPECT_EQ(d[0].weight, 1);
  EXPECT_DOUBLE_EQ(d[1].weight, 0.5);
  EXPECT_DOUBLE_EQ(d[2].weight, 0.5);
  // One point alone is never weighed; points without overlap (none come from
  // the detection) stay finite.
  std::vector<ContactFeature> one(1);
  apply_point_merge(one, 0.05);
  EXPECT_EQ(one[0].weight, 1);
  std::vector<ContactFeature> zero(2);
  apply_point_merge(zero, 0.05);
  EXPECT_DOUBLE_EQ(zero[0].weight, 0.5);
}

TEST(PolyhedronContact, PointMergeMakesTheForceContinuousAcrossCornerCrossings) {
  // With one spring per point the pair's force jumps by k_n delta at every
  // crossing (a corner born or lost where another corner is); with the merge
  // it changes by O(h) between neighbouring positions, up to the overlap
  // differences that the 1 mrad tilt gives coincident points.
  const Sweep raw = slide(0, 1e-4), raw_fine = slide(0, 1e-5);
  const Sweep merged = slide(0.05, 1e-4), merged_fine = slide(0.05, 1e-5);
  std::printf("[ merge ] slide over an edge, %d point-count changes: largest force jump between positions "
              "h = 1e-4 / 1e-5 apart: one spring per point %.3e / %.3e, merged within 0.05 %.3e / %.3e "
              "(delta = %.2g); torque %.3e / %.3e, merged %.3e / %.3e\n",
              raw.events, raw.largest_jump, raw_fine.largest_jump, merged.largest_jump, merged_fine.largest_jump,
              kDelta, raw.largest_tjump, raw_fine.largest_tjump, merged.largest_tjump, merged_fine.largest_tjump);
  EXPECT_GE(raw.events, 4);
  EXPECT_EQ(merged.events, raw.events);  // the points are the same, only their weights differ
  // Without the merge: a whole spring at once, whatever the resolution.
  EXPECT_GT(raw_fine.largest_jump, 0.5 * kDelta);
  // With it: the jump shrinks with the step, far below a spring.
  EXPECT_LT(merged_fine.largest_jump, 0.05 * kDelta);
  EXPECT_LT(merged_fine.largest_jump, 0.5 * merged.largest_jump);
}

namespace {

// Sphero-cube of edge 2 with a small rounding, r = 0.02 (R = 0.04 for the pair),
// as in the packings (r_s = 0.02 d): then the partners below lie within 0.05 of
// each other.
const SpheroPolyhedron& sharp_cube() {
  static const SpheroPolyhedron c =
      make_sphero_polyhedron(shape_by_name("cube", kShapes), 0.02, SpheroSizing::AddRadius);
  return c;
}

struct Birth {
  std::size_t points_before = 0, points_after = 0;
  int events = 0;  // positions where the point set changed
  double overlap_vf = 0, overlap_ee = 0;  // at the birth
  double distance = 0;                     // between the two points at the birth
  // Largest |dF| between positions h apart: one spring per point, equal shares,
  // delta^2 shares without the fade-in, apply_point_merge (delta^2 shares, faded in).
  double jump_raw = 0, jump_equal = 0, jump_energy = 0, jump_merged = 0;
};

// B stands on a vertex V (body diagonal vertical) inside A's top face, at height s
// above it and h from its edge x = 1; one of V's edges rises at 35.3 degrees along +x,
// over that edge. As h grows, the closest points of that edge and A's edge leave V:
// an edge-edge point is born there, with the overlap R - s / cos(35.3 deg), beside
// the vertex-face point of V with R - s (the case of docs/polyhedral-contact-
// continuity.md, section 5, met in an icosahedra packing).
Birth edge_birth(double s, double step, double h0 = 0.005) {
  const Quaterniond up = Quaterniond::FromTwoVectors(Vector3d(1, 1, 1).normalized(), Vector3d::UnitZ());
  const Vector3d e = up * Vector3d::UnitX();  // V's edge towards (1, -1, -1)
  const Quaterniond qb = AngleAxisd(-std::atan2(e.y(), e.x()), Vector3d::UnitZ()) * up;
  const Vector3d v_body(-1, -1, -1);
  const Pose pa = pose({0, 0, 0});
  Birth b;
  std::vector<ContactFeature> c;
  Vector3d last[4];
  std::vector<std::uint64_t> last_ids;
  for (int k = 0;; ++k) {
    const double h = h0 + k * step;
    if (h > 0.04) break;
    const Pose pb = pose(Vector3d(1 - h, 0.3, 1 + s) - qb * v_body, qb);
    c.clear();
    polyhedron_contacts(sharp_cube(), pa, sharp_cube(), pb, c);
    if (k == 0) b.points_before = c.size();
    // Force of the pair (k_n = 1) by each rule of Birth.
    Vector3d f[4] = {Vector3d::Zero(), Vector3d::Zero(), Vector3d::Zero(), Vector3d::Zero()};
    for (const auto& x : c) f[0] += x.overlap * x.normal;
    if (c.size() == 2) {
      const double s2 = (c[0].point - c[1].point).squaredNorm() / (0.05 * 0.05);
      const double kk = s2 < 1 ? (1 - s2) * (1 - s2) : 0;
      for (const auto& x : c) f[1] += x.overlap * x.normal / (1 + kk);
    } else {
      f[1] = f[0];
    }
    std::vector<ContactFeature> unfaded = c;
    for (auto& x : unfaded) x.margin = std::numeric_limits<double>::infinity();
    apply_point_merge(unfaded, 0.05);
    for (const auto& x : unfaded) f[2] += x.weight * x.overlap * x.normal;
    apply_point_merge(c, 0.05);
    for (const auto& x : c) f[3] += x.weight * x.overlap * x.normal;
    if (c.size() > b.points_after) {
      b.points_after = c.size();
      for (const auto& x : c) (x.id.type_a == FT::Edge ? b.overlap_ee : b.overlap_vf) = x.overlap;
      if (c.size() == 2) b.distance = (c[0].point - c[1].point).norm();
    }
    std::vector<std::uint64_t> ids;
    for (const auto& x : c) ids.push_back(x.id.key());
    std::sort(ids.begin(), ids.end());
    if (k > 0 && ids != last_ids) ++b.events;
    last_ids = ids;
    if (k > 0) {
      b.jump_raw = std::max(b.jump_raw, (f[0] - last[0]).norm());
      b.jump_equal = std::max(b.jump_equal, (f[1] - last[1]).norm());
      b.jump_energy = std::max(b.jump_energy, (f[2] - last[2]).norm());
      b.jump_merged = std::max(b.jump_merged, (f[3] - last[3]).norm());
    }
    for (int i = 0; i < 4; ++i) last[i] = f[i];
  }
  return b;
}

}  // namespace

TEST(PolyhedronContact, PointMergeLetsAShallowPointInBesideADeepPartner) {
  // s chosen so that the edge-edge point is born with ~1/8 of the vertex-face overlap.
  const double s = 0.0318;
  const Birth b = edge_birth(s, 1e-5), coarse = edge_birth(s, 1e-4);
  std::printf("[ merge ] edge-edge point born %.4f from a vertex-face point, overlaps %.3e / %.3e: largest "
              "force jump between positions h = 1e-4 / 1e-5 apart: one spring per point %.3e / %.3e, equal "
              "shares %.3e / %.3e, delta^2 shares %.3e / %.3e, faded in (apply_point_merge) %.3e / %.3e\n",
              b.distance, b.overlap_ee, b.overlap_vf, coarse.jump_raw, b.jump_raw, coarse.jump_equal, b.jump_equal,
              coarse.jump_energy, b.jump_energy, coarse.jump_merged, b.jump_merged);
  ASSERT_EQ(b.points_before, 1u);  // V on A's face
  ASSERT_EQ(b.points_after, 2u);   // and the edge-edge point beside it
  ASSERT_LT(b.distance, 0.05);     // within the merge length: partners
  ASSERT_LT(b.overlap_ee, 0.2 * b.overlap_vf);
  // One spring per point: the newborn point's whole spring at once.
  EXPECT_GT(b.jump_raw, 0.8 * b.overlap_ee);
  // Equal shares: half the partner's spring moves to the shallow point, worse.
  EXPECT_GT(b.jump_equal, 2 * b.jump_raw);
  // delta^2 shares: ~ r^2 (1 - r) of the partner's spring, r the overlap ratio;
  // still a jump, whatever the resolution.
  const double r = b.overlap_ee / b.overlap_vf;
  EXPECT_LT(b.jump_energy, 0.3 * b.jump_raw);
  EXPECT_LT(b.jump_energy, 1.5 * r * r * (1 - r) * b.overlap_vf);
  EXPECT_GT(b.jump_energy, 0.5 * coarse.jump_energy);
  // Faded in from the edge's end: no jump left, the change falls with the step.
  EXPECT_LT(b.jump_merged, 1e-3 * b.jump_raw);
  EXPECT_LT(b.jump_merged, 0.2 * coarse.jump_merged);
  // From beyond A's edge: V's vertex-edge point hands over to its vertex-face point where V
  // enters the face (h = 0, one overlap), the edge-edge point is born beside it (faded in)
  // and dies at zero overlap. Only births beside a vertex-face point fade in, so the
  // hand-over stays continuous too.
  const Birth across = edge_birth(s, 1e-5, -0.02), across_coarse = edge_birth(s, 1e-4, -0.02);
  std::printf("[ merge ] from beyond the edge: %d point-set changes, largest force jump h = 1e-4 / 1e-5: one spring "
              "per point %.3e / %.3e, merged %.3e / %.3e\n",
              across.events, across_coarse.jump_raw, across.jump_raw, across_coarse.jump_merged, across.jump_merged);
  EXPECT_GE(across.events, 3);
  EXPECT_LT(across.jump_merged, 0.2 * across_coarse.jump_merged);
  EXPECT_LT(across.jump_merged, 1e-2 * b.jump_raw);
}
