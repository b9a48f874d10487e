#pragma once
// VTK XML PolyData (.vtp) and collection (.pvd) files of packings, written
// directly (no VTK library), following VTK's "XML File Formats" rules:
// <VTKFile type="PolyData" version="1.0" byte_order="LittleEndian"
// header_type="UInt64">, one <Piece>, arrays in ascii format, children of a
// Piece in the order PointData, CellData, Points, Verts, Lines, Strips, Polys,
// cell data ordered verts, lines, strips, polys. ParaView and VTK's
// vtkXMLPolyDataReader read them (tests/vis checks with python3-vtk9).
//
// Three files per frame (docs/formats.md "VTK output"):
//  - particles: spheres as vertices carrying radius and diameter (render with
//    ParaView's Glyph filter, scale by "diameter", or the Point Gaussian
//    representation); polyhedra as their real polygonal faces (one polygon per
//    face of geometry::ConvexPolyhedron, placed by each particle's pose);
//  - contacts: the force network as one line per force-bearing particle pair,
//    from the centre of i to the centre of the image of j it touches, with the
//    normal force, the contact type (1 simple, 2 double, 3 triple; paper Sect. 2,
//    Fig. 8) and the number of contact points as cell data (Fig. 8: Tube filter,
//    radius by "normal_force", colour by "contact_type");
//  - cell: the 12 edges of the periodic cell.
// Positions are wrapped into the primary cell; a contact line may leave the
// cell (it ends at the touching image), so that periodic contacts are drawn with
// their true length instead of across the box.
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "polyelastic/geometry/convex_polyhedron.hpp"
#include "polyelastic/geometry/periodic_cell.hpp"
#include "polyelastic/micro/contact_network.hpp"
#include "polyelastic/micro/microstructure.hpp"

namespace polyelastic::vis {

/// The particles of one frame, from any source (snapshot, LAMMPS dump, a
/// polyhedral engine). Either spheres (radii set) or polyhedra (shapes set).
struct ParticleFrame {
  PeriodicCell cell;
  /// Lower corner of the cell in the frame's coordinates (LAMMPS xlo ylo zlo;
  /// zero for polyelastic snapshots). Only shifts what is drawn.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double time = 0;                                ///< written as field data TimeValue
  std::vector<Eigen::Vector3d> positions;         ///< centres (centres of mass), relative to origin
  std::vector<long long> ids;                     ///< empty: 0 .. N-1
  std::vector<Eigen::Vector3d> velocities;        ///< optional
  std::vector<Eigen::Vector3d> angular_velocities;///< optional
  /// Spheres: one radius per particle.
  std::vector<double> radii;
  /// Polyhedra: shapes in their body frame (body origin = particle position),
  /// the shape of each particle (empty: shape 0 for all), a scale factor per
  /// particle (empty: 1) and the orientation (body to world) per particle.
  std::vector<ConvexPolyhedron> shapes;
  std::vector<int> shape_index;
  std::vector<double> scales;
  std::vector<Eigen::Quaterniond> orientations;

  int size() const { return static_cast<int>(positions.size()); }
  bool polyhedral() const { return !shapes.empty(); }
  /// Throws ConfigError on inconsistent sizes, an index out of range, both or
  /// neither of radii/shapes, non-finite values, non-positive radii or scales.
  void validate() const;
};

struct VtkOptions {
  int precision = 10;   ///< significant digits of floating-point values, in [3, 17] (17: exact)
  bool wrap = true;     ///< wrap centres into the primary cell
  void validate() const;  ///< throws ConfigError
};

/// Particles file. `micro` (optional, same particles) adds per-particle
/// "rattler" (UInt8) and "contacts" (force-bearing pairs, Int32).
std::string particles_vtp(const ParticleFrame& frame, const VtkOptions& opt = {},
                          const Microstructure* micro = nullptr);

/// Contact-force network: one line per force-bearing pair of `micro`
/// (micro = analyze(net)). Cell data: normal_force (sum over the pair's
/// points, force units of the network), contact_type, n_points, normal (unit,
/// from i to j), branch_length, id_i, id_j. Throws ConfigError if micro and
/// net do not belong together (a pair without any point in the network).
std::string contacts_vtp(const ContactNetwork& net, const Microstructure& micro,
                         const std::vector<long long>& ids = {}, const VtkOptions& opt = {},
                         const Eigen::Vector3d& origin = Eigen::Vector3d::Zero(), double time = 0);

/// The 12 edges of the cell (8 points, 12 lines).
std::string cell_vtp(const PeriodicCell& cell, const Eigen::Vector3d& origin = Eigen::Vector3d::Zero(),
                     const VtkOptions& opt = {});

/// A ParaView collection: one DataSet per (timestep, file); file names are
/// written as given (make them relative to the .pvd's folder).
struct PvdEntry {
  double timestep = 0;
  std::string file;
};
std::string pvd(const std::vector<PvdEntry>& entries);

struct FramePaths {
  std::string particles, contacts, cell;  ///< contacts empty when no network was given
};

/// Writes PREFIX-particles.vtp, PREFIX-contacts.vtp (when net and micro are
/// given) and PREFIX-cell.vtp, each atomically. Creates PREFIX's folder.
FramePaths write_frame(const std::string& prefix, const ParticleFrame& frame, const ContactNetwork* net,
                       const Microstructure* micro, const VtkOptions& opt = {});

}  // namespace polyelastic::vis
