#pragma once
// Contact detection between sphero-polyhedra (DESIGN.md "The DEM engine",
// paper Sect. 2, Fig. 1): a particle is the Minkowski sum of a convex core
// polyhedron and a sphere of radius r, so that every sub-element contact is a
// point contact with its own normal and overlap:
//
//   vertex-face  (V-F, F-V)  a vertex whose projection falls inside a face,
//   edge-edge    (E-E)       two non-parallel edges whose closest points are
//                            interior to both,
//   vertex-edge  (V-E, E-V)  degenerate: a vertex in the Voronoi region of an edge,
//   vertex-vertex (V-V)      degenerate: two vertices in each other's Voronoi regions,
//
// each with core distance below r_a + r_b. A face-face contact then comes out
// as >= 3 non-collinear points (triple), an edge-face contact as 2 (double).
//
// Degenerate-case rule (no contact lost, none counted twice). Every candidate
// is first reduced to the pair of lowest-dimensional features carrying its
// closest points: a face projection within tol of a side is on that edge,
// within tol of two sides on their vertex; an edge parameter within tol of an
// end is that vertex. The pair (the FeaturePair) is then evaluated once, by a
// rule of its own type that is the exact complement of the neighbouring
// types' rules, computed with the same primitives:
//  - V-F: the projection is strictly inside (every side more than tol inside);
//  - E-E: both closest-point parameters strictly interior (more than tol from an end);
//  - V-E: the edge parameter interior; the vertex beyond the edge (within -tol)
//    as seen from both faces of the edge; and no edge of the vertex gives an
//    interior E-E with that edge (else the E-E point is the contact);
//  - V-V: the vertex's projection on every edge of the other vertex falls on
//    that vertex's end, both ways.
// Candidates that reduce to the same pair are kept once. So at a corner where
// a vertex of A sits exactly above a vertex of B, the V-F, F-V, E-E and V-V
// candidates all become the one V-V pair. V-F and E-E do not check the
// vertex's or edge's own normal cone: every vertex of a face lying on another
// face is a point of the face-face contact (paper Fig. 1a).
//
// Efficiency: the engine's broad phase gives neighbour pairs; here a pair is
// rejected first by bounding spheres, then by a cached separating axis, then
// by GJK on the cores (exact core distance, early exit as soon as a
// separation >= r_a + r_b is proven); a pair that touched at the last call
// skips GJK while its cached axis still separates the cores (SeparationCache). Only pairs closer than r_a + r_b reach
// the feature tests, and those use only the features within r_a + r_b of the
// contact plane along the GJK direction (vertices there, edges and faces
// holding such a vertex, faces turned towards the other particle).
//
// Feature ids are stable while the same sub-elements stay in contact, so the
// engine can key tangential history on FeaturePair::key(); when a contact
// changes type (a vertex slides off a face over its edge) the id changes, and
// the engine should hand the history to the new point.
//
// Limits: the cores must not intersect (overlap < r_a + r_b). If they do, the
// result has cores_intersect = true and its points are incomplete; the engine
// should treat it as an error (time step too large or r_s too small).
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "polyelastic/geometry/contact_normal.hpp"
#include "polyelastic/geometry/convex_polyhedron.hpp"

namespace polyelastic {

/// How the core of a sphero-polyhedron is sized from the shape.
enum class SpheroSizing {
  /// Core = the shape shrunk about its centroid so that core + sphere has the
  /// volume of the shape: the particle keeps d (and its mass) exactly, its faces
  /// lie (1 - lambda) x (inradius) inside the shape's. Default.
  PreserveVolume,
  /// Core = the shape; the particle is larger by r on every side.
  AddRadius,
};

struct SpheroPolyhedron {
  ConvexPolyhedron core;       ///< body frame; positions refer to the body-frame origin
  double radius = 0;           ///< r_s
  double core_scale = 1;       ///< lambda: core = lambda x shape about its centroid
  double volume = 0;           ///< of the Minkowski sum (Steiner formula, exact)
  double bounding_radius = 0;  ///< max |vertex| + radius, about the body origin
};

/// V(core + B_r) = V + S r + M r^2 + 4 pi r^3 / 3 (Steiner), M = mean_width_term().
double sphero_volume(const ConvexPolyhedron& core, double radius);

/// Sphero-polyhedron of a shape (normally shape.normalized(), so d = 1).
/// Throws ConfigError for radius < 0, or radius too large for PreserveVolume
/// (the sphere alone would exceed the shape's volume).
SpheroPolyhedron make_sphero_polyhedron(const ConvexPolyhedron& shape, double radius,
                                        SpheroSizing sizing = SpheroSizing::PreserveVolume);

/// Position and orientation (body to world) of a particle.
struct Pose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

enum class FeatureType : std::uint8_t { Vertex = 0, Edge = 1, Face = 2 };

/// Which sub-elements of A and B touch.
struct FeaturePair {
  FeatureType type_a = FeatureType::Vertex, type_b = FeatureType::Vertex;
  int index_a = -1, index_b = -1;

  /// 64-bit key for tangential-history maps (unique per pair of features).
  std::uint64_t key() const {
    return (static_cast<std::uint64_t>(type_a) << 62) | (static_cast<std::uint64_t>(type_b) << 60) |
           (static_cast<std::uint64_t>(index_a & 0x3fffffff) << 30) |
           static_cast<std::uint64_t>(index_b & 0x3fffffff);
  }
  FeaturePair swapped() const { return {type_b, type_a, index_b, index_a}; }
  bool operator==(const FeaturePair& o) const { return key() == o.key(); }
  bool operator!=(const FeaturePair& o) const { return !(*this == o); }
};

/// One point contact between sphero-polyhedra A and B (world frame).
struct ContactFeature {
  FeaturePair id;
  Eigen::Vector3d point;    ///< middle of the overlap of the two rounded surfaces
  Eigen::Vector3d normal;   ///< unit, from A towards B
  double overlap = 0;       ///< r_a + r_b - core distance (> 0), -delta_n of Eq. 1
  double distance = 0;      ///< distance between the core features
  Eigen::Vector3d lever_a;  ///< point - position of A
  Eigen::Vector3d lever_b;  ///< point - position of B
  /// Share of the point's spring, in [0, 1] (apply_point_merge; 1 without merging):
  /// the force of the point is weight x (Eqs. 1-2), its energy weight x k delta^2 / 2.
  double weight = 1;
  /// How far the point is from where it is born or lost with a finite overlap (length):
  /// for an edge-edge point, the distance of its closest points from the nearest end of
  /// either edge whose vertex rests on a face of the other body (a vertex-face point of
  /// the same pair, which goes on with another overlap where the edge-edge rule begins);
  /// infinite otherwise, and for every other point, whose rules hand over to one another
  /// at equal overlaps. apply_point_merge lets a point in over that distance.
  double margin = std::numeric_limits<double>::infinity();
};

/// Per-pair state the engine may keep between steps (one per neighbour pair).
struct SeparationCache {
  /// Last GJK direction from A to B (world, unit), zero if none. A direction
  /// that still separates the cores by >= r_a + r_b rejects the pair with two
  /// support evaluations.
  Eigen::Vector3d axis = Eigen::Vector3d::Zero();
  /// The pair had contact points at the last call (without intersecting
  /// cores). Then, if `axis` still separates the cores (by > 0, < r_a + r_b),
  /// the feature tests run along it directly and GJK is skipped: the feature
  /// stage is exact for any separating direction, so the points are the same
  /// as with GJK's. `axis` then becomes the deepest point's normal (the
  /// closest-points direction). No point found: GJK decides as if uncached.
  bool touching = false;
};

/// Where a pair was decided.
/// CachedFeatures: feature tests along the cached axis of a touching pair (no GJK).
enum class ContactStage : int { BoundingSphere = 0, CachedAxis = 1, Gjk = 2, Features = 3, CachedFeatures = 4 };

struct ContactSummary {
  ContactStage stage = ContactStage::BoundingSphere;
  int n_points = 0;
  /// Core distance (exact when stage == Features or CachedFeatures; a lower
  /// bound >= r_a + r_b when the pair was rejected by an axis).
  double core_distance = 0;
  bool cores_intersect = false;  ///< overlap >= r_a + r_b: the result is not reliable
};

/// Appends to `out` every point contact between A at pose pa and B at pose pb.
/// pb.position must be the minimum image relative to pa.position. Does not
/// allocate once `out` has grown to its working size; never throws.
ContactSummary polyhedron_contacts(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b,
                                   const Pose& pb, std::vector<ContactFeature>& out,
                                   SeparationCache* cache = nullptr);

/// Same contacts without any early rejection or pruning: every vertex against
/// every face and every edge against every edge, then the same feature-pair
/// rules. For tests (the pruned result must equal it) and as the benchmark
/// baseline of "testing every feature pair blindly".
ContactSummary polyhedron_contacts_all_features(const SpheroPolyhedron& a, const Pose& pa,
                                                const SpheroPolyhedron& b, const Pose& pb,
                                                std::vector<ContactFeature>& out);

/// Gives the points out[first, out.size()) of one pair the PerPair normal
/// (nothing to do for fewer than two points). Never throws, does not allocate.
void apply_pair_normal(std::vector<ContactFeature>& out, std::size_t first = 0);

/// Merging of near-coincident points (Scene::merge_length; docs/polyhedral-contact-continuity.md,
/// sections 4 and 5). Sets the weight of each point c of out[first, out.size()) of one pair to
///
///   w_c = g_c delta_c^2 / sum_p K(|x_c - x_p| / ell) g_p delta_p^2,   K(s) = (1 - s^2)^2 for s < 1,
///   else 0,   g = smoothstep(min(margin / ell, 1)) (ContactFeature::margin),
///
/// the sum running over the pair's points, c itself included (K(0) = 1): each point's share
/// of the spring is its share of the elastic energy of the points around it, and an
/// edge-edge point born beside a vertex-face point (at the end of its edge) takes its share
/// over one merge length instead of at once. Points further than ell from every other
/// keep w = 1 (the paper's one spring per point, Sect. 2), and k
/// points at one place with one overlap share one spring (w = 1/k each). Why: inside a
/// face-face or edge-face contact the points are the corners of the overlap polygon, and when
/// a corner crosses an edge of the other face the corner count changes by one, at a point
/// where another corner already is: a vertex entering a face is born where its edge crosses
/// the face's edge, a crossing passing a corner of the other face dies there. With one full
/// spring per point the total force then jumps by k_n delta (docs/polyhedral-contact-
/// continuity.md, section 2), and a packing whose equilibrium sits on such a switch never
/// becomes static (a point born and lost every few steps). With the weights a point is born
/// with the share its coincident partners give up, so the force of the pair is continuous
/// up to the difference of the partners' overlaps and normals. The delta^2 in the shares
/// bounds that difference too: an edge-edge point born beside a vertex-face point with r
/// times its overlap changes the force by ~ r^2 (1 - r) of the partner's spring (at most
/// 0.11 of it, near r = 0.6), where equal shares would change it by (1 - r) / 2 and one
/// spring per point by r, and the fade-in removes that remainder (section 5). The price:
/// the force omits the weights' gradient, so it is not conservative. Through the
/// positions that term is O(delta / ell) of the force, 1e-3 at p/E* = 1e-4 with
/// ell = 0.05 d, but O(1) in the tumbling test's collisions (overlaps ~0.03 d); through
/// the overlaps it is of the order of the force times the angle between coincident
/// points' normals, and nil where their overlaps change alike.
/// ell <= 0 leaves every weight 1. Never throws, does not allocate.
void apply_point_merge(std::vector<ContactFeature>& out, double merge_length, std::size_t first = 0);

/// Distance between the cores (GJK), 0 if they intersect.
double core_distance(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b, const Pose& pb);

}  // namespace polyelastic
