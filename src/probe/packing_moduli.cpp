#include "polyelastic/probe/packing_moduli.hpp"

#include "polyelastic/common/error.hpp"

namespace polyelastic::probe {

ModuliMethod moduli_method_from_name(const std::string& n) {
  if (n == "linear") return ModuliMethod::Linear;
  if (n == "probe") return ModuliMethod::Probe;
  if (n == "both") return ModuliMethod::Both;
  throw ConfigError("unknown moduli method '" + n + "' (expected linear, probe or both)");
}

void PackingModuliOptions::validate() const {
  contacts.validate();
  linear.validate();
}

PackingModuli packing_moduli(const std::string& path, const PackingModuliOptions& opt) {
  opt.validate();
  const io::SpherePacking packing = io::read_lammps_dump(path);
  if (opt.method != ModuliMethod::Linear)
    throw InputError(path, 0,
                     "--method probe|both runs the DEM engine on a project snapshot "
                     "(polyelastic-snapshot); a LAMMPS dump has no velocities or contact history: "
                     "use --method linear");
  if (opt.sliding)
    throw InputError(path, 0,
                     "--sliding needs the sliding state of each contact, which a LAMMPS sphere "
                     "dump does not carry (every contact is taken as sticking)");
  if (packing.size() == 0) throw InputError(path, 0, "the packing has no particle");
  const ContactNetwork net = io::sphere_network(packing, opt.contacts);
  PackingModuliOptions o = opt;
  o.sliding = false;
  return network_moduli(net, packing.size(), path, o);
}

PackingModuli network_moduli(const ContactNetwork& net, int n_particles, const std::string& path,
                             const PackingModuliOptions& opt) {
  opt.contacts.validate();
  opt.linear.validate();
  if (net.points.empty())
    throw InputError(path, 0,
                     "no two spheres overlap: the packing has no contact, hence no elastic "
                     "response (is it jammed? are the radii right?)");

  PackingModuli out;
  out.source = path;
  out.n_particles = n_particles;
  out.mean_diameter = net.mean_diameter;
  out.estar = opt.contacts.kn / net.mean_diameter;
  out.micro = analyze(net);
  out.p_over_estar = contact_stress(net).trace() / 3.0 / out.estar;

  // Same rattlers as the microstructure unless the caller chose a rule.
  LinearResponseOptions lin = opt.linear;
  if (lin.rattler_min_contacts < 0) lin.rattler_min_contacts = out.micro.rattler_min_contacts;
  lin.sliding_drops_tangential = opt.sliding;
  out.response = linear_response(net, lin);
  out.voigt = out.response.voigt / out.estar;
  out.ti = ti_entries(out.voigt);
  out.sym_residual = out.ti.sym_residual();
  return out;
}

}  // namespace polyelastic::probe
