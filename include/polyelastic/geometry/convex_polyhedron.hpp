#pragma once
// Convex polyhedra for the DEM engine (DESIGN.md "The DEM engine", paper Sect. 2):
// topology (vertices, unique edges with their two faces, polygonal faces with
// outward normals), mass properties of the uniform solid, and shape files.
//
// Faces are maximal planar polygons: coplanar hull triangles are merged, so a
// cube has 6 squares and a dodecahedron 12 pentagons. That matters for the
// contact model: a fake edge inside a flat face would create edge-edge contact
// points that the real shape does not have.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace polyelastic {

struct PolyEdge {
  int v[2] = {-1, -1};  ///< end vertices
  /// Adjacent faces: v[0] -> v[1] runs counter-clockwise (seen from outside) in f[0].
  int f[2] = {-1, -1};
  /// In-plane unit normals of this edge, pointing out of f[0] and out of f[1]:
  /// a point x lies beyond the edge, outside face f[k], when side[k].(x - v0) > 0.
  Eigen::Vector3d side[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
};

struct PolyFace {
  std::vector<int> v;       ///< vertex loop, counter-clockwise seen from outside
  std::vector<int> edges;   ///< edges[k] joins v[k] and v[k+1]
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< outward unit normal
  double offset = 0;        ///< plane: normal.x = offset
  /// In-plane outward unit normals of the sides: x projects inside the face
  /// when side_normal[k].x <= side_offset[k] for every k.
  std::vector<Eigen::Vector3d> side_normal;
  std::vector<double> side_offset;
};

/// Mass properties of the uniform solid of unit density.
struct MassProperties {
  double volume = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();  ///< about the centroid, per unit density
  Eigen::Vector3d principal_moments = Eigen::Vector3d::Zero();  ///< ascending
  /// Columns are the principal axes (right-handed rotation). Where moments are
  /// degenerate (all regular solids: isotropic inertia) the file's axes are
  /// kept, so normalizing a regular solid does not rotate it arbitrarily.
  Eigen::Matrix3d principal_axes = Eigen::Matrix3d::Identity();
};

class ConvexPolyhedron {
 public:
  /// Convex hull of points (tolerances relative to the size of the point set).
  /// Points strictly inside the hull, or on its faces or edges, are dropped.
  /// Throws InputError(source, 0, ...) for fewer than 4 points, duplicate,
  /// collinear or coplanar point sets.
  static ConvexPolyhedron from_points(const std::vector<Eigen::Vector3d>& points,
                                      const std::string& source = "<points>");
  /// Polyhedron with the given faces (vertex loops, any orientation). Checks:
  /// indices, planarity, closed 2-manifold, convexity, every point used.
  /// Coplanar adjacent faces are merged. Throws InputError(source, 0, ...).
  static ConvexPolyhedron from_faces(const std::vector<Eigen::Vector3d>& points,
                                     const std::vector<std::vector<int>>& faces,
                                     const std::string& source = "<faces>");

  const std::vector<Eigen::Vector3d>& vertices() const { return vertices_; }
  const std::vector<PolyEdge>& edges() const { return edges_; }
  const std::vector<PolyFace>& faces() const { return faces_; }
  /// Vertices joined to vertex k by an edge, and those edges.
  const std::vector<int>& neighbours(int k) const { return neighbours_[k]; }
  const std::vector<int>& vertex_edges(int k) const { return vertex_edges_[k]; }
  int n_vertices() const { return static_cast<int>(vertices_.size()); }
  int n_edges() const { return static_cast<int>(edges_.size()); }
  int n_faces() const { return static_cast<int>(faces_.size()); }

  const MassProperties& mass() const { return mass_; }
  double volume() const { return mass_.volume; }
  const Eigen::Vector3d& centroid() const { return mass_.centroid; }
  const Eigen::Matrix3d& inertia() const { return mass_.inertia; }
  /// Diameter of the sphere of equal volume (DESIGN.md unit of length).
  double equal_volume_diameter() const;
  /// Largest distance from the centroid to a vertex.
  double circumradius() const;
  double surface_area() const;
  /// Sum over edges of length x exterior dihedral angle / 2: the r^2 term of
  /// the Steiner volume of the Minkowski sum with a sphere.
  double mean_width_term() const;

  /// x' = scale * R (x - c) applied to every vertex (R a rotation).
  ConvexPolyhedron transformed(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& centre,
                               double scale) const;
  /// Copy centred at the centroid, in its principal axes, scaled so that the
  /// equal-volume diameter is 1.
  ConvexPolyhedron normalized() const;

  const std::string& name() const { return name_; }
  void set_name(std::string n) { name_ = std::move(n); }

 private:
  friend ConvexPolyhedron read_shape_file(const std::string& path);
  // Builds topology and mass properties from vertices and merged face loops.
  void build(std::vector<Eigen::Vector3d> verts, std::vector<std::vector<int>> loops);

  std::string name_;
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<PolyEdge> edges_;
  std::vector<PolyFace> faces_;
  std::vector<std::vector<int>> neighbours_, vertex_edges_;
  MassProperties mass_;
};

/// Reads a shape file (docs/formats.md "Shape files"). Every error is an
/// InputError naming the file and, where there is one, the line.
ConvexPolyhedron read_shape_file(const std::string& path);

/// The shape directory shipped with the sources (data/shapes), fixed at build time.
std::string default_shape_dir();

/// A shape by name ("dodecahedron" -> <shape_dir>/dodecahedron.txt) or, when
/// the argument names an existing file or contains '/' or ends in ".txt",
/// by path. Empty shape_dir means default_shape_dir(). Unknown names give an
/// InputError listing the shipped shapes.
ConvexPolyhedron shape_by_name(const std::string& name_or_path,
                               const std::string& shape_dir = "");

}  // namespace polyelastic
