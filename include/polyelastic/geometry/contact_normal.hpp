#pragma once
// The normal convention of multi-point sphero-polyhedron contacts: a value
// type of the scene (dem/particles.hpp) and of the detection
// (geometry/polyhedron_contact.hpp), apart so that the scene need not pull in
// the polyhedron geometry.
#include <cstdint>
#include <string>

namespace polyelastic {

/// How the points of one pair get their normals (paper Sect. 2, Fig. 1).
///
/// PerPoint: each point has the normal of its sub-element pair (the closest-
///   points direction of the rounded features). Forces are the exact gradient
///   of sum k_n delta^2 / 2 between point births and deaths. But two faces
///   tilted by theta then give their edge-edge points normals e_a x e_b that
///   are not the face normals, and the pair resists sliding and twist with a
///   stiffness ~ k_n theta^2: a face-face pair has 4-5 independent constraints,
///   not the 3 of Eq. 12, and a frictionless packing can be rigid below
///   Z_c = 12 (docs/relaxation.md, "Is the static 1e-4 state hypostatic?").
/// PerPair: every point of a pair with two or more points carries the pair's
///   overlap-weighted mean normal, n = sum delta_p n_p / |sum delta_p n_p|, as
///   for sharp faces: a face-face pair is then exactly 3 constraints (normal
///   approach and the two tilts), an edge-face pair 2, which is the paper's
///   count (Sect. 2: "the number of independent constraints is always 3").
///   Positions, overlaps and lever arms are unchanged. The price: the forces
///   are no longer the gradient of an energy (the mean normal turns with the
///   pair, and the work of that turn is not accounted): on the undamped
///   tumbling cluster of tests/dem/test_polyhedra.cpp the energy drifts by
///   2.3e-3 between point-set changes, against 8.4e-6 per point. Measured on
///   N = 200 dodecahedra, it does not change the Z_c of the static packing at
///   1e-4 (docs/relaxation.md, "One normal per pair, and kicks").
enum class ContactNormal : std::uint8_t { PerPoint = 0, PerPair = 1 };

/// "point" or "pair" (the names of the snapshot format and the command line).
const char* contact_normal_name(ContactNormal n);
/// Inverse of contact_normal_name; throws ConfigError on any other text.
ContactNormal parse_contact_normal(const std::string& text);

}  // namespace polyelastic
