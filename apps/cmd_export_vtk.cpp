// `polyelastic export-vtk PACKING --out PREFIX`: VTK XML files (ParaView) of a
// packing and its contact-force network (paper Fig. 8).
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "polyelastic/interop/export_vtk.hpp"

namespace polyelastic::app {

void add_export_vtk(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "export-vtk",
      "VTK XML PolyData files of a packing (a polyelastic snapshot or a LAMMPS/LIGGGHTS text dump):\n"
      "  PREFIX-particles.vtp  spheres as points with id, radius, diameter, velocity, angular_velocity,\n"
      "                        rattler, contacts (ParaView: Glyph 'Sphere', scale array 'diameter', factor 1)\n"
      "  PREFIX-contacts.vtp   one line per force-bearing pair (centre of i to the touching image of j)\n"
      "                        with normal_force, contact_type (1 simple, 2 double, 3 triple), n_points,\n"
      "                        normal, branch_length, id_i, id_j (Fig. 8: Tube filter, radius by normal_force)\n"
      "  PREFIX-cell.vtp       the edges of the periodic cell\n"
      "Units are those of the file (polyelastic snapshots: d, forces in k_n d, velocities in d / code time).");
  auto path = std::make_shared<std::string>();
  auto prefix = std::make_shared<std::string>();
  auto opt = std::make_shared<interop::ExportOptions>();
  cmd->add_option("PACKING", *path, "Snapshot (snapshot.txt) or LAMMPS text dump")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", *prefix, "Output prefix (folders are created), e.g. vis/iso")->required();
  cmd->add_option("--precision", opt->vtk.precision, "Significant digits of real numbers, 3 .. 17 (17: exact)")
      ->capture_default_str();
  cmd->add_flag("!--no-contacts", opt->contacts, "Do not write the contact network file");
  cmd->add_flag("--frictional", opt->frictional_dump,
                "LAMMPS dump of a frictional packing: rattlers have fewer than 2 contacts (default 4)");
  cmd->add_option("--rattler-min-contacts", opt->micro.rattler_min_contacts,
                  "Rattler rule: fewer force-bearing contacts than this (0: 4 frictionless, 2 frictional)")
      ->capture_default_str();
  cmd->callback([=]() {
    const interop::ExportSummary s = interop::export_vtk(*path, *prefix, *opt);
    std::printf("source        %s (%s), %d particles, %d rattlers\n", path->c_str(), s.kind.c_str(), s.n_particles,
                s.n_rattlers);
    std::printf("contacts      %d force-bearing pairs: %d simple, %d double, %d triple\n", s.n_pairs, s.n_simple,
                s.n_double, s.n_triple);
    std::printf("wrote         %s\n", s.paths.particles.c_str());
    if (!s.paths.contacts.empty()) std::printf("wrote         %s\n", s.paths.contacts.c_str());
    std::printf("wrote         %s\n", s.paths.cell.c_str());
  });
}

}  // namespace polyelastic::app
