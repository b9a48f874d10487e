#include "polyelastic/geometry/polyhedron_contact.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "polyelastic/common/error.hpp"

namespace polyelastic {

using Eigen::Matrix3d;
using Eigen::Vector3d;

double sphero_volume(const ConvexPolyhedron& core, double radius) {
  const double r = radius;
  return core.volume() + core.surface_area() * r + core.mean_width_term() * r * r + 4.0 * M_PI / 3.0 * r * r * r;
}

SpheroPolyhedron make_sphero_polyhedron(const ConvexPolyhedron& shape, double radius, SpheroSizing sizing) {
  if (!(radius >= 0) || !std::isfinite(radius)) throw ConfigError("sphero-polyhedron: radius must be >= 0");
  SpheroPolyhedron sp;
  sp.radius = radius;
  sp.core_scale = 1.0;
  if (sizing == SpheroSizing::PreserveVolume && radius > 0) {
    // V(lambda P + B_r) = lambda^3 V + lambda^2 S r + lambda M r^2 + 4 pi r^3 / 3
    // is increasing in lambda: bisection for V(lambda) = V(P).
    const double V = shape.volume(), S = shape.surface_area(), M = shape.mean_width_term();
    const double ball = 4.0 * M_PI / 3.0 * radius * radius * radius;
    if (!(ball < V)) throw ConfigError("sphero-polyhedron: radius too large to keep the shape's volume");
    auto vol = [&](double l) { return l * l * l * V + l * l * S * radius + l * M * radius * radius + ball; };
    double lo = 0, hi = 1;
    for (int it = 0; it < 200 && hi - lo > 1e-16; ++it) {
      const double mid = 0.5 * (lo + hi);
      (vol(mid) < V ? lo : hi) = mid;
    }
    sp.core_scale = 0.5 * (lo + hi);
    if (!(sp.core_scale > 1e-3))
      throw ConfigError("sphero-polyhedron: radius leaves a degenerate core (scale < 1e-3)");
  }
  const Vector3d c = shape.centroid();
  // Scale about the centroid, keep the body frame (no rotation, no shift).
  sp.core = shape.transformed(Matrix3d::Identity(), c, sp.core_scale);
  sp.core = sp.core.transformed(Matrix3d::Identity(), -c, 1.0);
  sp.core.set_name(shape.name());
  sp.volume = sphero_volume(sp.core, radius);
  double rmax = 0;
  for (const auto& v : sp.core.vertices()) rmax = std::max(rmax, v.norm());
  sp.bounding_radius = rmax + radius;
  return sp;
}

namespace {

// One particle of the pair, in the pair frame (origin at A's position).
struct Body {
  const ConvexPolyhedron* p;
  Matrix3d R;
  Vector3d t;
  double r;
};

int support(const ConvexPolyhedron& p, const Vector3d& d) {
  const auto& v = p.vertices();
  int best = 0;
  double bd = v[0].dot(d);
  for (int k = 1; k < static_cast<int>(v.size()); ++k) {
    const double x = v[k].dot(d);
    if (x > bd) bd = x, best = k;
  }
  return best;
}

// GJK on C = B - A (points b - a): the closest point v of C to the origin is
// the core distance vector from A to B.
struct Simplex {
  Vector3d w[4];
  int ia[4], ib[4];
  int n = 0;
};

// Closest point of conv(simplex) to the origin; the newest point (last) is
// always part of the answer (GJK invariant), so only subsets holding it are
// tried. Reduces the simplex to the supporting subset. False if no subset
// has a well-conditioned interior solution (degenerate: stop iterating).
bool closest_on_simplex(Simplex& s, Vector3d& v) {
  const int last = s.n - 1;
  double best = std::numeric_limits<double>::infinity();
  int best_mask = -1;
  Vector3d best_v = Vector3d::Zero();
  for (int mask = 0; mask < (1 << last); ++mask) {
    int idx[4], k = 0;
    for (int i = 0; i < last; ++i)
      if (mask & (1 << i)) idx[k++] = i;
    idx[k++] = last;
    const Vector3d& q0 = s.w[idx[0]];
    double lam[4];
    if (k == 1) {
      lam[0] = 1;
    } else {
      Vector3d e[3];
      for (int i = 1; i < k; ++i) e[i - 1] = s.w[idx[i]] - q0;
      const int m = k - 1;
      double mu[3] = {0, 0, 0};
      if (m == 1) {
        const double g = e[0].dot(e[0]);
        if (!(g > 0)) continue;
        mu[0] = -e[0].dot(q0) / g;
      } else if (m == 2) {
        const double g00 = e[0].dot(e[0]), g01 = e[0].dot(e[1]), g11 = e[1].dot(e[1]);
        const double det = g00 * g11 - g01 * g01;
        if (!(det > 1e-14 * g00 * g11)) continue;
        const double r0 = -e[0].dot(q0), r1 = -e[1].dot(q0);
        mu[0] = (g11 * r0 - g01 * r1) / det;
        mu[1] = (g00 * r1 - g01 * r0) / det;
      } else {
        // Barycentric coordinates of the origin in the tetrahedron.
        const double det = e[0].dot(e[1].cross(e[2]));
        const double scale = e[0].norm() * e[1].norm() * e[2].norm();
        if (!(std::abs(det) > 1e-12 * scale)) continue;
        const Vector3d mq = -q0;
        mu[0] = mq.dot(e[1].cross(e[2])) / det;
        mu[1] = e[0].dot(mq.cross(e[2])) / det;
        mu[2] = e[0].dot(e[1].cross(mq)) / det;
      }
      lam[0] = 1;
      for (int i = 0; i < m; ++i) lam[0] -= mu[i], lam[i + 1] = mu[i];
    }
    bool ok = true;
    for (int i = 0; i < k; ++i) ok = ok && lam[i] > 0;
    if (!ok) continue;
    Vector3d p = Vector3d::Zero();
    for (int i = 0; i < k; ++i) p += lam[i] * s.w[idx[i]];
    const double d2 = p.squaredNorm();
    if (d2 < best) {
      best = d2;
      best_mask = mask;
      best_v = p;
    }
  }
  if (best_mask < 0) return false;
  Simplex r;
  for (int i = 0; i < last; ++i)
    if (best_mask & (1 << i)) {
      r.w[r.n] = s.w[i];
      r.ia[r.n] = s.ia[i];
      r.ib[r.n] = s.ib[i];
      ++r.n;
    }
  r.w[r.n] = s.w[last];
  r.ia[r.n] = s.ia[last];
  r.ib[r.n] = s.ib[last];
  ++r.n;
  s = r;
  v = best_v;
  return true;
}

struct GjkOut {
  Vector3d v = Vector3d::Zero();  // closest point of B - A (from A to B)
  double lower = 0;               // proven lower bound of the core distance
  bool separated = false;         // lower >= margin
  bool intersect = false;
};

GjkOut gjk(const Body& A, const Body& B, const Vector3d& guess, double margin, double tiny) {
  const Matrix3d RAt = A.R.transpose(), RBt = B.R.transpose();
  auto supC = [&](const Vector3d& d, int& ia, int& ib) -> Vector3d {
    ib = support(*B.p, RBt * d);
    ia = support(*A.p, RAt * (-d));
    return (B.R * B.p->vertices()[ib] + B.t) - A.R * A.p->vertices()[ia];
  };
  GjkOut out;
  Simplex s;
  int ia, ib;
  Vector3d v = supC(-guess, ia, ib);
  s.w[0] = v;
  s.ia[0] = ia;
  s.ib[0] = ib;
  s.n = 1;
  for (int iter = 0; iter < 64; ++iter) {
    const double vv = v.squaredNorm();
    if (vv <= tiny * tiny) {
      out.intersect = true;
      break;
    }
    const Vector3d w = supC(-v, ia, ib);
    const double vw = v.dot(w);
    if (vw > 0) out.lower = std::max(out.lower, vw / std::sqrt(vv));
    if (out.lower >= margin) {
      out.separated = true;
      break;
    }
    if (vv - vw <= 1e-10 * vv) break;  // converged: |v| within 5e-11 relative of the distance
    bool repeat = false;
    for (int k = 0; k < s.n; ++k) repeat = repeat || (s.ia[k] == ia && s.ib[k] == ib);
    if (repeat) break;
    s.w[s.n] = w;
    s.ia[s.n] = ia;
    s.ib[s.n] = ib;
    ++s.n;
    if (!closest_on_simplex(s, v)) break;
    if (s.n == 4) {
      out.intersect = true;
      break;
    }
  }
  out.v = v;
  if (!out.separated && !out.intersect) out.lower = std::max(out.lower, 0.0);
  return out;
}

// Closest points of segments p0 + s (p1 - p0) and q0 + t (q1 - q0).
struct SegSeg {
  double s, t;
  bool parallel;
};

SegSeg closest_segments(const Vector3d& p0, const Vector3d& p1, const Vector3d& q0, const Vector3d& q1) {
  const Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.dot(d1), e = d2.dot(d2), f = d2.dot(r), c = d1.dot(r), b = d1.dot(d2);
  const double denom = a * e - b * b;
  SegSeg o{0, 0, !(denom > 1e-12 * a * e)};
  o.s = o.parallel ? 0.0 : std::clamp((b * f - c * e) / denom, 0.0, 1.0);
  o.t = (b * o.s + f) / e;
  if (o.t < 0) {
    o.t = 0;
    o.s = std::clamp(-c / a, 0.0, 1.0);
  } else if (o.t > 1) {
    o.t = 1;
    o.s = std::clamp((b - c) / a, 0.0, 1.0);
  }
  return o;
}

double point_segment(const Vector3d& x, const Vector3d& q0, const Vector3d& q1) {
  const Vector3d d = q1 - q0;
  return std::clamp((x - q0).dot(d) / d.dot(d), 0.0, 1.0);
}

// Where a parameter along an edge of length len falls: 0 at the start, 2 at
// the end (within tol), 1 interior.
int snap(double t, double len, double tol) {
  if (t * len <= tol) return 0;
  if ((1 - t) * len <= tol) return 2;
  return 1;
}

// Position of x (face owner's body frame) relative to face f: -1 outside
// (beyond a side by more than tol), else the number of sides within tol
// (0: strictly inside), their local indices in k0, k1.
int on_face(const PolyFace& f, const Vector3d& x, double tol, int& k0, int& k1) {
  int band = 0;
  for (int k = 0; k < static_cast<int>(f.side_normal.size()); ++k) {
    const double h = f.side_normal[k].dot(x) - f.side_offset[k];
    if (h > tol) return -1;
    if (h >= -tol) {
      if (band == 0) k0 = k;
      else if (band == 1) k1 = k;
      ++band;
    }
  }
  return band;
}

double side_height(const PolyFace& f, int edge, const Vector3d& x) {
  for (int k = 0; k < static_cast<int>(f.edges.size()); ++k)
    if (f.edges[k] == edge) return f.side_normal[k].dot(x) - f.side_offset[k];
  return 0;
}

struct Scratch {
  std::vector<Vector3d> va, vb;      // vertices in the pair frame
  std::vector<char> ca, cb;          // candidate vertices
  std::vector<int> ea, eb;           // candidate edges
  std::vector<int> ia, ib;           // candidate vertices
  std::vector<Vector3d> xa, xb;      // ... in the other body's frame
  std::vector<Vector3d> ma, mb;      // candidate edge midpoints
  std::vector<double> ha, hb;        // ... and half lengths
  std::vector<FeaturePair> keys;     // candidate feature pairs, unique
};

class Narrow {
 public:
  Narrow(const Body& A, const Body& B, Scratch& w, double tol) : A_(A), B_(B), w_(w), tol_(tol) {
    R_ = A.r + B.r;
  }

  void add_key(FeatureType ta, int ia, FeatureType tb, int ib) {
    const FeaturePair k{ta, tb, ia, ib};
    for (const auto& x : w_.keys)
      if (x == k) return;
    w_.keys.push_back(k);
  }

  // Vertex of one body against a face of the other: x in the face owner's frame.
  void gen_vertex_face(bool a_vertex, int vi, int fi, const Vector3d& x) {
    const PolyFace& f = (a_vertex ? B_ : A_).p->faces()[fi];
    const double s = f.normal.dot(x) - f.offset;
    if (s >= R_ || s < -tol_) return;
    int k0 = -1, k1 = -1;
    const int band = on_face(f, x, tol_, k0, k1);
    if (band < 0) return;
    FeatureType t = FeatureType::Face;
    int idx = fi;
    if (band == 1 || (band >= 2 && !adjacent(f, k0, k1))) {
      t = FeatureType::Edge;
      idx = f.edges[k0];
    } else if (band >= 2) {
      t = FeatureType::Vertex;
      idx = shared_vertex(f, k0, k1);
    }
    if (a_vertex) add_key(FeatureType::Vertex, vi, t, idx);
    else add_key(t, idx, FeatureType::Vertex, vi);
  }

  // A point against an edge of the other body (pair frame), keyed by where it falls.
  void gen_point_edge(bool a_vertex, int vi, int ei) {
    const Body& O = a_vertex ? B_ : A_;
    const auto& e = O.p->edges()[ei];
    const Vector3d& x = a_vertex ? w_.va[vi] : w_.vb[vi];
    const auto& ov = a_vertex ? w_.vb : w_.va;
    const Vector3d &q0 = ov[e.v[0]], &q1 = ov[e.v[1]];
    const double t = point_segment(x, q0, q1);
    if ((q0 + t * (q1 - q0) - x).squaredNorm() >= R_ * R_) return;
    const int sn = snap(t, (q1 - q0).norm(), tol_);
    const FeatureType ot = sn == 1 ? FeatureType::Edge : FeatureType::Vertex;
    const int oi = sn == 1 ? ei : e.v[sn == 0 ? 0 : 1];
    if (a_vertex) add_key(FeatureType::Vertex, vi, ot, oi);
    else add_key(ot, oi, FeatureType::Vertex, vi);
  }

  void gen_edge_edge(int i, int j) {
    const auto& ea = A_.p->edges()[i];
    const auto& eb = B_.p->edges()[j];
    const Vector3d &p0 = w_.va[ea.v[0]], &p1 = w_.va[ea.v[1]];
    const Vector3d &q0 = w_.vb[eb.v[0]], &q1 = w_.vb[eb.v[1]];
    const SegSeg c = closest_segments(p0, p1, q0, q1);
    if (c.parallel) {
      // A continuum of closest points: the contact is carried by the ends.
      gen_point_edge(true, ea.v[0], j);
      gen_point_edge(true, ea.v[1], j);
      gen_point_edge(false, eb.v[0], i);
      gen_point_edge(false, eb.v[1], i);
      return;
    }
    const Vector3d pa = p0 + c.s * (p1 - p0), pb = q0 + c.t * (q1 - q0);
    if ((pb - pa).squaredNorm() >= R_ * R_) return;
    const int sa = snap(c.s, (p1 - p0).norm(), tol_), sb = snap(c.t, (q1 - q0).norm(), tol_);
    const FeatureType ta = sa == 1 ? FeatureType::Edge : FeatureType::Vertex;
    const FeatureType tb = sb == 1 ? FeatureType::Edge : FeatureType::Vertex;
    add_key(ta, sa == 1 ? i : ea.v[sa == 0 ? 0 : 1], tb, sb == 1 ? j : eb.v[sb == 0 ? 0 : 1]);
  }

  // Evaluates one feature pair by the rule of its type; appends a contact if valid.
  bool evaluate(const FeaturePair& k, ContactFeature& c) const {
    using FT = FeatureType;
    if (k.type_a == FT::Vertex && k.type_b == FT::Face) return vertex_face(true, k.index_a, k.index_b, c);
    if (k.type_a == FT::Face && k.type_b == FT::Vertex) return vertex_face(false, k.index_b, k.index_a, c);
    if (k.type_a == FT::Edge && k.type_b == FT::Edge) return edge_edge(k.index_a, k.index_b, c);
    if (k.type_a == FT::Vertex && k.type_b == FT::Edge) return vertex_edge(true, k.index_a, k.index_b, c);
    if (k.type_a == FT::Edge && k.type_b == FT::Vertex) return vertex_edge(false, k.index_b, k.index_a, c);
    if (k.type_a == FT::Vertex && k.type_b == FT::Vertex) return vertex_vertex(k.index_a, k.index_b, c);
    return false;
  }

  double R() const { return R_; }

  // Margins of the edge-edge points among out[first, ...) (one pair): the distance of the
  // closest points from the nearest end of either edge whose vertex is on a face of the
  // other body (a vertex-face point of the same pair). There the edge-edge rule begins or
  // ends while the vertex-face point goes on with another overlap: a birth, not a hand-over.
  // Ends without such a point hand over to the vertex-edge rule at the same overlap.
  // Runs for every pair (the detection does not know whether the engine merges), so the
  // common case, no vertex-face point at an end, costs only index comparisons.
  void set_margins(std::vector<ContactFeature>& out, std::size_t first) const {
    using FT = FeatureType;
    for (std::size_t c = first; c < out.size(); ++c) {
      ContactFeature& x = out[c];
      if (x.id.type_a != FT::Edge || x.id.type_b != FT::Edge) continue;
      const auto& ea = A_.p->edges()[x.id.index_a];
      const auto& eb = B_.p->edges()[x.id.index_b];
      bool resting[4] = {false, false, false, false};  // ends ea.v[0], ea.v[1], eb.v[0], eb.v[1]
      for (std::size_t p = first; p < out.size(); ++p) {
        const FeaturePair& k = out[p].id;
        for (int e = 0; e < 2; ++e) {
          if (k.type_a == FT::Vertex && k.type_b == FT::Face && k.index_a == ea.v[e]) resting[e] = true;
          if (k.type_a == FT::Face && k.type_b == FT::Vertex && k.index_b == eb.v[e]) resting[2 + e] = true;
        }
      }
      if (!(resting[0] || resting[1] || resting[2] || resting[3])) continue;
      double ends[4];
      if (!ee_interior(x.id.index_a, x.id.index_b, nullptr, nullptr, ends)) continue;
      for (int e = 0; e < 4; ++e)
        if (resting[e]) x.margin = std::min(x.margin, ends[e]);
    }
  }

 private:
  static bool adjacent(const PolyFace& f, int k0, int k1) {
    const int m = static_cast<int>(f.v.size());
    return k1 == k0 + 1 || (k0 == 0 && k1 == m - 1);
  }
  static int shared_vertex(const PolyFace& f, int k0, int k1) {
    const int m = static_cast<int>(f.v.size());
    return (k0 == 0 && k1 == m - 1) ? f.v[0] : f.v[k1];
  }

  // Fills the contact from core points pa (on A), the unit normal and the distance.
  void finish(const Vector3d& pa, const Vector3d& n, double dist, ContactFeature& c) const {
    c.normal = n;
    c.distance = dist;
    c.overlap = R_ - dist;
    const Vector3d p = pa + 0.5 * (A_.r + dist - B_.r) * n;
    c.point = p;       // pair frame; shifted to world by the caller
    c.lever_a = p;
    c.lever_b = p - B_.t;
    c.margin = std::numeric_limits<double>::infinity();
  }

  bool vertex_face(bool a_vertex, int vi, int fi, ContactFeature& c) const {
    const Body& O = a_vertex ? B_ : A_;
    const Vector3d& x = a_vertex ? w_.va[vi] : w_.vb[vi];
    const Vector3d xo = O.R.transpose() * (x - O.t);
    const PolyFace& f = O.p->faces()[fi];
    const double s = f.normal.dot(xo) - f.offset;
    if (s >= R_ || s < -tol_) return false;
    int k0, k1;
    if (on_face(f, xo, tol_, k0, k1) != 0) return false;
    const Vector3d nf = O.R * f.normal;  // outward of the face owner
    if (a_vertex) finish(x, -nf, s, c);
    else finish(x - s * nf, nf, s, c);
    return true;
  }

  // ends: the closest points' distances from the ends ea.v[0], ea.v[1], eb.v[0], eb.v[1].
  bool ee_interior(int i, int j, Vector3d* pa = nullptr, Vector3d* pb = nullptr, double* ends = nullptr) const {
    const auto& ea = A_.p->edges()[i];
    const auto& eb = B_.p->edges()[j];
    const Vector3d &p0 = w_.va[ea.v[0]], &p1 = w_.va[ea.v[1]];
    const Vector3d &q0 = w_.vb[eb.v[0]], &q1 = w_.vb[eb.v[1]];
    const SegSeg s = closest_segments(p0, p1, q0, q1);
    const double la = (p1 - p0).norm(), lb = (q1 - q0).norm();
    if (s.parallel || snap(s.s, la, tol_) != 1 || snap(s.t, lb, tol_) != 1) return false;
    if (pa) *pa = p0 + s.s * (p1 - p0);
    if (pb) *pb = q0 + s.t * (q1 - q0);
    if (ends) {
      ends[0] = s.s * la;
      ends[1] = (1 - s.s) * la;
      ends[2] = s.t * lb;
      ends[3] = (1 - s.t) * lb;
    }
    return true;
  }

  bool edge_edge(int i, int j, ContactFeature& c) const {
    Vector3d pa, pb;
    if (!ee_interior(i, j, &pa, &pb)) return false;
    const auto& ea = A_.p->edges()[i];
    const auto& eb = B_.p->edges()[j];
    // The normal of two crossing edges is along their cross product, which is
    // accurate even when the closest points nearly coincide.
    Vector3d n = (w_.va[ea.v[1]] - w_.va[ea.v[0]]).cross(w_.vb[eb.v[1]] - w_.vb[eb.v[0]]).normalized();
    const Vector3d d = pb - pa;
    double side = n.dot(d);
    if (std::abs(side) <= tol_) side = n.dot(B_.t);  // touching cores: orient by the centre line
    if (side < 0) n = -n;
    const double dist = n.dot(d);
    if (dist >= R_ || dist < -tol_) return false;
    finish(pa, n, std::max(dist, 0.0), c);
    return true;
  }

  // Vertex vi of one body (A if a_vertex) against edge ei of the other.
  bool vertex_edge(bool a_vertex, int vi, int ei, ContactFeature& c) const {
    const Body& O = a_vertex ? B_ : A_;  // owner of the edge
    const Body& S = a_vertex ? A_ : B_;  // owner of the vertex
    const auto& e = O.p->edges()[ei];
    const Vector3d& x = a_vertex ? w_.va[vi] : w_.vb[vi];
    const auto& ov = a_vertex ? w_.vb : w_.va;
    const Vector3d &q0 = ov[e.v[0]], &q1 = ov[e.v[1]];
    const double t = point_segment(x, q0, q1);
    if (snap(t, (q1 - q0).norm(), tol_) != 1) return false;
    const Vector3d p = q0 + t * (q1 - q0);
    const double dist = (p - x).norm();
    if (dist >= R_ || !(dist > tol_)) return false;
    // Voronoi region of the edge: beyond it as seen from both of its faces.
    const Vector3d xo = O.R.transpose() * (x - O.t);
    for (int k = 0; k < 2; ++k)
      if (side_height(O.p->faces()[e.f[k]], ei, xo) < -tol_) return false;
    // Not the end of an edge that itself crosses this edge (then E-E is the contact).
    for (int se : S.p->vertex_edges(vi))
      if (a_vertex ? ee_interior(se, ei) : ee_interior(ei, se)) return false;
    const Vector3d n = a_vertex ? Vector3d((p - x) / dist) : Vector3d((x - p) / dist);
    finish(a_vertex ? x : p, n, dist, c);
    return true;
  }

  bool vertex_vertex(int i, int j, ContactFeature& c) const {
    const Vector3d &x = w_.va[i], &y = w_.vb[j];
    const double dist = (y - x).norm();
    if (dist >= R_ || !(dist > tol_)) return false;
    // Each vertex projects onto every edge of the other at that vertex's end.
    auto at_end = [&](const Body& O, const std::vector<Vector3d>& ov, int vo, const Vector3d& pt) {
      for (int ei : O.p->vertex_edges(vo)) {
        const auto& e = O.p->edges()[ei];
        const double t = point_segment(pt, ov[e.v[0]], ov[e.v[1]]);
        if (snap(t, (ov[e.v[1]] - ov[e.v[0]]).norm(), tol_) != (e.v[0] == vo ? 0 : 2)) return false;
      }
      return true;
    };
    if (!at_end(B_, w_.vb, j, x) || !at_end(A_, w_.va, i, y)) return false;
    finish(x, (y - x) / dist, dist, c);
    return true;
  }

  const Body& A_;
  const Body& B_;
  Scratch& w_;
  double tol_;
  double R_;
};

}  // namespace

namespace {

// Result of the feature stage: points found, and the deepest one's distance and normal.
struct FeatureResult {
  int n_points = 0;
  double min_distance = std::numeric_limits<double>::infinity();
  Vector3d min_normal = Vector3d::Zero();
};

// The feature tests along direction n (A to B, unit). Exact for ANY unit n
// while the cores do not intersect: every pruning bound below holds for an
// arbitrary direction (it only gets less tight as n departs from the closest-
// points direction), and every candidate is evaluated by the exact rules. So
// the points do not depend on whether n came from GJK or from the last step.
// all = no pruning (cores intersect, or the unpruned reference).
FeatureResult feature_stage(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b, const Body& A,
                            const Body& B, const Vector3d& n, bool all, double tol, bool prune,
                            std::vector<ContactFeature>& out) {
  FeatureResult res;
  const Vector3d& tB = B.t;
  const double R = a.radius + b.radius;
  thread_local Scratch w;
  const int na = a.core.n_vertices(), nb = b.core.n_vertices();
  w.va.resize(na);
  w.vb.resize(nb);
  w.ca.assign(na, 0);
  w.cb.assign(nb, 0);
  w.keys.clear();
  double alpha = -std::numeric_limits<double>::infinity(), beta = std::numeric_limits<double>::infinity();
  for (int i = 0; i < na; ++i) {
    w.va[i] = A.R * a.core.vertices()[i];
    alpha = std::max(alpha, n.dot(w.va[i]));
  }
  for (int j = 0; j < nb; ++j) {
    w.vb[j] = B.R * b.core.vertices()[j] + tB;
    beta = std::min(beta, n.dot(w.vb[j]));
  }
  // Features within R of the contact plane: dist(x, B) >= beta - n.x for every
  // x, so a vertex of A farther than R below B's support plane touches nothing.
  for (int i = 0; i < na; ++i) w.ca[i] = all || n.dot(w.va[i]) > beta - R - tol;
  for (int j = 0; j < nb; ++j) w.cb[j] = all || n.dot(w.vb[j]) < alpha + R + tol;
  const double gap = beta - alpha;
  // A vertex at height s < R above a face with outward normal m touches it only
  // if s (m.n) <= -gap: with gap > 0 faces turned away by more than that are skipped.
  const double turn = (gap > 0 && !all) ? gap / R : -2.0;
  const Vector3d nA = A.R.transpose() * n, nB = B.R.transpose() * n;

  Narrow nar(A, B, w, tol);
  auto face_candidate = [&](const PolyFace& f, const std::vector<char>& cand) {
    for (int v : f.v)
      if (cand[v]) return true;
    return false;
  };
  // Candidate vertices in the other body's frame, for the face tests.
  const Matrix3d RBt = B.R.transpose(), RAt = A.R.transpose();
  w.ia.clear();
  w.ib.clear();
  w.xa.clear();
  w.xb.clear();
  for (int i = 0; i < na; ++i)
    if (w.ca[i]) w.ia.push_back(i), w.xa.push_back(RBt * (w.va[i] - tB));
  for (int j = 0; j < nb; ++j)
    if (w.cb[j]) w.ib.push_back(j), w.xb.push_back(RAt * w.vb[j]);
  for (int fi = 0; fi < b.core.n_faces(); ++fi) {
    const PolyFace& f = b.core.faces()[fi];
    if (f.normal.dot(nB) > -turn + 1e-9 || !face_candidate(f, w.cb)) continue;
    for (std::size_t k = 0; k < w.ia.size(); ++k) nar.gen_vertex_face(true, w.ia[k], fi, w.xa[k]);
  }
  for (int fi = 0; fi < a.core.n_faces(); ++fi) {
    const PolyFace& f = a.core.faces()[fi];
    if (f.normal.dot(nA) < turn - 1e-9 || !face_candidate(f, w.ca)) continue;
    for (std::size_t k = 0; k < w.ib.size(); ++k) nar.gen_vertex_face(false, w.ib[k], fi, w.xb[k]);
  }
  w.ea.clear();
  w.eb.clear();
  for (int e = 0; e < a.core.n_edges(); ++e) {
    const auto& ed = a.core.edges()[e];
    if (w.ca[ed.v[0]] || w.ca[ed.v[1]]) w.ea.push_back(e);
  }
  for (int e = 0; e < b.core.n_edges(); ++e) {
    const auto& ed = b.core.edges()[e];
    if (w.cb[ed.v[0]] || w.cb[ed.v[1]]) w.eb.push_back(e);
  }
  // Edge pairs whose bounding spheres are farther apart than R cannot touch.
  w.ma.clear();
  w.mb.clear();
  w.ha.clear();
  w.hb.clear();
  // Only the part of an edge inside the band can touch: clip it to the band
  // (sign +1: n.x > lim for A, -1: n.x < lim for B) and bound that part.
  auto clipped = [&](const Vector3d& p, const Vector3d& q, double lim, double sign, std::vector<Vector3d>& m,
                     std::vector<double>& h) {
    const double hp = sign * (n.dot(p) - lim), hq = sign * (n.dot(q) - lim);
    Vector3d p0 = p, q0 = q;
    if (hp < 0) p0 = q + (p - q) * (hq / (hq - hp));
    if (hq < 0) q0 = p + (q - p) * (hp / (hp - hq));
    m.push_back(0.5 * (p0 + q0));
    h.push_back(0.5 * (q0 - p0).norm() + tol);
  };
  for (int e : w.ea) {
    const auto& ed = a.core.edges()[e];
    clipped(w.va[ed.v[0]], w.va[ed.v[1]], all ? -1e300 : beta - R - tol, 1.0, w.ma, w.ha);
  }
  for (int e : w.eb) {
    const auto& ed = b.core.edges()[e];
    clipped(w.vb[ed.v[0]], w.vb[ed.v[1]], all ? 1e300 : alpha + R + tol, -1.0, w.mb, w.hb);
  }
  for (std::size_t i = 0; i < w.ea.size(); ++i)
    for (std::size_t j = 0; j < w.eb.size(); ++j) {
      const double reach = w.ha[i] + w.hb[j] + R;
      if (!prune || (w.ma[i] - w.mb[j]).squaredNorm() < reach * reach) nar.gen_edge_edge(w.ea[i], w.eb[j]);
    }

  ContactFeature c;
  const std::size_t first = out.size();
  for (const auto& k : w.keys) {
    if (!nar.evaluate(k, c)) continue;
    c.id = k;
    c.point += pa.position;
    out.push_back(c);
    ++res.n_points;
    if (c.distance < res.min_distance) res.min_distance = c.distance, res.min_normal = c.normal;
  }
  nar.set_margins(out, first);
  return res;
}

ContactSummary contacts_impl(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b, const Pose& pb,
                             std::vector<ContactFeature>& out, SeparationCache* cache, bool prune) {
  ContactSummary sum;
  const Vector3d tB = pb.position - pa.position;
  const double R = a.radius + b.radius;
  const double centre = tB.norm();
  if (prune && centre >= a.bounding_radius + b.bounding_radius) {
    sum.stage = ContactStage::BoundingSphere;
    sum.core_distance = centre - (a.bounding_radius - a.radius) - (b.bounding_radius - b.radius);
    if (cache) cache->touching = false;
    return sum;
  }
  const Body A{&a.core, pa.orientation.toRotationMatrix(), Vector3d::Zero(), a.radius};
  const Body B{&b.core, pb.orientation.toRotationMatrix(), tB, b.radius};
  const double scale = a.bounding_radius + b.bounding_radius;
  const double tol = 1e-9 * scale;

  // Separation along an axis n (A to B): min over B of n.x minus max over A.
  auto separation = [&](const Vector3d& n, double& alpha, double& beta) {
    const int ia = support(a.core, A.R.transpose() * n);
    const int ib = support(b.core, B.R.transpose() * (-n));
    alpha = n.dot(A.R * a.core.vertices()[ia]);
    beta = n.dot(B.R * b.core.vertices()[ib] + tB);
    return beta - alpha;
  };
  Vector3d guess = centre > 0 ? Vector3d(tB / centre) : Vector3d::UnitZ();
  if (prune && cache && cache->axis.squaredNorm() > 0.5) {
    double al, be;
    const double sep = separation(cache->axis, al, be);
    if (sep >= R) {
      sum.stage = ContactStage::CachedAxis;
      sum.core_distance = sep;
      cache->touching = false;
      return sum;
    }
    guess = cache->axis;
    // Warm start of a pair that touched at the last call: the cached axis
    // still separates the cores (sep > 0 proves that they do not intersect),
    // so it serves as the direction of the feature stage, which is exact for
    // any direction, and GJK is skipped. The deepest point's normal is the
    // closest-points direction of this configuration: the next call's axis.
    // If no point is found the pair falls through to GJK as if not cached.
    if (cache->touching && sep > tol) {
      const std::size_t n0 = out.size();
      const FeatureResult fr = feature_stage(a, pa, b, A, B, guess, false, tol, true, out);
      if (fr.n_points > 0) {
        sum.stage = ContactStage::CachedFeatures;
        sum.n_points = fr.n_points;
        sum.core_distance = fr.min_distance;
        cache->axis = fr.min_normal;
        return sum;
      }
      out.resize(n0);
    }
  }
  GjkOut g;
  if (prune) {
    g = gjk(A, B, guess, R, 1e-12 * scale);
  } else {
    g.intersect = true;  // no direction: every feature is a candidate
  }
  Vector3d n = guess;
  if (!g.intersect && g.v.squaredNorm() > 0) n = g.v.normalized();
  if (cache) cache->axis = n;
  if (g.separated) {
    sum.stage = ContactStage::Gjk;
    sum.core_distance = g.lower;
    if (cache) cache->touching = false;
    return sum;
  }
  sum.stage = ContactStage::Features;
  sum.cores_intersect = prune && g.intersect;
  sum.core_distance = g.intersect ? 0.0 : g.v.norm();
  const FeatureResult fr = feature_stage(a, pa, b, A, B, n, g.intersect, tol, prune, out);
  sum.n_points = fr.n_points;
  // Intersecting cores give incomplete points: never warm-start from them.
  if (cache) cache->touching = fr.n_points > 0 && !g.intersect;
  return sum;
}

}  // namespace

ContactSummary polyhedron_contacts(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b,
                                   const Pose& pb, std::vector<ContactFeature>& out, SeparationCache* cache) {
  return contacts_impl(a, pa, b, pb, out, cache, true);
}

ContactSummary polyhedron_contacts_all_features(const SpheroPolyhedron& a, const Pose& pa,
                                                const SpheroPolyhedron& b, const Pose& pb,
                                                std::vector<ContactFeature>& out) {
  return contacts_impl(a, pa, b, pb, out, nullptr, false);
}

const char* contact_normal_name(ContactNormal n) { return n == ContactNormal::PerPair ? "pair" : "point"; }

ContactNormal parse_contact_normal(const std::string& text) {
  if (text == "point") return ContactNormal::PerPoint;
  if (text == "pair") return ContactNormal::PerPair;
  throw ConfigError("contact normal '" + text + "': expected 'point' (one normal per sub-element contact) or 'pair' "
                    "(one normal per particle pair)");
}

void apply_pair_normal(std::vector<ContactFeature>& out, std::size_t first) {
  if (out.size() < first + 2) return;
  Vector3d s = Vector3d::Zero();
  for (std::size_t c = first; c < out.size(); ++c) s += out[c].overlap * out[c].normal;
  const double len = s.norm();
  // Overlaps are > 0 and the normals of one convex contact patch lie within a
  // half-space, so the sum cannot vanish; the guard keeps a NaN out all the same.
  if (!(len > 0)) return;
  s /= len;
  for (std::size_t c = first; c < out.size(); ++c) out[c].normal = s;
}

void apply_point_merge(std::vector<ContactFeature>& out, double merge_length, std::size_t first) {
  const std::size_t n = out.size();
  if (!(merge_length > 0) || n < first + 2) return;
  const double inv = 1.0 / merge_length, inv2 = inv * inv;
  // Share of the spring before the kernel: the elastic energy (delta^2) of the point,
  // faded in over one merge length from its margin (smoothstep; edge-edge points born
  // beside a vertex-face point, ContactFeature::margin).
  auto energy = [inv](const ContactFeature& x) {
    const double m = std::min(x.margin * inv, 1.0);
    return (m > 0 ? m * m * (3 - 2 * m) : 0.0) * x.overlap * x.overlap;
  };
  for (std::size_t c = first; c < n; ++c) {
    double sum = 0, count = 0;
    for (std::size_t p = first; p < n; ++p) {
      const double s2 = (out[p].point - out[c].point).squaredNorm() * inv2;
      if (!(s2 < 1)) continue;
      const double k = (1 - s2) * (1 - s2);
      sum += k * energy(out[p]);
      count += k;
    }
    // A point whose neighbourhood has no share at all (every margin 0, or no
    // overlap, which the detection never returns) shares equally: count >= K(0) = 1.
    out[c].weight = sum > 0 ? energy(out[c]) / sum : 1.0 / count;
  }
}

double core_distance(const SpheroPolyhedron& a, const Pose& pa, const SpheroPolyhedron& b, const Pose& pb) {
  const Body A{&a.core, pa.orientation.toRotationMatrix(), Vector3d::Zero(), a.radius};
  const Body B{&b.core, pb.orientation.toRotationMatrix(), pb.position - pa.position, b.radius};
  const double scale = a.bounding_radius + b.bounding_radius;
  const Vector3d t = pb.position - pa.position;
  const Vector3d guess = t.norm() > 0 ? Vector3d(t.normalized()) : Vector3d::UnitZ();
  const GjkOut g = gjk(A, B, guess, std::numeric_limits<double>::infinity(), 1e-12 * scale);
  return g.intersect ? 0.0 : g.v.norm();
}

}  // namespace polyelastic
