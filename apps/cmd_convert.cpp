// `polyelastic convert IN --to FORMAT --out FILE`: sphere packings between
// polyelastic snapshots and LAMMPS dumps / data files.
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "polyelastic/interop/packing_files.hpp"

namespace polyelastic::app {

void add_convert(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "convert",
      "Convert a sphere packing: IN is a polyelastic snapshot or a LAMMPS/LIGGGHTS text dump (last frame).\n"
      "  --to snapshot     polyelastic snapshot (atoms ordered by id, at rest; forces recomputed when run)\n"
      "  --to lammps-dump  ITEM: ATOMS id type x y z radius (read_dump ... x y z box yes)\n"
      "  --to lammps-data  data file for atom_style sphere (read_data): id type diameter density x y z\n"
      "Numbers are written with 17 significant digits: a round trip is exact. Lengths are unchanged\n"
      "(polyelastic's unit is the mean diameter d).");
  auto in = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto to = std::make_shared<std::string>();
  auto imp = std::make_shared<interop::ImportOptions>();
  auto wopt = std::make_shared<io::LammpsWriteOptions>();
  cmd->add_option("IN", *in, "Input packing")->required()->check(CLI::ExistingFile);
  cmd->add_option("--to", *to, "Output format: snapshot | lammps-dump | lammps-data")->required();
  cmd->add_option("--out", *out, "Output file (written atomically)")->required();
  cmd->add_option("--density", imp->density, "Particle density rho given to atoms read from a dump")
      ->capture_default_str();
  cmd->add_flag("--diameter", wopt->diameter, "lammps-dump: write a diameter column instead of radius");
  cmd->callback([=]() {
    const interop::ConvertSummary s =
        interop::convert_packing(*in, *out, interop::packing_format_from_name(*to), *imp, *wopt);
    std::printf("read          %s (%s), %d particles\n", in->c_str(), s.input_kind.c_str(), s.n_particles);
    std::printf("wrote         %s (%s)\n", s.output.c_str(), to->c_str());
  });
}

}  // namespace polyelastic::app
