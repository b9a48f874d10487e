#include "polyelastic/geometry/convex_polyhedron.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <numeric>
#include <set>
#include <sstream>
#include <utility>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"

#ifndef POLYELASTIC_SHAPE_DIR
#define POLYELASTIC_SHAPE_DIR "data/shapes"
#endif

namespace polyelastic {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

// Tolerances relative to the size of the point set (largest distance from
// their mean). Visibility: a point this close to a hull plane is on it.
// Coplanarity: hull triangles (or given faces) this close to a common plane
// form one face; it is looser so that coordinates typed with ~8 digits still
// give a cube 6 squares.
constexpr double kVisibleTol = 1e-10;
constexpr double kPlaneTol = 1e-7;
constexpr double kDegenerateTol = 1e-9;

// A defect of a point set or face list, located by point or face index; the
// callers turn it into an InputError with file and line.
struct ShapeDefect {
  int point = -1;
  int face = -1;
  std::string message;
};

double point_set_scale(const std::vector<Vector3d>& p) {
  Vector3d mean = Vector3d::Zero();
  for (const auto& x : p) mean += x;
  mean /= static_cast<double>(p.size());
  double s = 0;
  for (const auto& x : p) s = std::max(s, (x - mean).norm());
  return s;
}

void check_points(const std::vector<Vector3d>& p) {
  if (p.size() < 4)
    throw ShapeDefect{-1, -1,
                      "a polyhedron needs at least 4 points, got " + std::to_string(p.size())};
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!p[i].allFinite()) throw ShapeDefect{static_cast<int>(i), -1, "coordinate is not finite"};
  const double scale = point_set_scale(p);
  // Sorting by x keeps the duplicate search O(n log n) for large user files.
  std::vector<int> order(p.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return p[a].x() < p[b].x(); });
  const double tol = kDegenerateTol * scale;
  for (std::size_t a = 0; a < order.size(); ++a)
    for (std::size_t b = a + 1; b < order.size() && p[order[b]].x() - p[order[a]].x() <= tol; ++b)
      if ((p[order[a]] - p[order[b]]).norm() <= tol) {
        const int first = std::min(order[a], order[b]), second = std::max(order[a], order[b]);
        throw ShapeDefect{second, -1, "duplicate point (same as point " + std::to_string(first) + ")"};
      }
}

struct Tri {
  int v[3];
  Vector3d n;
  double off;
  bool alive;
};

Tri make_tri(const std::vector<Vector3d>& p, int a, int b, int c) {
  Tri t{{a, b, c}, Vector3d::Zero(), 0.0, true};
  const Vector3d cr = (p[b] - p[a]).cross(p[c] - p[a]);
  const double len = cr.norm();
  if (!(len > 0)) throw NumericalError("convex hull: degenerate triangle (points nearly collinear)");
  t.n = cr / len;
  t.off = t.n.dot(p[a]);
  return t;
}

std::int64_t edge_key(int a, int b) { return (static_cast<std::int64_t>(a) << 32) | static_cast<std::uint32_t>(b); }

// Incremental hull with a tolerance: a point within kVisibleTol of every
// plane it does not see is taken as inside, so coplanar and nearly coplanar
// points never create slivers. Points are inserted outermost first, which
// inserts corners before points on edges and faces.
std::vector<Tri> hull_triangles(const std::vector<Vector3d>& p) {
  const double scale = point_set_scale(p);
  const int n = static_cast<int>(p.size());
  // Initial tetrahedron from extreme points.
  int i0 = 0;
  for (int i = 1; i < n; ++i)
    if (p[i].x() < p[i0].x()) i0 = i;
  int i1 = -1;
  double best = -1;
  for (int i = 0; i < n; ++i)
    if ((p[i] - p[i0]).norm() > best) best = (p[i] - p[i0]).norm(), i1 = i;
  const Vector3d u = (p[i1] - p[i0]).normalized();
  int i2 = -1;
  best = -1;
  for (int i = 0; i < n; ++i) {
    const double d = (p[i] - p[i0]).cross(u).norm();
    if (d > best) best = d, i2 = i;
  }
  if (best <= kDegenerateTol * scale) throw ShapeDefect{-1, -1, "all points are collinear"};
  const Vector3d nrm = (p[i1] - p[i0]).cross(p[i2] - p[i0]).normalized();
  int i3 = -1;
  best = -1;
  for (int i = 0; i < n; ++i) {
    const double d = std::abs(nrm.dot(p[i] - p[i0]));
    if (d > best) best = d, i3 = i;
  }
  if (best <= kDegenerateTol * scale)
    throw ShapeDefect{-1, -1, "all points are coplanar: the polyhedron has no volume"};

  const Vector3d inside = (p[i0] + p[i1] + p[i2] + p[i3]) / 4.0;
  std::vector<Tri> tris;
  auto add = [&](int a, int b, int c) {
    Tri t = make_tri(p, a, b, c);
    if (t.n.dot(inside) > t.off) t = make_tri(p, a, c, b);
    tris.push_back(t);
  };
  add(i0, i1, i2);
  add(i0, i1, i3);
  add(i0, i2, i3);
  add(i1, i2, i3);

  std::vector<int> order;
  for (int i = 0; i < n; ++i)
    if (i != i0 && i != i1 && i != i2 && i != i3) order.push_back(i);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return (p[a] - inside).squaredNorm() > (p[b] - inside).squaredNorm();
  });
  const double eps = kVisibleTol * scale;
  std::set<std::int64_t> visible_edges;
  std::vector<int> visible;
  for (int q : order) {
    visible.clear();
    for (int t = 0; t < static_cast<int>(tris.size()); ++t)
      if (tris[t].alive && tris[t].n.dot(p[q]) - tris[t].off > eps) visible.push_back(t);
    if (visible.empty()) continue;
    visible_edges.clear();
    for (int t : visible)
      for (int k = 0; k < 3; ++k) visible_edges.insert(edge_key(tris[t].v[k], tris[t].v[(k + 1) % 3]));
    for (int t : visible) tris[t].alive = false;
    // Horizon: edges of the visible region whose twin belongs to a face that stays.
    for (int t : visible)
      for (int k = 0; k < 3; ++k) {
        const int a = tris[t].v[k], b = tris[t].v[(k + 1) % 3];
        if (!visible_edges.count(edge_key(b, a))) tris.push_back(make_tri(p, a, b, q));
      }
  }
  std::vector<Tri> out;
  for (const auto& t : tris)
    if (t.alive) out.push_back(t);
  return out;
}

// Merges coplanar adjacent triangles into polygonal loops by region growing
// from the largest triangle, every member within tol of the seed's plane (so a
// slowly curving surface is not chained into one bent face).
std::vector<std::vector<int>> merge_coplanar(const std::vector<Vector3d>& p, const std::vector<Tri>& tris,
                                             double tol) {
  std::map<std::int64_t, int> owner;
  for (int t = 0; t < static_cast<int>(tris.size()); ++t)
    for (int k = 0; k < 3; ++k) {
      const auto key = edge_key(tris[t].v[k], tris[t].v[(k + 1) % 3]);
      if (!owner.emplace(key, t).second)
        throw NumericalError("convex hull: an edge is used twice in the same direction");
    }
  auto area = [&](const Tri& t) { return (p[t.v[1]] - p[t.v[0]]).cross(p[t.v[2]] - p[t.v[0]]).norm(); };
  std::vector<int> order(tris.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return area(tris[a]) > area(tris[b]); });
  std::vector<int> region(tris.size(), -1);
  std::vector<std::vector<int>> loops;
  for (int seed : order) {
    if (region[seed] >= 0) continue;
    const int r = static_cast<int>(loops.size());
    const Vector3d n = tris[seed].n;
    const double off = tris[seed].off;
    std::vector<int> members{seed}, stack{seed};
    region[seed] = r;
    while (!stack.empty()) {
      const int t = stack.back();
      stack.pop_back();
      for (int k = 0; k < 3; ++k) {
        const auto it = owner.find(edge_key(tris[t].v[(k + 1) % 3], tris[t].v[k]));
        if (it == owner.end()) throw NumericalError("convex hull: the surface is not closed");
        const int o = it->second;
        if (region[o] >= 0 || tris[o].n.dot(n) <= 0) continue;
        bool flat = true;
        for (int m = 0; m < 3; ++m) flat = flat && std::abs(n.dot(p[tris[o].v[m]]) - off) <= tol;
        if (!flat) continue;
        region[o] = r;
        members.push_back(o);
        stack.push_back(o);
      }
    }
    // Boundary of the region: directed edges whose twin lies outside it.
    std::map<int, int> next;
    for (int t : members)
      for (int k = 0; k < 3; ++k) {
        const int a = tris[t].v[k], b = tris[t].v[(k + 1) % 3];
        const auto it = owner.find(edge_key(b, a));
        if (region[it->second] != r)
          if (!next.emplace(a, b).second) throw NumericalError("convex hull: a merged face is not a simple polygon");
      }
    std::vector<int> loop;
    int v = next.begin()->first;
    do {
      loop.push_back(v);
      const auto it = next.find(v);
      if (it == next.end() || loop.size() > next.size())
        throw NumericalError("convex hull: a merged face boundary is not one loop");
      v = it->second;
    } while (v != loop.front());
    if (loop.size() != next.size()) throw NumericalError("convex hull: a merged face has more than one boundary");
    loops.push_back(loop);
  }
  return loops;
}

// Drops from the loops vertices that lie on fewer than 3 faces: they sit on
// an edge between two faces (collinear with their neighbours).
void drop_edge_points(std::vector<std::vector<int>>& loops, int n_points) {
  std::vector<int> count(n_points, 0);
  for (const auto& l : loops)
    for (int v : l) ++count[v];
  for (auto& l : loops) l.erase(std::remove_if(l.begin(), l.end(), [&](int v) { return count[v] < 3; }), l.end());
}

Vector3d newell_normal(const std::vector<Vector3d>& p, const std::vector<int>& loop) {
  Vector3d n = Vector3d::Zero();
  for (std::size_t k = 0; k < loop.size(); ++k) {
    const Vector3d& a = p[loop[k]];
    const Vector3d& b = p[loop[(k + 1) % loop.size()]];
    n += a.cross(b);
  }
  return n;
}

std::vector<std::vector<int>> hull_loops(const std::vector<Vector3d>& p) {
  check_points(p);
  auto tris = hull_triangles(p);
  auto loops = merge_coplanar(p, tris, kPlaneTol * point_set_scale(p));
  drop_edge_points(loops, static_cast<int>(p.size()));
  return loops;
}

// Validates a given face list and returns the merged loops (see from_faces).
std::vector<std::vector<int>> given_loops(const std::vector<Vector3d>& p, std::vector<std::vector<int>> faces) {
  check_points(p);
  const int n = static_cast<int>(p.size());
  const double scale = point_set_scale(p);
  const double tol = kPlaneTol * scale;
  std::vector<char> used(n, 0);
  Vector3d inside = Vector3d::Zero();
  for (const auto& x : p) inside += x;
  inside /= n;
  for (int f = 0; f < static_cast<int>(faces.size()); ++f) {
    auto& l = faces[f];
    if (l.size() < 3) throw ShapeDefect{-1, f, "a face needs at least 3 vertices"};
    for (int v : l) {
      if (v < 0 || v >= n)
        throw ShapeDefect{-1, f, "vertex index " + std::to_string(v) + " out of range [0, " + std::to_string(n - 1) + "]"};
      if (std::count(l.begin(), l.end(), v) > 1)
        throw ShapeDefect{-1, f, "vertex " + std::to_string(v) + " appears twice in the face"};
      used[v] = 1;
    }
    Vector3d nr = newell_normal(p, l);
    if (!(nr.norm() > kDegenerateTol * scale * scale)) throw ShapeDefect{-1, f, "the face has no area"};
    nr.normalize();
    double off = 0;
    for (int v : l) off += nr.dot(p[v]);
    off /= static_cast<double>(l.size());
    if (nr.dot(inside) > off) {
      std::reverse(l.begin(), l.end());
      nr = -nr;
      off = -off;
    }
    for (int v : l)
      if (std::abs(nr.dot(p[v]) - off) > tol) throw ShapeDefect{-1, f, "the face is not planar"};
    for (std::size_t k = 0; k < l.size(); ++k) {
      const Vector3d e0 = p[l[(k + 1) % l.size()]] - p[l[k]];
      const Vector3d e1 = p[l[(k + 2) % l.size()]] - p[l[(k + 1) % l.size()]];
      if (e0.cross(e1).dot(nr) < -tol * scale)
        throw ShapeDefect{-1, f, "the face is not a convex polygon (vertices out of order?)"};
    }
    for (int v = 0; v < n; ++v)
      if (nr.dot(p[v]) - off > tol)
        throw ShapeDefect{v, f, "the shape is not convex: point " + std::to_string(v) +
                                    " lies in front of the plane of this face"};
  }
  for (int v = 0; v < n; ++v)
    if (!used[v]) throw ShapeDefect{v, -1, "the point is not used by any face"};
  // Closed 2-manifold: every directed edge once, with its twin once.
  std::map<std::int64_t, int> owner;
  for (int f = 0; f < static_cast<int>(faces.size()); ++f)
    for (std::size_t k = 0; k < faces[f].size(); ++k) {
      const int a = faces[f][k], b = faces[f][(k + 1) % faces[f].size()];
      if (!owner.emplace(edge_key(a, b), f).second)
        throw ShapeDefect{-1, f, "edge " + std::to_string(a) + "-" + std::to_string(b) + " is shared by more than two faces"};
    }
  for (const auto& [key, f] : owner) {
    const int a = static_cast<int>(key >> 32), b = static_cast<int>(key & 0xffffffff);
    if (!owner.count(edge_key(b, a)))
      throw ShapeDefect{-1, f, "edge " + std::to_string(a) + "-" + std::to_string(b) + " has no neighbouring face: the surface is not closed"};
  }
  // Fan triangles through the common merge so coplanar neighbours become one face.
  std::vector<Tri> tris;
  for (const auto& l : faces)
    for (std::size_t k = 1; k + 1 < l.size(); ++k) {
      Tri t{{l[0], l[k], l[k + 1]}, Vector3d::Zero(), 0, true};
      Vector3d nr = newell_normal(p, l).normalized();
      t.n = nr;
      t.off = nr.dot(p[l[0]]);
      tris.push_back(t);
    }
  auto loops = merge_coplanar(p, tris, tol);
  drop_edge_points(loops, n);
  return loops;
}

// Throws a ShapeDefect for the first point that is not a vertex of the loops.
void require_all_vertices(const std::vector<Vector3d>& p, const std::vector<std::vector<int>>& loops) {
  std::vector<char> used(p.size(), 0);
  for (const auto& l : loops)
    for (int v : l) used[v] = 1;
  for (std::size_t v = 0; v < p.size(); ++v)
    if (!used[v])
      throw ShapeDefect{static_cast<int>(v), -1,
                        "the point is not a vertex of the convex polyhedron (it lies inside it, or on one "
                        "of its faces or edges)"};
}

std::string defect_text(const ShapeDefect& d) {
  std::string where;
  if (d.face >= 0) where += "face " + std::to_string(d.face) + ": ";
  if (d.point >= 0 && d.face < 0) where += "point " + std::to_string(d.point) + ": ";
  return where + d.message;
}

}  // namespace

// ---------------------------------------------------------------------------

ConvexPolyhedron ConvexPolyhedron::from_points(const std::vector<Vector3d>& points, const std::string& source) {
  try {
    ConvexPolyhedron poly;
    poly.build(points, hull_loops(points));
    poly.name_ = source;
    return poly;
  } catch (const ShapeDefect& d) {
    throw InputError(source, 0, defect_text(d));
  }
}

ConvexPolyhedron ConvexPolyhedron::from_faces(const std::vector<Vector3d>& points,
                                              const std::vector<std::vector<int>>& faces,
                                              const std::string& source) {
  try {
    ConvexPolyhedron poly;
    auto loops = given_loops(points, faces);
    require_all_vertices(points, loops);
    poly.build(points, std::move(loops));
    poly.name_ = source;
    return poly;
  } catch (const ShapeDefect& d) {
    throw InputError(source, 0, defect_text(d));
  }
}

void ConvexPolyhedron::build(std::vector<Vector3d> verts, std::vector<std::vector<int>> loops) {
  // Compact the vertex numbering to the vertices actually used, in input order.
  std::vector<int> remap(verts.size(), -1);
  for (const auto& l : loops)
    for (int v : l) remap[v] = 0;
  vertices_.clear();
  for (std::size_t v = 0; v < verts.size(); ++v)
    if (remap[v] == 0) {
      remap[v] = static_cast<int>(vertices_.size());
      vertices_.push_back(verts[v]);
    }
  const int nv = n_vertices();
  faces_.clear();
  edges_.clear();
  std::map<std::int64_t, int> edge_of;  // undirected (min, max) -> edge index
  for (auto& l : loops) {
    PolyFace f;
    for (int v : l) f.v.push_back(remap[v]);
    f.normal = newell_normal(vertices_, f.v).normalized();
    f.offset = 0;
    for (int v : f.v) f.offset += f.normal.dot(vertices_[v]);
    f.offset /= static_cast<double>(f.v.size());
    faces_.push_back(std::move(f));
  }
  for (int fi = 0; fi < n_faces(); ++fi) {
    PolyFace& f = faces_[fi];
    const int m = static_cast<int>(f.v.size());
    for (int k = 0; k < m; ++k) {
      const int a = f.v[k], b = f.v[(k + 1) % m];
      const Vector3d side = (vertices_[b] - vertices_[a]).cross(f.normal).normalized();
      f.side_normal.push_back(side);
      f.side_offset.push_back(side.dot(vertices_[a]));
      const auto key = edge_key(std::min(a, b), std::max(a, b));
      auto it = edge_of.find(key);
      if (it == edge_of.end()) {
        PolyEdge e;
        e.v[0] = a;
        e.v[1] = b;
        e.f[0] = fi;
        e.side[0] = side;
        it = edge_of.emplace(key, n_edges()).first;
        edges_.push_back(e);
      } else {
        PolyEdge& e = edges_[it->second];
        if (e.f[1] >= 0 || e.v[0] != b) throw NumericalError("polyhedron: inconsistent face orientation");
        e.f[1] = fi;
        e.side[1] = side;
      }
      f.edges.push_back(it->second);
    }
  }
  for (const auto& e : edges_)
    if (e.f[1] < 0) throw NumericalError("polyhedron: open edge");
  if (nv - n_edges() + n_faces() != 2) throw NumericalError("polyhedron: Euler characteristic is not 2");
  neighbours_.assign(nv, {});
  vertex_edges_.assign(nv, {});
  for (int k = 0; k < n_edges(); ++k) {
    const auto& e = edges_[k];
    neighbours_[e.v[0]].push_back(e.v[1]);
    neighbours_[e.v[1]].push_back(e.v[0]);
    vertex_edges_[e.v[0]].push_back(k);
    vertex_edges_[e.v[1]].push_back(k);
  }

  // Mass properties by tetrahedra from an interior reference point (exact for
  // a polyhedron): int x x^T over a tetrahedron with a vertex at the origin is
  // V/20 (sum v v^T + (sum v)(sum v)^T).
  Vector3d ref = Vector3d::Zero();
  for (const auto& x : vertices_) ref += x;
  ref /= nv;
  double vol = 0;
  Vector3d first = Vector3d::Zero();
  Matrix3d second = Matrix3d::Zero();
  for (const auto& f : faces_)
    for (std::size_t k = 1; k + 1 < f.v.size(); ++k) {
      const Vector3d a = vertices_[f.v[0]] - ref, b = vertices_[f.v[k]] - ref, c = vertices_[f.v[k + 1]] - ref;
      const double v6 = a.dot(b.cross(c));
      const double vt = v6 / 6.0;
      const Vector3d s = a + b + c;
      vol += vt;
      first += vt * s / 4.0;
      second += vt / 20.0 * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
    }
  if (!(vol > 0)) throw NumericalError("polyhedron: non-positive volume");
  const Vector3d cr = first / vol;
  const Matrix3d cov = second - vol * cr * cr.transpose();
  mass_.volume = vol;
  mass_.centroid = ref + cr;
  mass_.inertia = cov.trace() * Matrix3d::Identity() - cov;

  Eigen::SelfAdjointEigenSolver<Matrix3d> es(mass_.inertia);
  const Vector3d lam = es.eigenvalues();
  Matrix3d ev = es.eigenvectors();
  mass_.principal_moments = lam;
  const double tol = 1e-9 * std::abs(lam[2]);
  auto in_plane_axis = [](const Vector3d& u) {
    // The file axis most perpendicular to u, projected onto the plane normal to u.
    int k = 0;
    for (int j = 1; j < 3; ++j)
      if (std::abs(u[j]) < std::abs(u[k])) k = j;
    Vector3d w = Vector3d::Unit(k) - u[k] * u;
    return Vector3d(w.normalized());
  };
  Matrix3d axes;
  if (lam[2] - lam[0] <= tol) {
    axes.setIdentity();
  } else if (lam[1] - lam[0] <= tol) {
    Vector3d u = ev.col(2);
    if (u.cwiseAbs().maxCoeff() != u.maxCoeff()) u = -u;
    const Vector3d w = in_plane_axis(u);
    axes.col(0) = w;
    axes.col(1) = u.cross(w);
    axes.col(2) = u;
  } else if (lam[2] - lam[1] <= tol) {
    Vector3d u = ev.col(0);
    if (u.cwiseAbs().maxCoeff() != u.maxCoeff()) u = -u;
    const Vector3d w = in_plane_axis(u);
    axes.col(0) = u;
    axes.col(1) = w;
    axes.col(2) = u.cross(w);
  } else {
    for (int j = 0; j < 3; ++j) {
      Vector3d c = ev.col(j);
      Eigen::Index imax;
      c.cwiseAbs().maxCoeff(&imax);
      if (c[imax] < 0) c = -c;
      axes.col(j) = c;
    }
    if (axes.determinant() < 0) axes.col(2) = -axes.col(2);
  }
  mass_.principal_axes = axes;
}

double ConvexPolyhedron::equal_volume_diameter() const { return std::cbrt(6.0 * volume() / M_PI); }

double ConvexPolyhedron::circumradius() const {
  double r = 0;
  for (const auto& x : vertices_) r = std::max(r, (x - centroid()).norm());
  return r;
}

double ConvexPolyhedron::surface_area() const {
  double a = 0;
  for (const auto& f : faces_) a += 0.5 * newell_normal(vertices_, f.v).norm();
  return a;
}

double ConvexPolyhedron::mean_width_term() const {
  double m = 0;
  for (const auto& e : edges_) {
    const double c = std::clamp(faces_[e.f[0]].normal.dot(faces_[e.f[1]].normal), -1.0, 1.0);
    m += 0.5 * (vertices_[e.v[1]] - vertices_[e.v[0]]).norm() * std::acos(c);
  }
  return m;
}

ConvexPolyhedron ConvexPolyhedron::transformed(const Matrix3d& rotation, const Vector3d& centre,
                                               double scale) const {
  if (!(scale > 0)) throw ConfigError("polyhedron transform: scale must be positive");
  if (!((rotation * rotation.transpose() - Matrix3d::Identity()).norm() < 1e-9 && rotation.determinant() > 0))
    throw ConfigError("polyhedron transform: not a rotation matrix");
  std::vector<Vector3d> v;
  v.reserve(vertices_.size());
  for (const auto& x : vertices_) v.push_back(scale * (rotation * (x - centre)));
  std::vector<std::vector<int>> loops;
  for (const auto& f : faces_) loops.push_back(f.v);
  ConvexPolyhedron out;
  out.build(std::move(v), std::move(loops));
  out.name_ = name_;
  return out;
}

ConvexPolyhedron ConvexPolyhedron::normalized() const {
  return transformed(mass_.principal_axes.transpose(), centroid(), 1.0 / equal_volume_diameter());
}

// ---------------------------------------------------------------------------
// Shape files.

ConvexPolyhedron read_shape_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, 0, "cannot open shape file");
  std::vector<Vector3d> points;
  std::vector<std::size_t> point_line;
  std::vector<std::vector<int>> faces;
  std::vector<std::size_t> face_line;
  std::string line;
  std::size_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    std::istringstream ss(line);
    std::vector<std::string> tok;
    for (std::string t; ss >> t;) tok.push_back(t);
    if (tok.empty()) continue;
    if (tok[0] == "f") {
      if (tok.size() < 4) throw InputError(path, lineno, "a face line needs at least 3 vertex indices: f i j k ...");
      std::vector<int> f;
      for (std::size_t k = 1; k < tok.size(); ++k) {
        std::size_t used = 0;
        long idx = -1;
        try {
          idx = std::stol(tok[k], &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used != tok[k].size() || idx < 0)
          throw InputError(path, lineno, "face vertex index '" + tok[k] + "' is not a non-negative integer");
        f.push_back(static_cast<int>(idx));
      }
      faces.push_back(std::move(f));
      face_line.push_back(lineno);
      continue;
    }
    std::size_t first = (tok[0] == "v") ? 1 : 0;
    if (tok.size() - first != 3)
      throw InputError(path, lineno, "expected a vertex 'x y z' (or 'v x y z') or a face 'f i j k ...'");
    Vector3d x;
    for (int k = 0; k < 3; ++k) x[k] = parse_number(tok[first + k], path, lineno, "vertex coordinate");
    if (!faces.empty()) throw InputError(path, lineno, "vertices must come before the faces");
    points.push_back(x);
    point_line.push_back(lineno);
  }
  if (in.bad()) throw InputError(path, lineno, "read error");
  auto where = [&](const ShapeDefect& d) -> std::size_t {
    if (d.face >= 0 && d.face < static_cast<int>(face_line.size())) return face_line[d.face];
    if (d.point >= 0 && d.point < static_cast<int>(point_line.size())) return point_line[d.point];
    return 0;
  };
  ConvexPolyhedron poly;
  try {
    auto loops = faces.empty() ? hull_loops(points) : given_loops(points, faces);
    // Every listed point must be a vertex: a point that falls inside is most
    // likely a typing error, and silently dropping it would change the shape.
    require_all_vertices(points, loops);
    poly.build(points, std::move(loops));
  } catch (const ShapeDefect& d) {
    std::string msg = d.message;
    if (d.point >= 0 && d.face >= 0 && d.point < static_cast<int>(point_line.size()))
      msg += " (point on line " + std::to_string(point_line[d.point]) + ")";
    throw InputError(path, where(d), msg);
  }
  std::string stem = path;
  const auto slash = stem.find_last_of('/');
  if (slash != std::string::npos) stem.erase(0, slash + 1);
  const auto dot = stem.rfind('.');
  if (dot != std::string::npos && dot > 0) stem.erase(dot);
  poly.set_name(stem);
  return poly;
}

std::string default_shape_dir() { return POLYELASTIC_SHAPE_DIR; }

ConvexPolyhedron shape_by_name(const std::string& name_or_path, const std::string& shape_dir) {
  const bool looks_like_path = name_or_path.find('/') != std::string::npos ||
                               (name_or_path.size() > 4 && name_or_path.rfind(".txt") == name_or_path.size() - 4);
  if (looks_like_path || std::ifstream(name_or_path).good()) return read_shape_file(name_or_path);
  const std::string dir = shape_dir.empty() ? default_shape_dir() : shape_dir;
  const std::string file = dir + "/" + name_or_path + ".txt";
  if (!std::ifstream(file).good())
    throw InputError(name_or_path, 0,
                     "unknown shape (not a file, and no " + file +
                         "); shipped shapes: tetrahedron, cube, octahedron, dodecahedron, icosahedron");
  return read_shape_file(file);
}

}  // namespace polyelastic
