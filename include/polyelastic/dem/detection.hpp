#pragma once
// Shape-pair contact detection as free overloads, one per pair of shapes:
// given the two particles and the minimum-image branch vector from i to j,
// report the contact points (normal, overlap, lever arms). Spheres have one
// point; sphero-polyhedra report one point per sub-element pair
// (vertex-face, edge-edge), each with its own feature key so that the
// tangential history of every point persists on its own.
#include <cstdint>
#include <vector>

#include "polyelastic/dem/vec3.hpp"
#include "polyelastic/geometry/polyhedron_contact.hpp"

namespace polyelastic::dem {

struct Sphere {
  double radius;
};

/// One contact point of a shape pair.
struct ContactGeometry {
  V3 n;                  ///< unit normal from i to j
  double overlap = 0;    ///< > 0 in contact
  V3 ri, rj;             ///< lever arms: centre of i (resp. j) to the contact point
  std::uint64_t feature = 0;  ///< sub-element pair key: 0 for spheres, FeaturePair::key() for polyhedra
  /// Share of the point's spring (apply_point_merge; 1 for spheres and without merging):
  /// the pair loops scale the law's force by it, the energy is weight x k delta^2 / 2.
  double weight = 1;
};

/// Sphere-sphere: contact when |l| < R_i + R_j. The contact point is placed in
/// the middle of the overlap lens, at R_i - overlap/2 from the centre of i, so
/// that x_i + r_i = x_j + r_j exactly. Returns false (and leaves g unchanged)
/// when the spheres do not touch. Inlined into the pair loop.
inline bool detect(const Sphere& a, const Sphere& b, const V3& branch, ContactGeometry& g) {
  const double rsum = a.radius + b.radius;
  const double d2 = norm2(branch);
  if (d2 >= rsum * rsum) return false;
  const double d = std::sqrt(d2);
  if (!(d > 0)) return false;  // coincident centres: no defined normal
  g.n = (1.0 / d) * branch;
  g.overlap = rsum - d;
  g.ri = (a.radius - 0.5 * g.overlap) * g.n;
  g.rj = -(b.radius - 0.5 * g.overlap) * g.n;
  g.feature = 0;
  return true;
}

/// Sphero-polyhedron pair (paper Sect. 2, Fig. 1): appends one point per
/// sub-element contact (vertex-face, edge-edge, and the degenerate vertex-edge,
/// vertex-vertex cases) to `out`, each with its normal (from i to j), overlap,
/// lever arms from both centres and the stable feature key that the engine keys
/// the tangential history on. pb.position must be the minimum image relative
/// to pa.position. `cache` (per neighbour pair, kept across steps) lets a pair
/// that is still separated along its last axis be rejected with two support
/// evaluations. The summary's cores_intersect flags a pair whose cores overlap
/// (overlap >= r_a + r_b): its points are then incomplete and the engine fails
/// the run. `normal` = PerPair gives all points of the pair one normal
/// (apply_pair_normal: a face-face contact is exactly 3 constraints).
/// merge_length > 0 weighs near-coincident points (apply_point_merge, after the
/// normals). Never throws; does not allocate once `out` has its working size.
ContactSummary detect(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b,
                      const Pose& pb, std::vector<ContactGeometry>& out,
                      SeparationCache* cache = nullptr, ContactNormal normal = ContactNormal::PerPoint,
                      double merge_length = 0);

}  // namespace polyelastic::dem
