#include "polyelastic/dem/protocol.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>
#include <utility>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/common/folder_lock.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/micro/contact_network.hpp"

namespace polyelastic::dem {

const char* to_string(RunStatus s) {
  switch (s) {
    case RunStatus::Converged: return "converged";
    case RunStatus::NotConverged: return "not_converged";
    case RunStatus::Failed: return "failed";
  }
  return "unknown";
}

const char* to_string(IsotropicOptions::Relax r) {
  return r == IsotropicOptions::Relax::Fire ? "fire" : "servo";
}

double default_preload_pressure(bool polyhedral, double pressure) {
  return polyhedral && pressure < 1e-3 ? std::min(1e-2, 10 * pressure) : 0.0;
}

double fire_volume_step(const IsotropicOptions& opt, double p, double target, double secant, double k_aff,
                        double overlap_scale, bool jammed) {
  // The modulus: the secant where there is one, K_aff where there is none
  // (an upper bound of the relaxed modulus: the first steps undershoot), and
  // in a jammed packing never below fire_min_modulus_fraction K_aff, so that a
  // secant spoilt by rearrangement cannot overshoot either
  // (IsotropicOptions::fire_floor_from says where the floor starts, and why;
  // in a packing known to be jammed, a dip below it is a rearrangement, and
  // the floor holds there too).
  double K = secant;
  if (!(K > 0)) K = k_aff;
  else if (jammed || p >= opt.fire_floor_from * target) K = std::max(K, opt.fire_min_modulus_fraction * k_aff);
  // Without contacts (p = 0 once the relaxation has unjammed the packing) the
  // step is the largest compression allowed.
  double du = K > 0 && p > 0 ? (p - target) / K : -opt.fire_max_volume_step;
  du = std::clamp(du, -opt.fire_max_volume_step, opt.fire_max_volume_step);
  // An expansion is affine: every contact point loses (du/3) |l.n| of overlap
  // at once. If that is a good part of the mean overlap, many points open
  // together, the network goes floppy, and the packing rearranges instead of
  // unloading elastically (measured: dodecahedra decompressed from 1e-3 to
  // 1e-4 in one step lost 4 % of Z_c). So an expansion takes away at most
  // fire_max_expansion_overlap of the mean overlap; the next steps follow
  // after the fixed-cell relaxation.
  if (du > 0 && overlap_scale > 0) du = std::min(du, opt.fire_max_expansion_overlap * overlap_scale);
  return du;
}

IsotropicOptions::Relax parse_relax(const std::string& name) {
  if (name == "fire") return IsotropicOptions::Relax::Fire;
  if (name == "servo") return IsotropicOptions::Relax::Servo;
  throw ConfigError("--relax must be 'fire' or 'servo' (got '" + name + "')");
}

Scene random_gas(int n, double phi, double w, std::uint64_t seed, double density) {
  if (n < 2) throw ConfigError("at least 2 particles are needed (got " + std::to_string(n) + ")");
  if (!(phi > 0) || phi > 0.35)
    throw ConfigError("gas solid fraction must be in (0, 0.35]: random sequential addition jams "
                      "near 0.38, so denser gases cannot be made this way");
  if (!(w >= 0) || w > 0.9) throw ConfigError("polydispersity must be in [0, 0.9]");
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<double> r(n);
  double dsum = 0;
  for (int i = 0; i < n; ++i) {
    r[i] = 0.5 * (1.0 + w * (2 * uni(rng) - 1));
    dsum += 2 * r[i];
  }
  double vol = 0, rmax = 0;
  for (double& ri : r) {
    ri *= n / dsum;  // mean diameter exactly 1
    vol += 4.0 / 3.0 * M_PI * ri * ri * ri;
    rmax = std::max(rmax, ri);
  }
  const double L = std::cbrt(vol / phi);
  // Largest first: random sequential addition fails on big spheres placed last.
  std::sort(r.begin(), r.end(), std::greater<double>());
  Scene sc;
  sc.cell = PeriodicCell::cubic(L);
  // Bins at least one largest diameter wide: an overlap can only be with a
  // particle in the same or an adjacent bin.
  const int nb = std::max(1, static_cast<int>(std::floor(L / (2 * rmax))));
  std::vector<std::vector<int>> bins(static_cast<std::size_t>(nb) * nb * nb);
  auto bin = [&](double c) { return std::min(nb - 1, static_cast<int>(c / L * nb)); };
  const int max_attempts = 1000000;
  for (int i = 0; i < n; ++i) {
    bool placed = false;
    for (int a = 0; a < max_attempts && !placed; ++a) {
      const Eigen::Vector3d x(L * uni(rng), L * uni(rng), L * uni(rng));
      const int b[3] = {bin(x[0]), bin(x[1]), bin(x[2])};
      bool ok = true;
      for (int ox = -1; ox <= 1 && ok; ++ox)
        for (int oy = -1; oy <= 1 && ok; ++oy)
          for (int oz = -1; oz <= 1 && ok; ++oz) {
            const int c = (((b[0] + ox + nb) % nb) * nb + (b[1] + oy + nb) % nb) * nb +
                          (b[2] + oz + nb) % nb;
            for (int j : bins[c]) {
              const Eigen::Vector3d xj(sc.particles.x[3 * j], sc.particles.x[3 * j + 1],
                                       sc.particles.x[3 * j + 2]);
              const double rs = r[i] + r[j];
              if (sc.cell.minimum_image(xj - x).squaredNorm() < rs * rs) {
                ok = false;
                break;
              }
            }
          }
      if (!ok) continue;
      bins[(b[0] * nb + b[1]) * nb + b[2]].push_back(i);
      sc.particles.add(x, r[i], density);
      placed = true;
    }
    if (!placed)
      throw ConfigError("could not place particle " + std::to_string(i) + " without overlap at solid fraction " +
                        std::to_string(phi) + ": request a more dilute gas");
  }
  // Number the particles along the bins (x slowest, z fastest): neighbours in
  // space are then close in memory, which the pair loop's gathers like. Dense
  // packings keep this order, as particles move little relative to the flow.
  std::vector<int> order(n);
  std::vector<long> key(n);
  const int nk = std::max(1, static_cast<int>(L));  // ~ one diameter per key bin
  for (int i = 0; i < n; ++i) {
    long k = 0;
    for (int c = 0; c < 3; ++c)
      k = k * nk + std::min(nk - 1, static_cast<int>(sc.particles.x[3 * i + c] / L * nk));
    key[i] = k;
    order[i] = i;
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return key[a] < key[b]; });
  Scene sorted;
  sorted.cell = sc.cell;
  for (int i : order)
    sorted.particles.add({sc.particles.x[3 * i], sc.particles.x[3 * i + 1], sc.particles.x[3 * i + 2]},
                         sc.particles.radius[i], density);
  return sorted;
}

Scene random_polyhedra_gas(int n, double phi, const std::string& shape, double rounding,
                           std::uint64_t seed, double density) {
  const SpheroPolyhedron sp = scene_polyhedron(shape, rounding);
  const double db = 2 * sp.bounding_radius;
  const double phi_b = phi * db * db * db * M_PI / 6.0 / sp.volume;
  if (!(phi > 0) || phi_b > 0.35) {
    char b[200];
    std::snprintf(b, sizeof b,
                  "gas solid fraction %.4g puts the bounding spheres of '%s' at %.3g > 0.35: use "
                  "at most %.4g",
                  phi, shape.c_str(), phi_b, 0.35 * phi / phi_b);
    throw ConfigError(b);
  }
  Scene sc = random_gas(n, phi_b, 0.0, seed, density);
  const double s = db;  // unit-diameter spheres -> bounding spheres
  for (double& x : sc.particles.x) x *= s;
  sc.cell = PeriodicCell(s * sc.cell.h());
  sc.shape = shape;
  sc.rounding = rounding;
  SphereParticles& p = sc.particles;
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ULL);
  std::normal_distribution<double> gauss(0.0, 1.0);
  p.q.resize(4 * n);
  p.angmom.assign(3 * n, 0.0);
  for (int i = 0; i < n; ++i) {
    // A normalized 4-vector of Gaussians is uniform on SO(3).
    double g[4], nn = 0;
    for (double& x : g) x = gauss(rng), nn += x * x;
    nn = std::sqrt(nn);
    for (int k = 0; k < 4; ++k) p.q[4 * i + k] = g[k] / nn;
    p.radius[i] = sp.bounding_radius;
    p.mass[i] = density * sp.volume;
  }
  return sc;
}

EngineOptions IsotropicOptions::default_engine() {
  EngineOptions e;
  e.mu = 0.0;
  e.restitution = 0.5;
  e.drag = 0.01;  // weak: the gas and the slowly compressed flow lose kinetic energy
  return e;
}

ServoOptions IsotropicOptions::default_servo() {
  ServoOptions s;
  s.modulus = 0.1;
  s.time = 100.0;
  s.max_rate = 3e-5;
  return s;
}

void IsotropicOptions::validate() const {
  if (n_particles < 2) throw ConfigError("--particles must be >= 2");
  if (!(pressure > 0) || !std::isfinite(pressure)) throw ConfigError("--pressure must be positive");
  if (pressure > 0.01)
    throw ConfigError("--pressure above 1e-2 E*: overlaps would be of order 1% of d, outside the "
                      "rigid-particle regime the model assumes");
  if (preload_pressure != 0 && (!(preload_pressure > pressure) || preload_pressure > 0.01))
    throw ConfigError("--preload must be 0 (none) or in (pressure, 1e-2] E*: it is the pressure compressed "
                      "to first, before decompressing to the target");
  if (!(phi_gas > 0) || phi_gas > 0.35)
    throw ConfigError("gas solid fraction must be in (0, 0.35]: random sequential addition jams "
                      "near 0.38, so denser gases cannot be made without overlaps");
  if (!(phi_fast > phi_gas) || phi_fast >= 0.64)
    throw ConfigError("fast-compression solid fraction must be in (phi_gas, 0.64)");
  if (!(fast_rate > 0) || !(slow_rate > 0) || fast_rate > 0.1 || slow_rate > fast_rate)
    throw ConfigError("compression rates must satisfy 0 < slow_rate <= fast_rate <= 0.1 per tau");
  if (!(polydispersity >= 0) || polydispersity > 0.9) throw ConfigError("polydispersity must be in [0, 0.9]");
  if (!(ke_tol > 0) || !(unbalanced_tol > 0) || !(pressure_tol > 0) || stable_checks < 1)
    throw ConfigError("relaxation tolerances must be positive");
  if (!(check_interval > 0) || !(state_interval > 0)) throw ConfigError("intervals must be positive");
  if (max_steps < 1) throw ConfigError("max_steps must be >= 1");
  fire.validate();
  if (fire_polish_checks < 0 || !(polish_drag >= 0) || !std::isfinite(polish_drag))
    throw ConfigError("FIRE polish: checks must be >= 0 and the drag >= 0");
  if (!(fire_max_expansion_overlap > 0) || fire_max_expansion_overlap > 1)
    throw ConfigError("FIRE volume control: the overlap fraction an expansion may remove must be in (0, 1]");
  if (!(fire_min_modulus_fraction > 0) || fire_min_modulus_fraction > 1)
    throw ConfigError("FIRE volume control: the least modulus of a volume step, as a fraction of the affine one, must be in (0, 1]");
  if (!(fire_floor_from >= 0) || fire_floor_from > 1)
    throw ConfigError("FIRE volume control: the pressure (over the target) from which volume steps are floored must be in [0, 1]");
  if (!(fire_rescale_unbalanced > 0) || !(fire_max_volume_step > 0) || fire_max_volume_step > 0.05)
    throw ConfigError("FIRE volume control: rescale tolerance must be positive and the volume step in (0, 0.05]");
  const bool poly = !(shape.empty() || shape == "sphere");
  if (!(checkpoint_interval >= 0) || !std::isfinite(checkpoint_interval))
    throw ConfigError("checkpoint interval must be >= 0 tau (0 = no checkpoints)");
  if (checkpoint_interval > 0 && checkpoint_path.empty())
    throw ConfigError("checkpoints need a checkpoint path");
  if (resume) {
    if (initial) throw ConfigError("a run resumes from a checkpoint or starts from an initial scene, not both");
    const auto& md = resume->metadata;
    auto is = [&](const char* key, const std::string& want) {
      const auto it = md.find(key);
      return it != md.end() && it->second == want;
    };
    if (!is("protocol", kIsotropicCheckpoint))
      throw ConfigError("not a checkpoint of an isotropic compaction (protocol: " +
                        (md.count("protocol") ? md.at("protocol") : std::string("none")) + ")");
    // The protocol's state is only meaningful for the run that wrote it.
    if (!is("seed", std::to_string(seed)) || !is("p_over_estar_target", format_exact(pressure)) ||
        !is("p_over_estar_preload", format_exact(preload_pressure)) || !is("shape", poly ? shape : "sphere") ||
        static_cast<int>(resume->scene.particles.radius.size()) != n_particles)
      throw ConfigError("the checkpoint is of another run (seed, N, shape or pressures differ)");
    if (poly && resume->scene.merge_length != merge_length)
      throw ConfigError("the checkpoint's run merged points within " + std::to_string(resume->scene.merge_length) +
                        " d, this one within " + std::to_string(merge_length) +
                        " d: resume with the same --merge-length (a run begun before 2026-12-24 without one: "
                        "--merge-length 0)");
  }
  if (initial) {
    if (initial->polyhedral() != poly || (poly && initial->shape != shape))
      throw ConfigError("the initial scene holds '" + initial->shape + "' particles, not '" + shape + "'");
    if (poly && std::abs(initial->rounding - rounding) > 1e-12 * std::max(1.0, rounding))
      throw ConfigError("the initial scene's rounding is " + std::to_string(initial->rounding) + ", not " +
                        std::to_string(rounding));
    if (static_cast<int>(initial->particles.radius.size()) != n_particles)
      throw ConfigError("the initial scene holds " + std::to_string(initial->particles.radius.size()) +
                        " particles, not " + std::to_string(n_particles));
  }
  if (poly) {
    if (!(rounding > 0) || rounding > 0.2)
      throw ConfigError("--rounding r_s must be in (0, 0.2] d for polyhedra");
    if (polydispersity != 0) throw ConfigError("polyhedral scenes are monodisperse: --polydispersity must be 0");
    if (!(merge_length >= 0) || merge_length > 0.2)
      throw ConfigError("--merge-length must be in [0, 0.2] d (0 = no merging; it should stay well below the edge "
                        "length, so that only near-coincident points of a contact share their spring)");
    const double limit = polyhedron_dt_limit_tau(shape, rounding, engine);
    if (engine.dt_fraction > limit)
      throw ConfigError("time step " + std::to_string(engine.dt_fraction) + " tau is above the stability limit " +
                        std::to_string(limit) + " tau of '" + shape + "' (40 contact points with lever arms)");
    const SpheroPolyhedron sp = scene_polyhedron(shape, rounding);
    const double db = 2 * sp.bounding_radius;
    const double phi_b = phi_gas * db * db * db * M_PI / 6.0 / sp.volume;
    if (phi_b > 0.35)
      throw ConfigError("--phi-gas " + std::to_string(phi_gas) + " puts the bounding spheres of '" + shape +
                        "' at " + std::to_string(phi_b) + " > 0.35: use at most " +
                        std::to_string(0.35 * phi_gas / phi_b));
    const double L = std::cbrt(n_particles * sp.volume / 0.75);
    if (!(2 * sp.bounding_radius + engine.skin < 0.5 * L))
      throw ConfigError("too few particles (" + std::to_string(n_particles) +
                        ") for a periodic cell of polyhedra: the cell would become narrower than "
                        "twice the interaction range 2 R_b + skin");
    engine.validate();
    servo.validate();
    return;
  }
  engine.validate();
  servo.validate();
  {
    // Smallest sphere: diameter (1 - w) before the rescaling to mean 1.
    const double dmin = 1 - polydispersity;
    const double mmin = engine.density * M_PI / 6 * dmin * dmin * dmin;
    const double tau = std::sqrt(engine.density * M_PI / 6 / engine.kn);
    const double limit = critical_time_step(engine, mmin) / tau;
    if (engine.dt_fraction > limit)
      throw ConfigError("time step " + std::to_string(engine.dt_fraction) +
                        " tau is above the stability limit " + std::to_string(limit) +
                        " tau for these particles and contact parameters");
  }
  // The cut-off must stay below half the cell width up to the densest state
  // reachable (Phi ~ 0.7 at the largest sizes).
  const double rmax = 0.5 * (1 + polydispersity);
  const double vol = n_particles * M_PI / 6.0 * (1 + polydispersity * polydispersity);  // <d^3> lower bound
  const double L = std::cbrt(vol / 0.7);
  if (!(2 * rmax + engine.skin < 0.5 * L))
    throw ConfigError("too few particles (" + std::to_string(n_particles) +
                      ") for a periodic cell: the cell would become narrower than twice the "
                      "interaction range 2 R_max + skin; use at least ~20 particles");
}

std::string waiting_names(int waiting) {
  if (waiting <= 0) return "";
  std::string out;
  const std::pair<int, const char*> names[] = {{kWaitKineticEnergy, "E_k/E_el"},
                                               {kWaitUnbalanced, "unbalanced"},
                                               {kWaitPressure, "p"},
                                               {kWaitContacts, "contacts"}};
  for (const auto& [bit, name] : names)
    if (waiting & bit) out += (out.empty() ? "" : " ") + std::string(name);
  return out;
}

namespace {

std::string csv_header() {
  return "time,phase,steps,phi,p_over_estar,z,kinetic_energy,ke_ratio,unbalanced_force,n_contacts\n";
}

std::string csv_row(const StateRow& r) {
  char b[320];
  std::snprintf(b, sizeof b, "%.6g,%d,%lld,%.8g,%.8g,%.6g,%.6g,%.6g,%.6g,%d\n", r.time, r.phase,
                static_cast<long long>(r.steps), r.phi, r.p_over_estar, r.z, r.kinetic_energy,
                r.ke_ratio, r.unbalanced, r.n_contacts);
  return b;
}

StateRow state_of(const Engine& e, int phase) {
  StateRow r;
  r.time = e.time() / e.time_unit();
  r.steps = e.steps();
  r.phase = phase;
  r.phi = e.solid_fraction();
  r.p_over_estar = e.pressure() / e.estar();
  r.n_contacts = e.n_contacts();
  r.z = 2.0 * e.n_contacts() / e.n_particles();
  const double d = 1.0;  // mean diameter in code units
  r.kinetic_energy = e.kinetic_energy() / (e.options().kn * d * d);
  const double el = e.elastic_energy();
  r.ke_ratio = el > 0 ? e.kinetic_energy() / el : INFINITY;
  r.unbalanced = e.unbalanced_ratio();
  r.unbalanced_force = e.unbalanced_force_ratio();
  return r;
}

}  // namespace

IsotropicSummary run_isotropic(const IsotropicOptions& opt, const ProgressFn& progress) {
  opt.validate();
  std::optional<FolderLock> lock;  // one process per output folder
  if (!opt.out_dir.empty()) {
    std::filesystem::create_directories(opt.out_dir);
    lock.emplace(folder_lock_path(opt.out_dir), "isotropic compaction");
  }
  const auto t0 = std::chrono::steady_clock::now();
  IsotropicSummary sum;
  const bool poly = !(opt.shape.empty() || opt.shape == "sphere");
  const std::map<std::string, std::string> rs = opt.resume ? opt.resume->metadata : std::map<std::string, std::string>{};
  // Every key must be there. The values are the protocol's doubles exactly
  // (%.17g), nan and inf included: nan is a quantity not known yet (the
  // secant of the volume steps before the first one), inf the E_k/E_el of a
  // packing without elastic energy.
  auto rnum = [&](const char* key) {
    const auto it = rs.find(key);
    if (it == rs.end()) throw InputError(opt.checkpoint_path, 0, std::string("checkpoint without '") + key + "'");
    char* end = nullptr;
    const double v = std::strtod(it->second.c_str(), &end);
    if (it->second.empty() || *end != '\0')
      throw InputError(opt.checkpoint_path, 0, std::string("checkpoint value of '") + key + "' is not a number: '" +
                                                   it->second + "'");
    return v;
  };
  auto rint = [&](const char* key) { return static_cast<std::int64_t>(std::llround(rnum(key))); };
  Scene start = opt.resume  ? opt.resume->scene
                : opt.initial ? *opt.initial
                : poly       ? random_polyhedra_gas(opt.n_particles, opt.phi_gas, opt.shape, opt.rounding, opt.seed,
                                                    opt.engine.density)
                             : random_gas(opt.n_particles, opt.phi_gas, opt.polydispersity, opt.seed, opt.engine.density);
  if (poly) {
    start.contact_normal = opt.contact_normal;
    start.merge_length = opt.merge_length;
  }
  // Rebuilt at every checkpoint (see checkpoint below).
  std::optional<Engine> eng;
  eng.emplace(std::move(start), opt.engine);
  // Steps of this run: a resumed scene carries its earlier ones, and the
  // check and state cadences count from where it starts (a checkpoint's run:
  // from where that run started).
  const std::int64_t s0 = opt.resume ? rint("iso_s0") : eng->steps();
  const double tau = eng->time_unit(), dt = eng->dt();
  sum.dt = dt / tau;
  auto steps_of = [&](double t_tau) {
    return std::max<std::int64_t>(1, static_cast<std::int64_t>(std::llround(t_tau * tau / dt)));
  };
  const std::int64_t chunk = 10;  // servo update interval, steps
  const std::int64_t per_check = std::max(chunk, steps_of(opt.check_interval) / chunk * chunk);
  const std::int64_t per_state = std::max(chunk, steps_of(opt.state_interval) / chunk * chunk);
  // The pressure held: the preload first (if any), then the target.
  const bool preload = opt.preload_pressure > 0;
  double target = preload ? opt.preload_pressure : opt.pressure;
  StressServo servo = StressServo::isotropic(target, opt.servo);
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();

  std::string csv = csv_header();
  Scene last_good = eng->scene();
  int phase = opt.initial ? 3 : 1, stable = 0, last_contacts = -1;
  StateRow row;
  bool done = false;
  std::unique_ptr<FireRelaxer> fire;
  // Fire: volume steps between fixed-cell relaxations, sized by
  // fire_volume_step from the secant of p(ln V) through the last two relaxed
  // states and the affine bulk modulus of the contacts.
  double last_u = NAN, last_p = NAN;
  // The packing is known to be jammed: the decompression after a static
  // preload (phase 4), or a hold started from a given scene that has borne
  // the target. Its volume steps are floored at every p (fire_volume_step):
  // a dip below fire_floor_from * target is then a rearrangement at fixed
  // volume, not an unjammed packing, and the unfloored step of a secant spoilt
  // by it overshot the target 5-15 times (N = 1000 polyhedra decompressed from
  // 3e-4 to 1e-4, docs/relaxation.md). A hold after the gas's compaction is not:
  // its p reached the target dynamically.
  bool jammed = false;
  auto volume_step = [&](Engine& e, double p) {
    const double u = std::log(e.cell().volume());
    double secant = NAN;  // -dp/du, in E*
    if (std::isfinite(last_p) && u != last_u && p > 0 && last_p > 0) secant = -(p - last_p) / (u - last_u);
    // The frozen network: affine modulus and overlap scale of fire_volume_step.
    const ContactNetwork net = e.contact_network();
    double s2 = 0, sd = 0, sl = 0;
    for (const ContactPoint& c : net.points) {
      const double ln = c.branch.dot(c.normal);
      s2 += c.kn * ln * ln;
      sd += c.overlap;
      sl += std::abs(ln);
    }
    const double k_aff = s2 / (9.0 * e.cell().volume()) / e.estar();
    const double expansion_scale = sl > 0 && sd > 0 ? 3.0 * sd / sl : 0.0;
    const double du = fire_volume_step(opt, p, target, secant, k_aff, expansion_scale, jammed);
    last_u = u;
    last_p = p;
    e.mix_velocities(0, 0, 0, 0);
    e.deform_affinely(std::exp(du / 3.0) * Eigen::Matrix3d::Identity());
  };
  std::int64_t hold_start = -1;
  bool interrupted = false;
  double ke_max = 0;  // largest E_k/E_el since the last check (hold phases)
  double last_ke_max = NAN;  // of the last check interval
  int ke_only = 0;           // consecutive checks failing E_k/E_el alone (FIRE hold)
  int waiting = -1;          // StateRow::waiting: what the last check of this hold failed
  if (opt.resume) {
    phase = static_cast<int>(rint("iso_phase"));
    stable = static_cast<int>(rint("iso_stable"));
    last_contacts = static_cast<int>(rint("iso_last_contacts"));
    hold_start = rint("iso_hold_start");
    last_u = rnum("iso_last_u");
    last_p = rnum("iso_last_p");
    last_ke_max = rnum("iso_last_ke_max");
    ke_only = static_cast<int>(rint("iso_ke_only"));
    // Checkpoints before the key: jammed as far as the phase tells.
    jammed = rs.count("iso_jammed") ? rint("iso_jammed") != 0 : phase == 4;
    sum.fire_restarts = rint("iso_fire_restarts");
    sum.polish_step = rint("iso_polish_step");
    sum.preload_steps = rint("iso_preload_steps");
    sum.preload_zc = rnum("iso_preload_zc");
    sum.preload_phi = rnum("iso_preload_phi");
    if (phase == 4) {
      target = opt.pressure;
      servo = StressServo::isotropic(target, opt.servo);
    }
    if (rint("iso_polish")) eng->set_drag(opt.polish_drag);
    if (rint("iso_fire")) {
      fire = std::make_unique<FireRelaxer>(*eng, opt.fire);
      fire->restore({rnum("iso_fire_dt"), rnum("iso_fire_alpha"), static_cast<int>(rint("iso_fire_n_pos"))});
    }
    // The state CSV of the run so far; a copy longer than the checkpoint's
    // (killed between the two writes) is cut back to it.
    std::ifstream in(opt.checkpoint_path + ".csv", std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    csv = text.str();
    const auto bytes = static_cast<std::size_t>(rint("iso_csv_bytes"));
    if (!in || csv.size() < bytes)
      throw InputError(opt.checkpoint_path + ".csv", 0,
                       "the state CSV of the checkpoint is missing or shorter than the checkpoint says");
    csv.resize(bytes);
  }
  const std::int64_t per_checkpoint =
      opt.checkpoint_interval > 0 ? std::max(per_check, steps_of(opt.checkpoint_interval) / per_check * per_check) : 0;
  bool polish = opt.resume && rint("iso_polish");
  // Started from a given scene (`initial`), the run or the one it resumes.
  const bool from_initial = opt.initial || (opt.resume && rint("iso_initial"));
  // Checkpoint at a check: the running state is written, and the engine (and
  // FIRE on it) rebuilt from that very text, as a resumed run rebuilds it.
  auto checkpoint = [&]() {
    Snapshot c;
    c.scene = eng->scene();
    const auto num = format_exact;
    const FireRelaxer::State fs = fire ? fire->state() : FireRelaxer::State{};
    c.metadata = {{"protocol", kIsotropicCheckpoint},
                  {"shape", poly ? opt.shape : "sphere"},
                  {"seed", std::to_string(opt.seed)},
                  {"p_over_estar_target", num(opt.pressure)},
                  {"p_over_estar_preload", num(opt.preload_pressure)},
                  {"iso_s0", std::to_string(s0)},
                  {"iso_initial", from_initial ? "1" : "0"},
                  {"iso_phase", std::to_string(phase)},
                  {"iso_stable", std::to_string(stable)},
                  {"iso_last_contacts", std::to_string(last_contacts)},
                  {"iso_hold_start", std::to_string(hold_start)},
                  {"iso_last_u", num(last_u)},
                  {"iso_last_p", num(last_p)},
                  {"iso_last_ke_max", num(last_ke_max)},
                  {"iso_ke_only", std::to_string(ke_only)},
                  {"iso_jammed", jammed ? "1" : "0"},
                  {"iso_fire_restarts", std::to_string(sum.fire_restarts + (fire ? fire->stats().restarts : 0))},
                  {"iso_polish_step", std::to_string(sum.polish_step)},
                  {"iso_polish", polish ? "1" : "0"},
                  {"iso_preload_steps", std::to_string(sum.preload_steps)},
                  {"iso_preload_zc", num(sum.preload_zc)},
                  {"iso_preload_phi", num(sum.preload_phi)},
                  {"iso_fire", fire ? "1" : "0"},
                  {"iso_fire_dt", num(fs.dt)},
                  {"iso_fire_alpha", num(fs.alpha)},
                  {"iso_fire_n_pos", std::to_string(fs.n_pos)},
                  {"iso_csv_bytes", std::to_string(csv.size())}};
    const std::string text = format_snapshot(c);
    write_file_atomic(opt.checkpoint_path + ".csv", csv);
    write_file_atomic(opt.checkpoint_path, text);
    const Snapshot back = parse_snapshot(text, opt.checkpoint_path);
    const bool had_fire = static_cast<bool>(fire);
    if (fire) sum.fire_restarts += fire->stats().restarts;
    fire.reset();  // detached before its engine goes
    eng.emplace(back.scene, opt.engine);
    if (polish) eng->set_drag(opt.polish_drag);
    if (had_fire) {
      fire = std::make_unique<FireRelaxer>(*eng, opt.fire);
      fire->restore(fs);
    }
    last_good = eng->scene();
  };
  // A resumed run may already be past a smaller step limit: then no check is
  // made in this call, and the message must not report an unset row.
  const std::int64_t call_start = eng->steps();
  while (!done && eng->steps() - s0 < opt.max_steps) {
    if (phase >= 3 && hold_start < 0) {
      hold_start = eng->steps();
      if (opt.relax == IsotropicOptions::Relax::Fire) fire = std::make_unique<FireRelaxer>(*eng, opt.fire);
    }
    if (phase == 1) eng->set_velocity_gradient(-opt.fast_rate / tau * I);
    else if (phase == 2) eng->set_velocity_gradient(-opt.slow_rate / tau * I);
    else if (fire) eng->set_velocity_gradient(Eigen::Matrix3d::Zero());
    else eng->set_velocity_gradient(servo.velocity_gradient(eng->stress() / eng->estar()) / tau);
    eng->run(chunk);
    if (eng->failed()) {
      sum.status = RunStatus::Failed;
      sum.message = eng->failure() + "; the snapshot holds the last good state (step " +
                    std::to_string(last_good.steps) + ")";
      break;
    }
    if (phase >= 3) {
      // E_k/E_el judged by its largest value since the last check, not the
      // value at the check: a FIRE restart zeroes the velocities, and a check
      // right after one would read an unrelaxed packing as static.
      const double el = eng->elastic_energy();
      ke_max = std::max(ke_max, el > 0 ? eng->kinetic_energy() / el : INFINITY);
    }
    if (phase == 1 && eng->solid_fraction() >= opt.phi_fast) phase = 2;
    if (phase == 2 && eng->pressure() / eng->estar() >= target) phase = 3;
    const std::int64_t s = eng->steps();
    if ((s - s0) % per_state == 0) {
      row = state_of(*eng, phase);
      row.waiting = phase >= 3 ? waiting : -1;
      csv += csv_row(row);
      if (progress) progress(row);
      if (opt.on_state) opt.on_state(*eng, row);
    }
    if ((s - s0) % per_check == 0) {
      last_good = eng->scene();
      if (opt.stop && opt.stop()) {
        interrupted = true;
        break;
      }
      if (phase >= 3) {
        if ((s - s0) % per_state != 0) row = state_of(*eng, phase);
        const int nc = eng->n_contacts();
        stable = (nc == last_contacts) ? stable + 1 : 0;
        last_contacts = nc;
        const bool on_target = std::abs(row.p_over_estar / target - 1) < opt.pressure_tol;
        if ((phase == 4 || from_initial) && row.p_over_estar >= (1 - opt.pressure_tol) * target) jammed = true;
        waiting = (ke_max < opt.ke_tol ? 0 : kWaitKineticEnergy) |
                  (row.unbalanced < opt.unbalanced_tol ? 0 : kWaitUnbalanced) | (on_target ? 0 : kWaitPressure) |
                  (stable >= opt.stable_checks ? 0 : kWaitContacts);
        const bool all_but_ke = (waiting & ~kWaitKineticEnergy) == 0;
        done = waiting == 0;
        last_ke_max = ke_max;
        ke_max = 0;
        if (fire && poly && opt.fire_polish_checks > 0) {
          ke_only = (all_but_ke && !done) ? ke_only + 1 : 0;
          if (ke_only >= opt.fire_polish_checks) {
            sum.fire_restarts += fire->stats().restarts;
            fire.reset();  // restores the engine's step
            eng->set_drag(opt.polish_drag);
            polish = true;
            sum.polish_step = s;
            stable = 0;
            last_contacts = -1;
          }
        }
        if (done && preload && phase == 3) {
          // Static at the preload: record it, then decompress to the target.
          const Microstructure m = analyze(eng->contact_network());
          sum.preload_steps = s;
          sum.preload_zc = m.zc_nonrattler;
          sum.preload_phi = m.phi;
          done = false;
          phase = 4;
          waiting = -1;  // a new hold
          target = opt.pressure;
          servo = StressServo::isotropic(target, opt.servo);
          stable = 0;
          last_contacts = -1;
          ke_only = 0;
          if (opt.relax == IsotropicOptions::Relax::Fire && !fire) {
            // The preload ended in the drag polish: the decompression is FIRE's again.
            eng->set_drag(opt.engine.drag);
            polish = false;
            fire = std::make_unique<FireRelaxer>(*eng, opt.fire);
          }
          continue;
        }
        // The unbalanced-force ratio is relative to the mean contact force, so
        // it does not fall in an unjammed packing: below half the target the
        // volume is stepped at once.
        // No volume step on the last check: the state kept must be a relaxed one.
        if (fire && !on_target && s - s0 + per_check <= opt.max_steps &&
            (row.unbalanced_force < opt.fire_rescale_unbalanced || row.p_over_estar < 0.5 * target)) {
          volume_step(*eng, row.p_over_estar);
          if (eng->failed()) {
            sum.status = RunStatus::Failed;
            sum.message = eng->failure() + " (volume step); the snapshot holds the last good state";
            break;
          }
          fire->reset();
          stable = 0;
          last_contacts = -1;
        }
      }
      if (per_checkpoint > 0 && !done && (s - s0) % per_checkpoint == 0) checkpoint();
    }
  }
  if (fire) {
    sum.fire_restarts += fire->stats().restarts;
    fire.reset();
  }
  sum.hold_steps = hold_start < 0 ? 0 : eng->steps() - hold_start;
  if (sum.status != RunStatus::Failed) {
    sum.status = done ? RunStatus::Converged : RunStatus::NotConverged;
    if (done) {
      sum.message = "static: all relaxation criteria met";
    } else {
      // Name what was missing at the last check, so that a stalled run says why
      // (E_k/E_el as judged: its largest value over the last check interval).
      const bool no_step = eng->steps() == call_start && !interrupted;
      if (no_step) row = state_of(*eng, phase);
      const double ke = phase >= 3 && std::isfinite(last_ke_max) ? last_ke_max : row.ke_ratio;
      char b[480];
      std::snprintf(b, sizeof b,
                    "phase %d; %s: p/E* %.4g for target %.4g +- %.2g, E_kin/E_el %.3g (< %.3g), "
                    "unbalanced %.3g (< %.3g), contacts unchanged over %d of %d checks)%s",
                    phase, no_step ? "state then" : "last check", row.p_over_estar, target,
                    opt.pressure_tol * target, ke, opt.ke_tol, row.unbalanced, opt.unbalanced_tol, stable,
                    opt.stable_checks,
                    row.p_over_estar < 0.5 * target && !(ke < 1)
                        ? ": the packing is not jammed (no force-bearing network)"
                        : "");
      sum.message = no_step ? "max_steps " + std::to_string(opt.max_steps) +
                                  " was already reached when this call began, at step " +
                                  std::to_string(call_start) + ", before the relaxation criteria were met (" + b
                            : std::string("max_steps reached before the relaxation criteria were met (") + b;
    }
    if (interrupted)
      sum.message = "interrupted at step " + std::to_string(eng->steps()) +
                    " (stop request); the snapshot holds that state, not a static one";
  }
  const bool failed = sum.status == RunStatus::Failed;
  Scene final_scene = failed ? last_good : eng->scene();
  // Microstructure of the state kept (for a failure: the last good one).
  if (failed) {
    Engine back(final_scene, opt.engine);
    sum.micro = analyze(back.contact_network());
    sum.p_over_estar = back.pressure() / back.estar();
    row = state_of(back, phase);
  } else {
    sum.micro = analyze(eng->contact_network());
    sum.p_over_estar = eng->pressure() / eng->estar();
    row = state_of(*eng, phase);
  }
  sum.phi = sum.micro.phi;
  // The value the static criterion judged (largest over the last check
  // interval), not the instantaneous one, which a FIRE restart zeroes.
  sum.ke_ratio = std::isfinite(last_ke_max) && !failed ? std::max(last_ke_max, row.ke_ratio) : row.ke_ratio;
  sum.unbalanced = row.unbalanced;
  sum.steps = final_scene.steps;
  sum.time = final_scene.time / tau;
  sum.neighbor_builds = eng->neighbor_builds();
  if (!opt.out_dir.empty()) {
    Snapshot snap;
    snap.scene = std::move(final_scene);
    const auto num = format_exact;
    snap.metadata = {{"protocol", "isotropic"},
                     {"shape", poly ? opt.shape : "sphere"},
                     {"rounding", num(poly ? opt.rounding : 0.0)},
                     {"contact_normal", poly ? contact_normal_name(opt.contact_normal) : "point"},
                     {"merge_length", num(poly ? opt.merge_length : 0.0)},
                     {"status", to_string(sum.status)},
                     {"seed", std::to_string(opt.seed)},
                     {"p_over_estar_target", num(opt.pressure)},
                     {"polydispersity", num(opt.polydispersity)},
                     {"kn", num(opt.engine.kn)},
                     {"alpha_t", num(opt.engine.alpha_t)},
                     {"mu", num(opt.engine.mu)},
                     {"relax", to_string(opt.relax)},
                     {"restitution", num(opt.engine.restitution)},
                     {"tangential_damping", num(opt.engine.tangential_damping)},
                     {"density", num(opt.engine.density)},
                     {"dt_tau", num(sum.dt)},
                     {"time_unit_tau", num(tau)}};
    if (preload) snap.metadata["p_over_estar_preload"] = num(opt.preload_pressure);
    if (from_initial) snap.metadata["resumed_from_step"] = std::to_string(s0);
    sum.snapshot_path = opt.out_dir + "/snapshot.txt";
    sum.state_path = opt.out_dir + "/state.csv";
    write_snapshot(sum.snapshot_path, snap);
    std::string meta = "# protocol: isotropic\n# seed: " + std::to_string(opt.seed) +
                       "\n# p_over_estar_target: " + num(opt.pressure) +
                       "\n# time: tau = sqrt(m/k_n); kinetic_energy in k_n d^2; version: 1\n";
    write_file_atomic(sum.state_path, meta + csv);
  }
  sum.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

}  // namespace polyelastic::dem
