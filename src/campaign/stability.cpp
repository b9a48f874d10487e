#include "polyelastic/campaign/stability.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <sstream>
#include <thread>

#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/protocol.hpp"
#include "polyelastic/dem/triaxial.hpp"

namespace polyelastic {

std::vector<StabilityCase> stability_cases(int particles) {
  std::vector<StabilityCase> v;
  auto add = [&](const std::string& label, auto change) {
    StabilityCase c;
    c.label = label;
    c.particles = particles;
    change(c);
    v.push_back(c);
  };
  add("base (p 1e-4, alpha_t 0.8, mu 0.3, w 0)", [](StabilityCase&) {});
  add("stiff p/E* = 1e-7", [](StabilityCase& c) { c.pressure = 1e-7; });
  add("stiff p/E* = 1e-6", [](StabilityCase& c) { c.pressure = 1e-6; });
  add("soft p/E* = 1e-2", [](StabilityCase& c) { c.pressure = 1e-2; });
  add("alpha_t = 0", [](StabilityCase& c) { c.alpha_t = 0; });
  add("alpha_t = 1", [](StabilityCase& c) { c.alpha_t = 1; });
  add("mu = 0", [](StabilityCase& c) { c.mu = 0; });
  add("mu = 1 (compaction and shear)", [](StabilityCase& c) {
    c.mu = 1;
    c.frictional_compaction = true;
  });
  add("near-monodisperse w = 0.02", [](StabilityCase& c) { c.polydispersity = 0.02; });
  add("wide polydisperse w = 0.8", [](StabilityCase& c) { c.polydispersity = 0.8; });
  // The combination that tripped the engine's former absolute overlap bound
  // (0.05 mean diameters, reached by the static overlaps of the largest
  // spheres): softest pressure, widest sizes, frictional compaction.
  add("soft 1e-2 + w 0.8 + mu 1", [](StabilityCase& c) {
    c.pressure = 1e-2;
    c.polydispersity = 0.8;
    c.mu = 1;
    c.frictional_compaction = true;
  });
  return v;
}

// The engine's default step (0.1 tau) unless the smallest particles of a
// polydisperse packing need a smaller one: 0.8 of their stability limit.
double stable_dt(const dem::IsotropicOptions& po) {
  const double dmin = 1 - po.polydispersity;
  const double mmin = po.engine.density * M_PI / 6 * dmin * dmin * dmin;
  const double tau = std::sqrt(po.engine.density * M_PI / 6 / po.engine.kn);
  // The triaxial run takes the packing's step and is frictional: its limit
  // (k_eff = max(k_n, 7/2 k_t)) is the binding one.
  dem::EngineOptions frictional = po.engine;
  frictional.mu = std::max(frictional.mu, 1.0);
  return std::min(po.engine.dt_fraction, 0.8 * dem::critical_time_step(frictional, mmin) / tau);
}

namespace {
bool finite_all(std::initializer_list<double> xs) {
  for (double x : xs)
    if (!std::isfinite(x)) return false;
  return true;
}
}  // namespace

StabilityResult run_stability_case(const StabilityCase& c, const std::string& dir) {
  const auto t0 = std::chrono::steady_clock::now();
  StabilityResult r;
  r.c = c;
  auto done = [&] {
    r.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
  };
  try {
    namespace fs = std::filesystem;
    fs::remove_all(dir);
    fs::create_directories(dir + "/packing");
    dem::IsotropicOptions po;
    po.n_particles = c.particles;
    po.seed = 1;
    po.pressure = c.pressure;
    po.polydispersity = c.polydispersity;
    po.engine.alpha_t = c.alpha_t;
    po.engine.mu = c.frictional_compaction ? c.mu : 0.0;
    po.engine.threads = 1;
    po.max_steps = c.max_compaction_steps;
    po.engine.dt_fraction = stable_dt(po);
    // Frictional spheres jam near Phi ~ 0.55 at mu = 1: the fast compression
    // must stop below that (at 0.58 the forced overlaps trip the engine's
    // blow-up bound, measured), the slow one takes the packing to p.
    if (c.frictional_compaction) po.phi_fast = 0.50;
    po.out_dir = dir + "/packing";
    r.stage = "compaction";
    const dem::IsotropicSummary iso = dem::run_isotropic(po);
    r.phi = iso.phi;
    r.z = iso.micro.z_nonrattler;
    r.p_over_estar = iso.p_over_estar;
    r.ke_ratio = iso.ke_ratio;
    r.compaction_steps = iso.steps;
    r.all_finite = finite_all({r.phi, r.z, r.p_over_estar, r.ke_ratio});
    if (iso.status != dem::RunStatus::Converged) {
      r.outcome = "error";
      r.message = std::string("compaction ") + dem::to_string(iso.status) + ": " + iso.message;
      return done();
    }
    r.stage = "triaxial";
    dem::TriaxialOptions to;
    to.from = iso.snapshot_path;
    to.out_dir = dir + "/triaxial";
    fs::create_directories(to.out_dir);
    to.mu = c.mu;
    to.alpha_t = c.alpha_t;
    to.pressure = c.pressure;
    to.instances = c.instances;
    to.max_strain = c.max_strain;
    to.inertial_number = c.inertial_number;
    to.relax.max_time = 2000;
    to.engine.threads = 1;
    const dem::TriaxialSummary ts = dem::run_triaxial(to);
    r.rows = static_cast<int>(ts.rows.size());
    for (const auto& row : ts.rows) {
      // Lateral stress sigma_2 = p - q (p = (sigma_1 + 2 sigma_2)/3, q = (sigma_1 - sigma_2)/3).
      const double lateral = row.p_over_estar * (1 - row.q_over_p);
      r.max_lateral_error = std::max(r.max_lateral_error, std::abs(lateral / c.pressure - 1));
      r.all_finite = r.all_finite && finite_all({row.eps_q, row.q_over_p, row.p_over_estar, row.phi, row.zc,
                                                 row.ac, row.C11, row.C22, row.C12, row.C23, row.C44, row.C55});
    }
    if (!ts.rows.empty()) {
      const auto& l = ts.rows.back();
      r.last_q_over_p = l.q_over_p;
      r.last_zc = l.zc;
      r.last_ac = l.ac;
      r.last_C11 = l.C11;
    }
    r.stage = "done";
    r.outcome = ts.status == dem::RunStatus::Converged ? "result" : "error";
    r.message = std::string("triaxial ") + dem::to_string(ts.status) + ": " + ts.message;
  } catch (const Error& e) {
    r.outcome = "error";
    r.message = e.what();
  }
  return done();
}

std::vector<StabilityResult> run_stability_cases(const std::vector<StabilityCase>& cases,
                                                 const std::string& work_dir, int jobs) {
  std::vector<StabilityResult> out(cases.size());
  std::atomic<std::size_t> next{0};
  const int n = jobs > 0 ? jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  for (int w = 0; w < n; ++w)
    pool.emplace_back([&] {
      for (std::size_t k; (k = next++) < cases.size();)
        out[k] = run_stability_case(cases[k], work_dir + "/case" + std::to_string(k));
    });
  for (auto& t : pool) t.join();
  return out;
}

std::string stability_markdown(const std::vector<StabilityResult>& rs, const std::string& command) {
  std::ostringstream o;
  char date[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  o << "# Numerical stability suite, DEM side\n\nMade by `polyelastic report --stability` on " << date
    << ":\n\n    " << command << "\n\n";
  o << "Each case: frictionless isotropic compaction (or at mu = 1 for that case) to p/E*, then a short\n"
       "triaxial run (I bound, instances to eps_q as given) with the static linear-response moduli.\n"
       "*lat. err* is the largest |sigma_2/p - 1| over the relaxed instances, sigma_2 = p - q the lateral\n"
       "stress the servo holds (relaxation criterion: 1e-2).\n"
       "Expected: a result or a specific error, every number finite, the engine's overlap bound (0.1 of\n"
       "the pair's reduced diameter 2 d_i d_j / (d_i + d_j)) never tripped (a blow-up is reported as an\n"
       "error naming it and the pair).\n\n";
  o << "| case | N | outcome | stage | Φ | Z | p/E* reached | E_k/E_el | steps | rows | lat. err | q/p last | Z_c last "
       "| a_c last | C11 last | finite | wall (s) | message |\n";
  o << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  char b[1024];
  for (const auto& r : rs) {
    std::snprintf(b, sizeof b,
                  "| %s | %d | %s | %s | %.4f | %.3f | %.3e | %.1e | %ld | %d | %.3f | %.3f | %.3f | %.3f | %.4f | "
                  "%s | %.1f | %s |\n",
                  r.c.label.c_str(), r.c.particles, r.outcome.c_str(), r.stage.c_str(), r.phi, r.z,
                  r.p_over_estar, r.ke_ratio, r.compaction_steps, r.rows, r.max_lateral_error, r.last_q_over_p,
                  r.last_zc, r.last_ac, r.last_C11, r.all_finite ? "yes" : "**NO**", r.wall_seconds,
                  r.message.c_str());
    o << b;
  }
  return o.str();
}

}  // namespace polyelastic
