#include "polyelastic/dem/engine.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "polyelastic/common/error.hpp"

namespace polyelastic::dem {

void EngineOptions::validate() const {
  auto need = [](bool ok, const char* msg) {
    if (!ok) throw ConfigError(msg);
  };
  need(kn > 0 && std::isfinite(kn), "k_n must be positive");
  need(alpha_t >= 0 && alpha_t <= 1, "alpha_t (k_t/k_n) must be in [0, 1]");
  need(mu >= 0 && std::isfinite(mu), "friction coefficient mu must be >= 0");
  need(restitution > 0 && restitution <= 1, "restitution coefficient must be in (0, 1]");
  need(tangential_damping >= 0 && std::isfinite(tangential_damping),
       "tangential damping ratio must be >= 0");
  need(density > 0 && std::isfinite(density), "density must be positive");
  need(dt_fraction > 0 && std::isfinite(dt_fraction), "time step fraction must be positive");
  need(skin > 0 && std::isfinite(skin), "neighbour skin must be positive");
  need(drag >= 0 && std::isfinite(drag), "drag must be >= 0");
  need(max_overlap > 0, "overlap bound must be positive");
  need(threads >= 1, "threads must be >= 1");
#ifndef _OPENMP
  need(threads == 1, "this build has no OpenMP: threads must be 1");
#endif
}

double critical_time_step(const EngineOptions& opt, double min_mass) {
  const double keff = opt.mu > 0 ? std::max(opt.kn, 3.5 * opt.alpha_t * opt.kn) : opt.kn;
  const double omega2 = 2.0 * 12.0 * keff / min_mass;
  return 2.0 / std::sqrt(omega2);
}

Engine::Engine(Scene scene, const EngineOptions& opt) : opt_(opt), scene_(std::move(scene)) {
  opt_.validate();
  SphereParticles& p = scene_.particles;
  const int n = p.size();
  if (n < 2) throw ConfigError("a scene needs at least 2 particles");
  if (static_cast<int>(p.x.size()) != 3 * n || static_cast<int>(p.v.size()) != 3 * n ||
      static_cast<int>(p.w.size()) != 3 * n || static_cast<int>(p.mass.size()) != n)
    throw ConfigError("particle arrays have inconsistent sizes");
  double dsum = 0, mmin = INFINITY;
  for (int i = 0; i < n; ++i) {
    if (!(p.radius[i] > 0) || !std::isfinite(p.radius[i]))
      throw ConfigError("particle " + std::to_string(i) + " has a non-positive radius");
    p.mass[i] = opt_.density * 4.0 / 3.0 * M_PI * std::pow(p.radius[i], 3);
    dsum += 2 * p.radius[i];
    mmin = std::min(mmin, p.mass[i]);
  }
  for (double q : p.x) if (!std::isfinite(q)) throw NumericalError("scene has a non-finite position");
  for (double q : p.v) if (!std::isfinite(q)) throw NumericalError("scene has a non-finite velocity");
  mean_diameter_ = dsum / n;
  tau_ = std::sqrt(opt_.density * M_PI / 6.0 * std::pow(mean_diameter_, 3) / opt_.kn);
  dt_ = opt_.dt_fraction * tau_;
  const double dtc = critical_time_step(opt_, mmin);
  if (dt_ > dtc) {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "time step %.4g tau is above the stability limit %.4g tau (2/omega_max over 12 "
                  "contacts of the lightest particle)",
                  opt_.dt_fraction, dtc / tau_);
    throw ConfigError(buf);
  }
  frictional_ = opt_.mu > 0;
  law_.kn = opt_.kn;
  law_.kt = opt_.alpha_t * opt_.kn;
  law_.mu = opt_.mu;
  law_.damp = 2.0 * restitution_to_beta(opt_.restitution) * std::sqrt(opt_.kn);
  law_.damp_t = opt_.tangential_damping * law_.damp;
  law_.dt = dt_;
  uniform_sqrt_meff_ = std::sqrt(0.5 * p.mass[0]);
  for (int i = 1; i < n; ++i)
    if (p.mass[i] != p.mass[0]) uniform_sqrt_meff_ = 0;
  inv_mass_.resize(n);
  inv_inertia_.resize(n);
  for (int i = 0; i < n; ++i) {
    inv_mass_[i] = 1.0 / p.mass[i];
    inv_inertia_[i] = 1.0 / (0.4 * p.mass[i] * p.radius[i] * p.radius[i]);
  }
  f_.assign(3 * n, 0.0);
  t_.assign(3 * n, 0.0);
  if (opt_.threads > 1) {
    fbuf_.assign(opt_.threads - 1, std::vector<double>(3 * n, 0.0));
    tbuf_.assign(opt_.threads - 1, std::vector<double>(3 * n, 0.0));
  }
  set_velocity_gradient(scene_.velocity_gradient);
  NeighborList::shift_table(scene_.cell, shift_);
  rebuild();
  if (failed()) throw ConfigError("cannot build the neighbour list: " + failure_);
  if (frictional_) {
    for (const ContactRecord& c : scene_.contacts) {
      if (c.i < 0 || c.j < 0 || c.i >= n || c.j >= n || c.i == c.j)
        throw ConfigError("contact record with invalid particle indices");
      const int k = nlist_.find(std::min(c.i, c.j), std::max(c.i, c.j));
      if (k < 0) continue;  // pair no longer within reach: its history is void
      const double sgn = c.i < c.j ? 1.0 : -1.0;  // xi is j relative to i
      history_[k] = V3(sgn * c.history[0], sgn * c.history[1], sgn * c.history[2]);
    }
  }
  scene_.contacts.clear();
  // Initial evaluation without advancing the history (it already holds the
  // increment of the last step), then the forces of the run that was saved, if any.
  // The evaluation at the current (full-step) velocities may cap sliding
  // contacts differently: keep the stored history as it is.
  const std::vector<V3> saved_history = history_;
  law_.dt = 0;
  compute_forces(true);
  law_.dt = dt_;
  history_ = saved_history;
  if (!std::isfinite(acc_.sum_fn)) throw NumericalError("initial contact forces are not finite");
  if (scene_.force.size() == f_.size() && scene_.torque.size() == t_.size()) {
    for (double q : scene_.force) if (!std::isfinite(q)) throw NumericalError("scene has a non-finite force");
    f_ = scene_.force;
    if (frictional_) t_ = scene_.torque;
  }
  scene_.force.clear();
  scene_.torque.clear();
}

void Engine::set_velocity_gradient(const Eigen::Matrix3d& L) {
  if (!L.allFinite()) throw ConfigError("velocity gradient is not finite");
  scene_.velocity_gradient = L;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) L_[3 * r + c] = L(r, c);
  deforming_ = !L.isZero(0.0);
}

void Engine::rebuild() {
  SphereParticles& p = scene_.particles;
  const int n = p.size();
  // Keep the keys of the pairs that carry history, to carry it over.
  std::vector<int> old_start, old_j;
  std::vector<V3> old_h;
  if (frictional_ && nlist_.n_pairs() > 0) {
    old_start.assign(nlist_.start(), nlist_.start() + n + 1);
    old_j.assign(nlist_.neighbor(), nlist_.neighbor() + nlist_.n_pairs());
    old_h.swap(history_);
  }
  wrap_positions(scene_.cell, p.x.data(), n);
  if (!nlist_.build(scene_.cell, p.x.data(), p.radius.data(), n, opt_.skin)) {
    failure_ = nlist_.error();
    return;
  }
  if (frictional_) {
    history_.assign(nlist_.n_pairs(), V3{});
    if (!old_h.empty()) {
      // Both lists are sorted by j within each row: merge row by row. The key
      // (i, j, feature) is unique because cut-offs are below half the cell width.
      const int* ns = nlist_.start();
      const int* nj = nlist_.neighbor();
      for (int i = 0; i < n; ++i) {
        int a = old_start[i], b = ns[i];
        while (a < old_start[i + 1] && b < ns[i + 1]) {
          if (old_j[a] < nj[b]) ++a;
          else if (old_j[a] > nj[b]) ++b;
          else history_[b++] = old_h[a++];
        }
      }
    }
  }
  // Thread ranges with equal numbers of pairs.
  const int T = opt_.threads;
  chunk_.assign(T + 1, n);
  chunk_[0] = 0;
  const int* s = nlist_.start();
  for (int t = 1, i = 0; t < T; ++t) {
    const long target = static_cast<long>(nlist_.n_pairs()) * t / T;
    while (i < n && s[i] < target) ++i;
    chunk_[t] = i;
  }
}

PairLoopInput Engine::loop_input() const {
  const SphereParticles& p = scene_.particles;
  PairLoopInput in;
  in.x = p.x.data();
  in.v = p.v.data();
  in.w = p.w.data();
  in.radius = p.radius.data();
  in.mass = p.mass.data();
  in.start = nlist_.start();
  in.neighbor = nlist_.neighbor();
  in.image = nlist_.image();
  in.shift = shift_.data();
  in.L = L_;
  in.sqrt_meff = uniform_sqrt_meff_;
  in.law = law_;
  return in;
}

template <class Law, bool kDiag>
void Engine::compute_forces_with() {
  const int n = n_particles();
  const PairLoopInput in = loop_input();
  typename Law::History* hist = nullptr;
  if constexpr (Law::kHistory) hist = history_.data();
  std::fill(f_.begin(), f_.end(), 0.0);
  if constexpr (Law::kHistory) std::fill(t_.begin(), t_.end(), 0.0);
  const int T = opt_.threads;
  acc_.max_overlap = 0;
  if (T == 1) {
    if constexpr (kDiag) acc_ = PairAccum{};
    sphere_pair_loop<Law, kDiag>(in, 0, n, hist, f_.data(), t_.data(), acc_);
    return;
  }
#ifdef _OPENMP
  std::vector<PairAccum> accs(T);
#pragma omp parallel num_threads(T)
  {
    const int id = omp_get_thread_num();
    double* f = id == 0 ? f_.data() : fbuf_[id - 1].data();
    double* t = id == 0 ? t_.data() : tbuf_[id - 1].data();
    if (id > 0) {
      std::fill(fbuf_[id - 1].begin(), fbuf_[id - 1].end(), 0.0);
      if constexpr (Law::kHistory) std::fill(tbuf_[id - 1].begin(), tbuf_[id - 1].end(), 0.0);
    }
    sphere_pair_loop<Law, kDiag>(in, chunk_[id], chunk_[id + 1], hist, f, t, accs[id]);
#pragma omp barrier
#pragma omp for schedule(static)
    for (int k = 0; k < 3 * n; ++k) {
      for (int b = 0; b < T - 1; ++b) f_[k] += fbuf_[b][k];
      if constexpr (Law::kHistory)
        for (int b = 0; b < T - 1; ++b) t_[k] += tbuf_[b][k];
    }
  }
  if constexpr (kDiag) {
    acc_ = PairAccum{};
    for (const auto& a : accs) acc_.add(a);
  } else {
    for (const auto& a : accs) acc_.max_overlap = std::max(acc_.max_overlap, a.max_overlap);
  }
#endif
}

void Engine::compute_forces(bool diagnostics) {
  if (frictional_) {
    if (diagnostics) compute_forces_with<FrictionalLinear, true>();
    else compute_forces_with<FrictionalLinear, false>();
  } else {
    if (diagnostics) compute_forces_with<FrictionlessLinear, true>();
    else compute_forces_with<FrictionlessLinear, false>();
  }
}

void Engine::kick(double h, double c) {
  SphereParticles& p = scene_.particles;
  const int n = p.size();
  double* v = p.v.data();
  const double* f = f_.data();
  for (int i = 0; i < n; ++i) {
    const double a = h * inv_mass_[i];
    v[3 * i] = c * v[3 * i] + a * f[3 * i];
    v[3 * i + 1] = c * v[3 * i + 1] + a * f[3 * i + 1];
    v[3 * i + 2] = c * v[3 * i + 2] + a * f[3 * i + 2];
  }
  if (frictional_) {
    double* w = p.w.data();
    const double* t = t_.data();
    for (int i = 0; i < n; ++i) {
      const double a = h * inv_inertia_[i];
      w[3 * i] = c * w[3 * i] + a * t[3 * i];
      w[3 * i + 1] = c * w[3 * i + 1] + a * t[3 * i + 1];
      w[3 * i + 2] = c * w[3 * i + 2] + a * t[3 * i + 2];
    }
  }
}

void Engine::drift() {
  SphereParticles& p = scene_.particles;
  const int n = p.size();
  double* x = p.x.data();
  const double* v = p.v.data();
  if (!deforming_) {
    for (int k = 0; k < 3 * n; ++k) x[k] += dt_ * v[k];
    return;
  }
  double F[9];
  for (int k = 0; k < 9; ++k) F[k] = dt_ * L_[k] + (k % 4 == 0 ? 1.0 : 0.0);
  for (int i = 0; i < n; ++i) {
    const V3 y = V3::load(x + 3 * i) + dt_ * V3::load(v + 3 * i);
    matvec(F, y).store(x + 3 * i);
  }
  scene_.cell.deform(scene_.velocity_gradient, dt_);
  NeighborList::shift_table(scene_.cell, shift_);
}

void Engine::run(std::int64_t nsteps) {
  if (failed()) return;
  SphereParticles& p = scene_.particles;
  // Drag is integrated exactly over each half step, v <- c v + h f/m with
  // c = exp(-drag h); it is not part of f_, so the unbalanced-force ratio sees
  // contact forces only. Between two steps the closing half kick and the next
  // opening one use the same forces and fuse into v <- c^2 v + (1 + c) h f/m.
  const double h = 0.5 * dt_;
  const double c = opt_.drag > 0 ? std::exp(-opt_.drag / tau_ * h) : 1.0;
  for (std::int64_t s = 0; s < nsteps; ++s) {
    if (s == 0) kick(h, c);
    drift();
    if (nlist_.needs_rebuild(scene_.cell, p.x.data())) {
      rebuild();
      if (failed()) { kick(h, c); return; }
    }
    // Stress and counts only on the last step, where they are read; the
    // overlap bound every step, the finiteness of the forces once per call.
    const bool last = s + 1 == nsteps;
    compute_forces(last);
    if (!last) kick((1 + c) * h, c * c);
    else kick(h, c);
    scene_.time += dt_;
    ++scene_.steps;
    if (acc_.max_overlap >= opt_.max_overlap * mean_diameter_ || (last && !std::isfinite(acc_.sum_fn))) {
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "blow-up at step %lld: largest overlap %.4g d (bound %.4g d), sum of normal "
                    "forces %.4g",
                    static_cast<long long>(scene_.steps), acc_.max_overlap / mean_diameter_,
                    opt_.max_overlap, acc_.sum_fn);
      failure_ = buf;
      return;
    }
  }
}

Eigen::Matrix3d Engine::contact_stress() const {
  Eigen::Matrix3d s;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) s(r, c) = acc_.stress[3 * r + c];
  s /= scene_.cell.volume();
  return 0.5 * (s + s.transpose());
}

Eigen::Matrix3d Engine::stress() const {
  const SphereParticles& p = scene_.particles;
  Eigen::Matrix3d k = Eigen::Matrix3d::Zero();
  for (int i = 0; i < p.size(); ++i) {
    const Eigen::Vector3d v(p.v[3 * i], p.v[3 * i + 1], p.v[3 * i + 2]);
    k += p.mass[i] * v * v.transpose();
  }
  return contact_stress() + k / scene_.cell.volume();
}

double Engine::solid_fraction() const {
  double vs = 0;
  for (double r : scene_.particles.radius) vs += 4.0 / 3.0 * M_PI * r * r * r;
  return vs / scene_.cell.volume();
}

double Engine::kinetic_energy() const {
  const SphereParticles& p = scene_.particles;
  double e = 0;
  for (int i = 0; i < p.size(); ++i) {
    const V3 v = V3::load(&p.v[3 * i]);
    e += 0.5 * p.mass[i] * norm2(v);
    if (frictional_) e += 0.5 / inv_inertia_[i] * norm2(V3::load(&p.w[3 * i]));
  }
  return e;
}

double Engine::unbalanced_force_ratio() const {
  const int n = n_particles();
  if (acc_.n_contacts == 0 || !(acc_.sum_fn > 0)) return 1.0;
  double s = 0;
  for (int i = 0; i < n; ++i) s += norm(V3::load(&f_[3 * i]));
  return (s / n) / (acc_.sum_fn / acc_.n_contacts);
}

namespace {

// Visits every overlapping list pair with its geometry and the force of the
// contact law evaluated without advancing the history (dt = 0).
template <class Law, class Visit>
void visit_contacts(const PairLoopInput& in0, int n, const V3* history, Visit&& visit) {
  PairLoopInput in = in0;
  in.law.dt = 0;
  for (int i = 0; i < n; ++i) {
    const V3 xi = V3::load(in.x + 3 * i);
    for (int k = in.start[i]; k < in.start[i + 1]; ++k) {
      const int j = in.neighbor[k];
      const V3 l = V3::load(in.x + 3 * j) - xi + in.shift[in.image[k]];
      ContactGeometry g;
      if (!detect(Sphere{in.radius[i]}, Sphere{in.radius[j]}, l, g)) continue;
      V3 vrel = V3::load(in.v + 3 * j) - V3::load(in.v + 3 * i) + matvec(in.L, l);
      typename Law::History h{};
      if constexpr (Law::kHistory) {
        vrel += cross(V3::load(in.w + 3 * j), g.rj) - cross(V3::load(in.w + 3 * i), g.ri);
        h = history[k];
      }
      const double mi = in.mass[i], mj = in.mass[j];
      const ContactResult r =
          Law::force({g.n, g.overlap, vrel, std::sqrt(mi * mj / (mi + mj))}, in.law, h);
      V3 xi_out{};
      if constexpr (Law::kHistory) xi_out = h;
      visit(i, j, k, l, g, r, xi_out);
    }
  }
}

Eigen::Vector3d E(const V3& v) { return {v.x, v.y, v.z}; }

}  // namespace

double Engine::elastic_energy() const {
  double e = 0;
  const double kt = law_.kt;
  auto add = [&](int, int, int, const V3&, const ContactGeometry& g, const ContactResult&,
                 const V3& xi) { e += 0.5 * law_.kn * g.overlap * g.overlap + 0.5 * kt * norm2(xi); };
  if (frictional_) visit_contacts<FrictionalLinear>(loop_input(), n_particles(), history_.data(), add);
  else visit_contacts<FrictionlessLinear>(loop_input(), n_particles(), nullptr, add);
  return e;
}

ContactNetwork Engine::contact_network() const {
  ContactNetwork net;
  const SphereParticles& p = scene_.particles;
  const int n = p.size();
  net.cell = scene_.cell;
  net.positions.resize(n);
  net.volumes.resize(n);
  for (int i = 0; i < n; ++i) {
    net.positions[i] = scene_.cell.wrap(Eigen::Vector3d(p.x[3 * i], p.x[3 * i + 1], p.x[3 * i + 2]));
    net.volumes[i] = 4.0 / 3.0 * M_PI * std::pow(p.radius[i], 3);
  }
  net.rotations = frictional_;
  net.frictional = frictional_;
  net.mean_diameter = mean_diameter_;
  auto add = [&](int i, int j, int, const V3& l, const ContactGeometry& g,
                 const ContactResult& r, const V3&) {
    ContactPoint c;
    c.i = i;
    c.j = j;
    c.branch = E(l);
    c.normal = E(g.n);
    c.ri = E(g.ri);
    c.rj = E(g.rj);
    c.overlap = g.overlap;
    c.force = E(r.force);
    c.kn = law_.kn;
    c.kt = frictional_ ? law_.kt : 0.0;
    c.sliding = r.sliding;
    net.points.push_back(c);
  };
  if (frictional_) visit_contacts<FrictionalLinear>(loop_input(), n, history_.data(), add);
  else visit_contacts<FrictionlessLinear>(loop_input(), n, nullptr, add);
  return net;
}

Scene Engine::scene() const {
  Scene s = scene_;
  s.contacts.clear();
  s.force = f_;
  s.torque = t_;
  // The stored history, not the one re-evaluated at the current velocities, so
  // that a resumed run continues from exactly the same spring state.
  auto add = [&](int i, int j, int k, const V3&, const ContactGeometry& g, const ContactResult& r,
                 const V3&) {
    ContactRecord c;
    c.i = i;
    c.j = j;
    c.feature = g.feature;
    if (frictional_) c.history = E(history_[k]);
    c.force = E(r.force);
    s.contacts.push_back(c);
  };
  if (frictional_) visit_contacts<FrictionalLinear>(loop_input(), n_particles(), history_.data(), add);
  else visit_contacts<FrictionlessLinear>(loop_input(), n_particles(), nullptr, add);
  return s;
}

}  // namespace polyelastic::dem
