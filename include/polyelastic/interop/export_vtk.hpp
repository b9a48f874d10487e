#pragma once
// VTK files of packings from the project's files (`polyelastic export-vtk`,
// `simulate ... --vtk EVERY`): a snapshot or a LAMMPS dump is loaded, its
// contact network built and analysed (micro::analyze: contact types, rattlers),
// and written by vis/vtk.hpp.
//
// Where polyhedra plug in: a polyhedral scene fills a vis::ParticleFrame with
// its shape(s) and poses (positions + orientations) and a ContactNetwork with
// one point per sub-element contact; everything after load is shape-agnostic.
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/protocol.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/dem/triaxial.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/geometry/convex_polyhedron.hpp"
#include "polyelastic/interop/packing_files.hpp"
#include "polyelastic/micro/microstructure.hpp"
#include "polyelastic/vis/vtk.hpp"

namespace polyelastic::interop {

// Polyhedral scenes (branch polyengine: Scene::shape, Scene::rounding and
// quaternions w x y z in SphereParticles::q) are drawn as their shape, the
// equal-volume polyhedron of d = 1 (the sphero-polyhedron core plus r_s has the
// same volume), placed by each pose. Detected at compile time so that this
// file builds against both the sphere-only and the polyhedral Scene.
template <class S, class = void>
struct HasPolyhedra : std::false_type {};
template <class S>
struct HasPolyhedra<S, std::void_t<decltype(std::declval<const S&>().shape), decltype(std::declval<const S&>().rounding),
                                   decltype(std::declval<const S&>().particles.q)>> : std::true_type {};

/// Replaces the spheres of a frame filled from `scene` by the polyhedra of a
/// polyhedral scene; leaves sphere scenes (and scene types without polyhedra) alone.
template <class S>
void add_polyhedra(const S& scene, vis::ParticleFrame& f) {
  if constexpr (HasPolyhedra<S>::value) {
    if (!scene.polyhedral()) return;
    const auto& q = scene.particles.q;
    if (q.size() != 4 * f.positions.size())
      throw ConfigError("VTK frame: polyhedral scene without one orientation per particle");
    f.radii.clear();
    f.shapes = {shape_by_name(scene.shape).normalized()};
    for (std::size_t i = 0; i < f.positions.size(); ++i)
      f.orientations.emplace_back(q[4 * i], q[4 * i + 1], q[4 * i + 2], q[4 * i + 3]);
  } else {
    (void)scene;
    (void)f;
  }
}

struct ExportOptions {
  vis::VtkOptions vtk;
  bool contacts = true;        ///< write the contact-force network
  MicroOptions micro;          ///< rattler rule, contact classification
  /// Friction assumed for a LAMMPS dump (decides the rattler rule only:
  /// dumps carry no friction). Snapshots use their metadata.
  bool frictional_dump = false;
  ImportOptions import;
  void validate() const;       ///< throws ConfigError
};

/// A packing ready to be drawn.
struct LoadedPacking {
  vis::ParticleFrame frame;
  ContactNetwork network;
  Microstructure micro;
  std::string kind;            ///< "snapshot" or "lammps-dump"
};

/// Frame and network of a sphere snapshot: the engine is built with the
/// snapshot's metadata (kn, alpha_t, mu, restitution, density, dt_tau) and its
/// frozen contact network (forces including friction) is analysed. Velocities
/// are the peculiar ones; time is in tau.
LoadedPacking load_snapshot_for_vtk(const dem::Snapshot& snap, const std::string& path,
                                    const ExportOptions& opt = {});
/// A snapshot file or a LAMMPS/LIGGGHTS text dump (spheres; contacts are the
/// overlapping pairs with the elastic force of Eq. 1, k_n = 1).
LoadedPacking load_for_vtk(const std::string& path, const ExportOptions& opt = {});

struct ExportSummary {
  vis::FramePaths paths;
  int n_particles = 0;
  int n_pairs = 0;             ///< force-bearing pairs written as lines
  int n_simple = 0, n_double = 0, n_triple = 0;
  int n_rattlers = 0;
  std::string kind;
};

/// Writes PREFIX-particles.vtp, PREFIX-contacts.vtp, PREFIX-cell.vtp.
ExportSummary export_vtk(const std::string& path, const std::string& prefix, const ExportOptions& opt = {});

struct VtkSeriesOptions {
  /// Frame every this many probe instances (> 0); frame 0 is the starting
  /// state, then after instances every, 2 every, ... and the last one.
  int every = 1;
  std::string folder;          ///< "" = <out_dir>/vtk
  ExportOptions export_options;
  void validate() const;       ///< throws ConfigError
};

/// run_triaxial in chunks of `every` instances (each chunk resumes from the
/// snapshot the previous one left, which continues the run exactly), writing
/// the running state after each chunk as <folder>/instance-NNNN-*.vtp and the
/// collections <folder>/particles.pvd, contacts.pvd (timestep = instance
/// count). A resumed run adds its frames to those already in the folder.
/// Returns the summary of the whole run (rows of this call, summed wall time).
dem::TriaxialSummary run_triaxial_with_vtk(dem::TriaxialOptions opt, const VtkSeriesOptions& vtk);

/// The frame and analysed network of a running engine (as load_snapshot_for_vtk
/// gives them for the engine's snapshot).
LoadedPacking load_engine_for_vtk(const dem::Engine& eng, const ExportOptions& opt = {});

/// run_isotropic writing, every `vtk.every` state rows (a row every
/// opt.state_interval tau), the running state as
/// <folder>/compaction-NNNN-*.vtp (NNNN: the state row, counted from 1) and
/// the collections <folder>/compaction-particles.pvd, compaction-contacts.pvd
/// (timestep = the row). Frames from an earlier call in the folder are
/// replaced. The final packing is the run's snapshot, as without frames.
dem::IsotropicSummary run_isotropic_with_vtk(dem::IsotropicOptions opt, const VtkSeriesOptions& vtk,
                                             const dem::ProgressFn& progress = {});

}  // namespace polyelastic::interop
