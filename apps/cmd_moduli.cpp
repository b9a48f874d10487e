// `polyelastic moduli`: elastic moduli of a packing (project snapshot or LAMMPS
// dump) by static linear response and/or dynamic strain probes.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "polyelastic/dem/packing.hpp"
#include "polyelastic/probe/packing_moduli.hpp"
#include "polyelastic/probe/ti_probes.hpp"

namespace polyelastic::app {

namespace {

struct ModuliArgs {
  std::string packing;
  std::string method = "linear";
  std::string solver = "auto";
  double kn = 1.0;
  double alpha_t = 0.8;
  bool sliding = false;
  bool frictional = false;
  bool json = false;
  double mu = -1;
  std::string scheme = "components";
  dem::StrainProbeOptions probe;
};

nlohmann::ordered_json voigt_json(const Voigt6& m) {
  nlohmann::ordered_json v = nlohmann::ordered_json::array();
  for (int a = 0; a < 6; ++a) {
    nlohmann::ordered_json row = nlohmann::ordered_json::array();
    for (int b = 0; b < 6; ++b) row.push_back(m(a, b));
    v.push_back(row);
  }
  return v;
}

nlohmann::ordered_json ti_json(const TIModuli& t) {
  return {{"C11", t.C11}, {"C22", t.C22}, {"C12", t.C12}, {"C23", t.C23},
          {"C44", t.C44}, {"C55", t.C55}, {"K", t.K()}};
}

// Largest relative difference over the six TI moduli and K.
double ti_max_rel_diff(const TIModuli& a, const TIModuli& b) {
  const double x[7] = {a.C11, a.C22, a.C12, a.C23, a.C44, a.C55, a.K()};
  const double y[7] = {b.C11, b.C22, b.C12, b.C23, b.C44, b.C55, b.K()};
  double m = 0;
  for (int k = 0; k < 7; ++k) m = std::max(m, std::abs(x[k] - y[k]) / std::abs(y[k]));
  return m;
}

double json_number(double v) { return std::isfinite(v) ? v : std::nan(""); }

void print_json(const dem::MeasuredPacking& mp) {
  const probe::PackingModuli& r = mp.moduli;
  const bool only_probe = mp.probe && r.method == "probe";
  nlohmann::ordered_json j;
  j["voigt"] = voigt_json(only_probe ? mp.probe->voigt : r.voigt);
  j["voigt_order"] = {"xx", "yy", "zz", "yz", "zx", "xy"};
  j["ti"] = ti_json(only_probe ? mp.probe->ti : r.ti);
  j["sym_residual"] = only_probe ? mp.probe->sym_residual : r.sym_residual;
  if (!only_probe || mp.probe->scheme == dem::ProbeScheme::PerComponent) {
    const auto ax = probe::sym_residual_axes(only_probe ? mp.probe->voigt : r.voigt);
    j["sym_residual_axes"] = {ax[0], ax[1], ax[2]};
  }
  j["phi"] = r.micro.phi;
  j["z"] = r.micro.z;
  j["zc"] = r.micro.zc;
  j["z_nonrattler"] = r.micro.z_nonrattler;
  j["zc_nonrattler"] = r.micro.zc_nonrattler;
  j["ac"] = r.micro.ac;
  const auto& na = r.response.nonaffinity;
  j["xi"] = json_number(na.xi);  // docs/moduli.md: sd of the non-affine contact strain / eps_z
  j["xi_literal"] = json_number(na.xi_literal);
  j["xi_affine"] = json_number(na.xi_affine);
  j["xi_nonaffine"] = json_number(na.xi_nonaffine);
  j["xi_mean"] = json_number(na.mean);  // <delta eps_z> for eps_z = 1
  j["xi_max_deviation"] = json_number(na.max_deviation);
  j["xi_top_percent_share"] = json_number(na.top_percent_share);
  j["n_contacts"] = r.micro.pairs.size();
  j["n_particles"] = r.n_particles;
  j["n_rattlers"] = r.micro.n_rattlers;
  j["rattler_min_contacts"] = r.micro.rattler_min_contacts;
  j["p_over_estar"] = r.p_over_estar;
  j["estar"] = r.estar;
  j["mean_diameter"] = r.mean_diameter;
  j["method"] = r.method;
  j["input"] = mp.snapshot ? "snapshot" : "lammps-dump";
  if (mp.probe) {
    const auto& p = *mp.probe;
    j["probe"] = {{"scheme", dem::name(p.scheme)}, {"voigt", voigt_json(p.voigt)},
                  {"ti", ti_json(p.ti)}, {"sym_residual", p.sym_residual},
                  {"seconds", p.seconds}, {"steps", p.steps}, {"max_ke_ratio", p.max_ke_ratio}};
    if (p.scheme == dem::ProbeScheme::AxialPaper) {
      j["probe"]["lsq_residual"] = p.lsq_residual;
      j["probe"]["max_held_stress"] = p.max_held_stress;
    }
    if (!only_probe) {
      j["probe"]["max_rel_diff_ti"] = ti_max_rel_diff(p.ti, r.ti);
      // The paper's scheme measures combinations of the full matrix: compare
      // it also with the same scheme applied to the linear response.
      if (p.scheme == dem::ProbeScheme::AxialPaper) {
        const TIModuli lin = probe::ti_axial_probes_of(r.voigt).ti;
        j["probe"]["linear_same_scheme"] = ti_json(lin);
        j["probe"]["max_rel_diff_same_scheme"] = ti_max_rel_diff(p.ti, lin);
      }
    }
  }
  const auto& s = r.response.summary;
  j["solver"] = {{"name", s.solver},         {"n_dof", s.n_dof},
                 {"rotations", s.rotations}, {"residual", s.residual},
                 {"min_pivot_ratio", s.min_pivot_ratio},
                 {"n_rattlers_removed", s.n_rattlers},
                 {"n_local_modes", s.n_local_modes},
                 {"n_contact_points_used", s.n_contacts_used},
                 {"seconds", s.seconds_assemble + s.seconds_solve}};
  j["prestress"] = "neglected (relative order p/E*)";
  j["prestress_ratio"] = json_number(s.prestress_ratio);  // LinearResponseSummary::prestress_ratio
  j["source"] = r.source;
  std::cout << j.dump(2) << "\n";
}

void print_probe_text(const dem::StrainProbeResult& p, const ModuliArgs& a) {
  if (p.scheme == dem::ProbeScheme::AxialPaper) {
    std::printf("\nTI moduli / E* (the paper's two stress-controlled probes, Eqs. 4-5: increment %g, "
                "relaxation %g tau with drag %g per tau, servo M %g E* T %g tau; %ld steps, %.2f s; "
                "least-squares residual %.2e, held stresses left %.2e of the axial):\n",
                a.probe.strain, a.probe.relax_time, a.probe.drag, a.probe.servo_modulus,
                a.probe.servo_time, p.steps, p.seconds, p.lsq_residual, p.max_held_stress);
  } else {
    std::printf("\nVoigt stiffness C / E* (dynamic strain probes, increment %g, relaxation %g tau "
                "with drag %g per tau; %ld steps, %.2f s):\n",
                a.probe.strain, a.probe.relax_time, a.probe.drag, p.steps, p.seconds);
    for (int i = 0; i < 6; ++i) {
      for (int j = 0; j < 6; ++j) std::printf(" %11.6f", p.voigt(i, j));
      std::printf("\n");
    }
  }
  std::printf("  C11 %.6f  C22 %.6f  C12 %.6f  C23 %.6f  C44 %.6f  C55 %.6f  K %.6f\n", p.ti.C11,
              p.ti.C22, p.ti.C12, p.ti.C23, p.ti.C44, p.ti.C55, p.ti.K());
  std::printf("  Eq. 6 residual (C22 - C23 - 2 C44)/C44 = %.4f   largest E_kin/E_el left %.2e\n",
              p.sym_residual, p.max_ke_ratio);
}

void print_text(const dem::MeasuredPacking& mp, const ModuliArgs& a) {
  const probe::PackingModuli& r = mp.moduli;
  const auto& m = r.micro;
  std::printf("packing %s: %d particles, mean (equal-volume) diameter d = %.6g, E* = k_n/d = %.6g\n",
              r.source.c_str(), r.n_particles, r.mean_diameter, r.estar);
  std::printf("Phi = %.6f   p/E* = %.4e\n", m.phi, r.p_over_estar);
  std::printf("Z = %.4f (non-rattlers %.4f)   Z_c = %.4f (non-rattlers %.4f)   rattlers %d "
              "(fewer than %d contacts)\n",
              m.z, m.z_nonrattler, m.zc, m.zc_nonrattler, m.n_rattlers, m.rattler_min_contacts);
  std::printf("a_c = %.5f   contacts %zu\n", m.ac, m.pairs.size());
  if (r.method == "probe") {
    print_probe_text(*mp.probe, a);
    return;
  }
  std::printf("\nVoigt stiffness C / E* (static linear response, k_n = %g, alpha_t = %g; rows and "
              "columns xx yy zz yz zx xy, engineering shear):\n",
              a.kn, a.alpha_t);
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) std::printf(" %11.6f", r.voigt(i, j));
    std::printf("\n");
  }
  std::printf("\nTI moduli about z over E* (axis 1 = z):\n");
  std::printf("  C11 %.6f  C22 %.6f  C12 %.6f  C23 %.6f  C44 %.6f  C55 %.6f  K %.6f\n", r.ti.C11,
              r.ti.C22, r.ti.C12, r.ti.C23, r.ti.C44, r.ti.C55, r.ti.K());
  const auto ax = probe::sym_residual_axes(r.voigt);
  std::printf("  Eq. 6 residual (C22 - C23 - 2 C44)/C44 = %.4f   (with axis 1 along x, y, z: %.4f "
              "%.4f %.4f)\n",
              r.sym_residual, ax[0], ax[1], ax[2]);
  const auto& na = r.response.nonaffinity;
  std::printf("\nnon-affinity xi (Eq. 30 as sd of the non-affine contact strain over the imposed "
              "eps_z, docs/moduli.md; %d pairs) = %.4f\n  (Eq. 30 read literally %.4f, of which "
              "the affine field alone gives %.4f; largest pair deviation %.3g, top 1 %% of pairs "
              "carry %.2f of the variance)\n",
              na.n_pairs, na.xi, na.xi_literal, na.xi_affine, na.max_deviation,
              na.top_percent_share);
  if (mp.probe) {
    print_probe_text(*mp.probe, a);
    std::printf("  largest relative difference probe vs linear over C11..C55, K: %.3e\n",
                ti_max_rel_diff(mp.probe->ti, r.ti));
    if (mp.probe->scheme == dem::ProbeScheme::AxialPaper)
      std::printf("  (vs the same Eqs. 4-5 scheme applied to the linear-response matrix: %.3e)\n",
                  ti_max_rel_diff(mp.probe->ti, probe::ti_axial_probes_of(r.voigt).ti));
  }
  std::printf("\n%s\nprestress (geometric) stiffness neglected: relative order p/E* = %.1e; "
              "in this response's field it would add %.2e of the contact energy (a lower bound for polyhedra)\n",
              r.response.summary.message.c_str(), r.p_over_estar, r.response.summary.prestress_ratio);
  if (r.response.summary.prestress_ratio > probe::kPrestressRatioWarning)
    std::printf("warning: the response runs along modes softer than the prestress stiffness this method "
                "neglects, so these moduli are not those of the packing (frictionless packings near "
                "jamming, hypostatic polyhedra). Use --friction MU (every contact sticking) or --method probe, "
                "whose strain probes include the prestress\n");
}

}  // namespace

void add_moduli(CLI::App& app) {
  auto args = std::make_shared<ModuliArgs>();
  auto* cmd = app.add_subcommand(
      "moduli",
      "Elastic moduli of a packing by static linear response of its frozen contact network: the "
      "full 6x6 Voigt matrix, TI moduli and K over E* = k_n/d, Eq. 6 residual, Phi, Z, Z_c, a_c "
      "and the non-affinity xi (Eq. 30). The prestress stiffness (order p/E*) is neglected.");
  cmd->add_option("--packing", args->packing,
                  "Packing file: a project snapshot (first line 'polyelastic-snapshot'; k_n, "
                  "alpha_t, mu from its metadata unless --kn/--alpha-t are given) or a LAMMPS "
                  "text dump of spheres (ITEM: BOX BOUNDS pp pp pp or triclinic; ITEM: ATOMS id "
                  "type x y z radius|diameter, any order). Contacts are the overlapping pairs")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--method", args->method,
                  "linear: static linear response; probe: dynamic strain probes (DEM engine, "
                  "snapshots only); both: the two, with their largest relative difference")
      ->capture_default_str();
  cmd->add_option("--friction", args->mu,
                  "Snapshots only: Coulomb friction mu of the contacts (default: the snapshot's "
                  "metadata). mu > 0 gives every contact k_t = alpha_t k_n and rotations; in a "
                  "frictionless snapshot all contacts then stick with zero history")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--probe-scheme", args->scheme,
                  "components: six probes at fixed cell, one per Voigt strain (the full 6x6 "
                  "matrix, 7 runs); paper: the paper's two stress-controlled probes of Eqs. 4-5 "
                  "(axial z with sigma_xx, sigma_yy held plus a zx shear; axial x with sigma_zz, "
                  "sigma_yy held plus an xy shear; 4 runs), giving the six TI moduli")
      ->capture_default_str();
  cmd->add_option("--probe-strain", args->probe.strain, "Probe strain increment (<= 1e-5)")
      ->capture_default_str();
  cmd->add_option("--probe-servo-modulus", args->probe.servo_modulus,
                  "--probe-scheme paper: servo modulus M of the held stresses, in E*")
      ->capture_default_str();
  cmd->add_option("--probe-servo-time", args->probe.servo_time,
                  "--probe-scheme paper: servo time T of the held stresses, in tau "
                  "(L_kk = d sigma_kk / (M T))")
      ->capture_default_str();
  cmd->add_option("--probe-relax-time", args->probe.relax_time,
                  "Relaxation budget of each probe, in tau = sqrt(m/k_n)")
      ->capture_default_str();
  cmd->add_option("--probe-drag", args->probe.drag, "Drag during probe relaxation, per tau")
      ->capture_default_str();
  auto* kn_opt = cmd->add_option("--kn", args->kn, "Normal contact stiffness k_n (force/length); E* = k_n/d")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  auto* at_opt = cmd->add_option("--alpha-t", args->alpha_t,
                  "Stiffness ratio k_t/k_n of the sticking tangential springs (0: frictionless "
                  "response, rotations dropped)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  cmd->add_flag("--sliding", args->sliding,
                "Contacts at the Coulomb limit slide (no tangential stiffness). Needs per-contact "
                "sliding state, which LAMMPS sphere dumps lack: refused for them");
  cmd->add_flag("--frictional", args->frictional,
                "The packing was made with friction: rattlers have fewer than 2 contacts instead "
                "of 4 (d + 1)");
  cmd->add_option("--solver", args->solver,
                  "Sparse solver: auto (ldlt for translations only and <= 7000 unknowns, else cg; a cg that has not converged after 3000 iterations gives way to ldlt up to 20000 unknowns), ldlt (Cholesky LDL^T, "
                  "certifies rigidity), cg "
                  "(Jacobi-preconditioned conjugate gradient) or cg-ic (incomplete-Cholesky "
                  "preconditioned CG); see bench/RESULTS.md")
      ->capture_default_str();
  cmd->add_flag("--json", args->json, "Print one JSON object instead of text");
  cmd->callback([args, kn_opt, at_opt]() {
    probe::PackingModuliOptions opt;
    opt.method = probe::moduli_method_from_name(args->method);
    args->probe.scheme = dem::probe_scheme_from_name(args->scheme);
    opt.contacts.kn = args->kn;
    opt.contacts.alpha_t = args->alpha_t;
    opt.contacts.frictional = args->frictional;
    opt.linear.solver = probe::linear_solver_from_name(args->solver);
    opt.linear.keep_all_fields = false;
    opt.sliding = args->sliding;
    const bool override_contacts = kn_opt->count() > 0 || at_opt->count() > 0;
    const auto r = dem::measure_packing(args->packing, opt, args->probe, override_contacts, args->mu);
    if (args->json)
      print_json(r);
    else
      print_text(r, *args);
  });
}

}  // namespace polyelastic::app
