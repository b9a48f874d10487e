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
#include <vector>

#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/dem/triaxial.hpp"
#include "polyelastic/interop/packing_files.hpp"
#include "polyelastic/micro/microstructure.hpp"
#include "polyelastic/vis/vtk.hpp"

namespace polyelastic::interop {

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

}  // namespace polyelastic::interop
