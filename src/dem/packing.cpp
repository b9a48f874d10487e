#include "polyelastic/dem/packing.hpp"

#include <fstream>

#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/snapshot.hpp"

namespace polyelastic::dem {

bool is_snapshot_file(const std::string& path) {
  std::ifstream in(path);
  std::string first;
  return in && std::getline(in, first) && first.rfind("polyelastic-snapshot", 0) == 0;
}

MeasuredPacking measure_packing(const std::string& path, const probe::PackingModuliOptions& opt,
                                const StrainProbeOptions& probe_opt, bool override_contacts,
                                double mu) {
  MeasuredPacking out;
  if (!is_snapshot_file(path)) {
    if (mu >= 0)
      throw InputError(path, 0,
                       "--friction applies to project snapshots; for a LAMMPS dump use "
                       "--alpha-t and --frictional");
    out.moduli = probe::packing_moduli(path, opt);
    return out;
  }
  out.snapshot = true;
  opt.validate();
  if (opt.method != probe::ModuliMethod::Linear) probe_opt.validate();
  const Snapshot snap = read_snapshot(path);
  auto meta = [&](const char* k, double def) { return metadata_number(snap.metadata, k, def, path); };
  EngineOptions eo;
  eo.kn = override_contacts ? opt.contacts.kn : meta("kn", eo.kn);
  eo.alpha_t = override_contacts ? opt.contacts.alpha_t : meta("alpha_t", eo.alpha_t);
  eo.mu = mu >= 0 ? mu : meta("mu", 0.0);
  eo.restitution = meta("restitution", eo.restitution);
  eo.tangential_damping = meta("tangential_damping", eo.tangential_damping);
  eo.density = meta("density", eo.density);
  eo.dt_fraction = meta("dt_tau", eo.dt_fraction);
  const Engine eng(snap.scene, eo);
  ContactNetwork net = eng.contact_network();
  probe::PackingModuliOptions o = opt;
  o.contacts.kn = eo.kn;  // E* = k_n / d of this snapshot
  if (opt.method != probe::ModuliMethod::Probe)
    out.moduli = probe::network_moduli(net, eng.n_particles(), path, o);
  else {
    // The microstructure is reported whatever the method.
    out.moduli.source = path;
    out.moduli.n_particles = eng.n_particles();
    out.moduli.mean_diameter = net.mean_diameter;
    out.moduli.estar = eng.estar();
    out.moduli.micro = analyze(net);
    out.moduli.p_over_estar = eng.pressure() / eng.estar();
    out.moduli.method = "probe";
  }
  if (opt.method != probe::ModuliMethod::Linear) {
    out.probe = strain_probe_moduli(eng.scene(), eo, probe_opt);
    if (opt.method == probe::ModuliMethod::Both) out.moduli.method = "both";
  }
  return out;
}

}  // namespace polyelastic::dem
