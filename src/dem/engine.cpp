#include "polyelastic/dem/engine.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <type_traits>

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
  need(parallel_min_particles >= 0, "parallel_min_particles must be >= 0");
#ifndef _OPENMP
  need(threads == 1, "this build has no OpenMP: threads must be 1");
#endif
}

double critical_time_step(const EngineOptions& opt, double min_mass) {
  const double keff = opt.mu > 0 ? std::max(opt.kn, 3.5 * opt.alpha_t * opt.kn) : opt.kn;
  const double omega2 = 2.0 * 12.0 * keff / min_mass;
  return 2.0 / std::sqrt(omega2);
}

double critical_time_step_polyhedron(const EngineOptions& opt, double mass, double min_inertia,
                                     double bounding_radius) {
  const double kmax = opt.mu > 0 ? std::max(opt.kn, opt.alpha_t * opt.kn) : opt.kn;
  const double inv_m = 1.0 / mass + bounding_radius * bounding_radius / min_inertia;
  const double omega2 = 2.0 * kMaxPointsPerPolyhedron * kmax * inv_m;
  return 2.0 / std::sqrt(omega2);
}

namespace {

struct ShapeData {
  SpheroPolyhedron sp;
  Eigen::Vector3d inertia;  // principal moments per unit density
};

// The particle's inertia is taken as that of the sharp shape of the same
// volume (PreserveVolume keeps the volume exactly); the rounded particle's
// differs by O(r_s / d). It enters the dynamics only, never a static state.
ShapeData load_shape(const std::string& shape, double rounding) {
  const ConvexPolyhedron s = shape_by_name(shape).normalized();
  ShapeData d;
  d.sp = make_sphero_polyhedron(s, rounding, SpheroSizing::PreserveVolume);
  const Eigen::Matrix3d I = s.inertia();
  const double off = std::abs(I(0, 1)) + std::abs(I(0, 2)) + std::abs(I(1, 2));
  if (off > 1e-9 * I.trace())
    throw ConfigError("shape '" + shape + "': inertia not diagonal in the normalized frame");
  d.inertia = I.diagonal();
  return d;
}

}  // namespace

SpheroPolyhedron scene_polyhedron(const std::string& shape, double rounding) {
  return load_shape(shape, rounding).sp;
}

double polyhedron_dt_limit_tau(const std::string& shape, double rounding, const EngineOptions& opt) {
  const ShapeData d = load_shape(shape, rounding);
  const double m = opt.density * d.sp.volume;
  const double tau = std::sqrt(m / opt.kn);  // equal-volume diameter 1: m = rho pi/6
  return critical_time_step_polyhedron(opt, m, opt.density * d.inertia.minCoeff(), d.sp.bounding_radius) / tau;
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
  if (scene_.polyhedral()) {
    if (!(scene_.rounding > 0) || !std::isfinite(scene_.rounding))
      throw ConfigError("polyhedral scene: rounding radius r_s must be positive");
    ShapeData sd = load_shape(scene_.shape, scene_.rounding);
    poly_ = std::make_shared<const SpheroPolyhedron>(std::move(sd.sp));
    inertia_body_ = opt_.density * sd.inertia;
    isotropic_inertia_ = inertia_body_.maxCoeff() - inertia_body_.minCoeff() <= 1e-9 * inertia_body_.maxCoeff();
    const double m = opt_.density * poly_->volume;
    for (int i = 0; i < n; ++i) {
      p.radius[i] = poly_->bounding_radius;
      p.mass[i] = m;
    }
    dsum = n * std::cbrt(6.0 * poly_->volume / M_PI);
    mmin = m;
    if (p.q.empty()) {
      p.q.assign(4 * n, 0.0);
      for (int i = 0; i < n; ++i) p.q[4 * i] = 1.0;
    }
    if (static_cast<int>(p.q.size()) != 4 * n) throw ConfigError("orientation array has the wrong size");
    for (int i = 0; i < n; ++i) {
      Eigen::Quaterniond qi(p.q[4 * i], p.q[4 * i + 1], p.q[4 * i + 2], p.q[4 * i + 3]);
      if (!std::isfinite(qi.norm()) || !(qi.norm() > 0.5))
        throw NumericalError("particle " + std::to_string(i) + " has an invalid orientation quaternion");
      qi.normalize();
      p.q[4 * i] = qi.w(); p.q[4 * i + 1] = qi.x(); p.q[4 * i + 2] = qi.y(); p.q[4 * i + 3] = qi.z();
    }
    if (p.angmom.empty()) {
      // L = R I R^T w from the given angular velocities.
      p.angmom.assign(3 * n, 0.0);
      for (int i = 0; i < n; ++i) {
        const Eigen::Matrix3d R =
            Eigen::Quaterniond(p.q[4 * i], p.q[4 * i + 1], p.q[4 * i + 2], p.q[4 * i + 3]).toRotationMatrix();
        const Eigen::Vector3d w(p.w[3 * i], p.w[3 * i + 1], p.w[3 * i + 2]);
        const Eigen::Vector3d Lw = R * (inertia_body_.asDiagonal() * (R.transpose() * w));
        for (int k = 0; k < 3; ++k) p.angmom[3 * i + k] = Lw[k];
      }
    }
    if (static_cast<int>(p.angmom.size()) != 3 * n) throw ConfigError("angular momentum array has the wrong size");
    for (double x : p.angmom) if (!std::isfinite(x)) throw NumericalError("scene has a non-finite angular momentum");
  } else {
    p.q.clear();
    p.angmom.clear();
    for (int i = 0; i < n; ++i) {
      if (!(p.radius[i] > 0) || !std::isfinite(p.radius[i]))
        throw ConfigError("particle " + std::to_string(i) + " has a non-positive radius");
      p.mass[i] = opt_.density * 4.0 / 3.0 * M_PI * std::pow(p.radius[i], 3);
      dsum += 2 * p.radius[i];
      mmin = std::min(mmin, p.mass[i]);
    }
  }
  for (double q : p.x) if (!std::isfinite(q)) throw NumericalError("scene has a non-finite position");
  for (double q : p.v) if (!std::isfinite(q)) throw NumericalError("scene has a non-finite velocity");
  mean_diameter_ = dsum / n;
  tau_ = std::sqrt(opt_.density * M_PI / 6.0 * std::pow(mean_diameter_, 3) / opt_.kn);
  dt_ = opt_.dt_fraction * tau_;
  const double dtc = poly_ ? critical_time_step_polyhedron(opt_, mmin, inertia_body_.minCoeff(),
                                                             poly_->bounding_radius)
                            : critical_time_step(opt_, mmin);
  dt_critical_ = dtc;
  if (dt_ > dtc) {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  poly_ ? "time step %.4g tau is above the stability limit %.4g tau (2/omega_max over "
                          "40 contact points with lever arms of the polyhedron)"
                        : "time step %.4g tau is above the stability limit %.4g tau (2/omega_max over 12 "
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
    inv_inertia_[i] = poly_ ? 1.0 / inertia_body_.maxCoeff() : 1.0 / (0.4 * p.mass[i] * p.radius[i] * p.radius[i]);
  }
  if (poly_) update_angular_velocities();
  f_.assign(3 * n, 0.0);
  t_.assign(3 * n, 0.0);
  threads_ = (poly_ || n >= opt_.parallel_min_particles) ? opt_.threads : 1;
  if (threads_ > 1) {
    fbuf_.assign(threads_ - 1, std::vector<double>(3 * n, 0.0));
    tbuf_.assign(threads_ - 1, std::vector<double>(3 * n, 0.0));
  }
  set_velocity_gradient(scene_.velocity_gradient);
  NeighborList::shift_table(scene_.cell, shift_);
  rebuild();
  if (failed()) throw ConfigError("cannot build the neighbour list: " + failure_);
  if (frictional_ && poly_) {
    for (const ContactRecord& c : scene_.contacts) {
      if (c.i < 0 || c.j < 0 || c.i >= n || c.j >= n || c.i == c.j)
        throw ConfigError("contact record with invalid particle indices");
      const int k = nlist_.find(std::min(c.i, c.j), std::max(c.i, c.j));
      if (k < 0) continue;
      PointHistory h;
      h.key = c.feature;
      double sgn = 1.0;
      if (c.i > c.j) {
        // Seen from the other particle: swap the roles of A and B in the key.
        FeaturePair fp;
        fp.type_a = static_cast<FeatureType>((c.feature >> 62) & 3);
        fp.type_b = static_cast<FeatureType>((c.feature >> 60) & 3);
        fp.index_a = static_cast<int>((c.feature >> 30) & 0x3fffffff);
        fp.index_b = static_cast<int>(c.feature & 0x3fffffff);
        h.key = fp.swapped().key();
        sgn = -1.0;
      }
      h.xi = V3(sgn * c.history[0], sgn * c.history[1], sgn * c.history[2]);
      h.r = V3(NAN, NAN, NAN);
      pstate_[k].points.push_back(h);
    }
  } else if (frictional_) {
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
  std::vector<PolyPairState> saved_pstate = evaluate_frozen();
  if (poly_ && frictional_) {
    // Keep the stored springs, but with the contact positions of this state.
    for (std::size_t k = 0; k < pstate_.size(); ++k) {
      auto& now = pstate_[k].points;
      for (auto& h : saved_pstate[k].points)
        for (const auto& c : now)
          if (c.key == h.key) h.r = c.r;
      now = saved_pstate[k].points;
    }
  }
  if (poly_ && acc_.cores_intersect > 0)
    throw NumericalError("initial state: the cores of particles " + std::to_string(acc_.bad_i) + " and " +
                         std::to_string(acc_.bad_j) + " intersect (overlap above 2 r_s)");
  if (!std::isfinite(acc_.sum_fn)) throw NumericalError("initial contact forces are not finite");
  if (scene_.force.size() == f_.size() && scene_.torque.size() == t_.size()) {
    for (double q : scene_.force) if (!std::isfinite(q)) throw NumericalError("scene has a non-finite force");
    f_ = scene_.force;
    if (frictional_ || poly_) t_ = scene_.torque;
  }
  scene_.force.clear();
  scene_.torque.clear();
}

std::vector<PolyPairState> Engine::evaluate_frozen() {
  // dt = 0 in the law: forces and diagnostics of this state with the tangential
  // springs as they are (the history already holds the last step's increment).
  const std::vector<V3> saved_history = history_;
  std::vector<PolyPairState> saved_pstate;
  if (poly_ && frictional_) saved_pstate = pstate_;
  law_.dt = 0;
  compute_forces(true);
  law_.dt = dt_;
  history_ = saved_history;
  return saved_pstate;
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
  std::vector<PolyPairState> old_p;
  const bool carry = (frictional_ || poly_) && nlist_.n_pairs() > 0;
  if (carry) {
    old_start.assign(nlist_.start(), nlist_.start() + n + 1);
    old_j.assign(nlist_.neighbor(), nlist_.neighbor() + nlist_.n_pairs());
    if (poly_) old_p.swap(pstate_);
    else old_h.swap(history_);
  }
  wrap_positions(scene_.cell, p.x.data(), n);
  if (!nlist_.build(scene_.cell, p.x.data(), p.radius.data(), n, opt_.skin, threads_)) {
    failure_ = nlist_.error();
    return;
  }
  // Per-pair state (sphere tangential history, or polyhedron separation cache
  // and point histories) follows its pair into the new list. Both lists are
  // sorted by j within each row: merge row by row. The key (i, j) is unique
  // because cut-offs are below half the cell width.
  const auto carry_over = [&](auto& state, auto& old) {
    using T = typename std::decay_t<decltype(state)>::value_type;
    state.assign(nlist_.n_pairs(), T{});
    if (old.empty()) return;
    const int* ns = nlist_.start();
    const int* nj = nlist_.neighbor();
    for (int i = 0; i < n; ++i) {
      int a = old_start[i], b = ns[i];
      while (a < old_start[i + 1] && b < ns[i + 1]) {
        if (old_j[a] < nj[b]) ++a;
        else if (old_j[a] > nj[b]) ++b;
        else state[b++] = std::move(old[a++]);
      }
    }
  };
  if (poly_) carry_over(pstate_, old_p);
  else if (frictional_) carry_over(history_, old_h);
  // Thread ranges with equal numbers of pairs.
  const int T = threads_;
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
  in.contact_normal = scene_.contact_normal;
  in.merge_length = scene_.merge_length;
  return in;
}

// The one place that spreads a pair loop over threads: loop(begin, end, f, t,
// acc) runs over the particle ranges chunk_ (balanced by pair count), thread 0
// into f_/t_ and the others into their own buffers, which are then summed in a
// fixed order (so the result does not depend on scheduling). torques: whether
// the loop writes t (spheres without friction do not). Without diagnostics only
// the per-step checks (largest overlap, intersecting cores) are taken over;
// the stress and counts stay those of the last diagnostic evaluation.
template <bool kDiag, class Loop>
void Engine::run_pair_loop(bool torques, Loop&& loop) {
  const int n = n_particles();
  const int T = threads_;
  std::fill(f_.begin(), f_.end(), 0.0);
  if (torques) std::fill(t_.begin(), t_.end(), 0.0);
  PairAccum sum;
  if (T == 1) {
    loop(0, n, f_.data(), t_.data(), sum);
  } else {
#ifdef _OPENMP
    std::vector<PairAccum> accs(T);
#pragma omp parallel num_threads(T)
    {
      const int id = omp_get_thread_num();
      double* f = id == 0 ? f_.data() : fbuf_[id - 1].data();
      double* t = id == 0 ? t_.data() : tbuf_[id - 1].data();
      if (id > 0) {
        std::fill(fbuf_[id - 1].begin(), fbuf_[id - 1].end(), 0.0);
        if (torques) std::fill(tbuf_[id - 1].begin(), tbuf_[id - 1].end(), 0.0);
      }
      loop(chunk_[id], chunk_[id + 1], f, t, accs[id]);
#pragma omp barrier
#pragma omp for schedule(static)
      for (int k = 0; k < 3 * n; ++k) {
        for (int b = 0; b < T - 1; ++b) f_[k] += fbuf_[b][k];
        if (torques)
          for (int b = 0; b < T - 1; ++b) t_[k] += tbuf_[b][k];
      }
    }
    for (const auto& a : accs) sum.add(a);
#endif
  }
  if constexpr (kDiag) {
    acc_ = sum;
  } else {
    acc_.max_overlap = sum.max_overlap;
    acc_.max_rel_overlap = sum.max_rel_overlap;
    acc_.cores_intersect = sum.cores_intersect;
    acc_.bad_i = sum.bad_i;
    acc_.bad_j = sum.bad_j;
  }
}

template <class Law, bool kDiag>
void Engine::compute_forces_with() {
  const PairLoopInput in = loop_input();
  typename Law::History* hist = nullptr;
  if constexpr (Law::kHistory) hist = history_.data();
  run_pair_loop<kDiag>(Law::kHistory, [&](int b, int e, double* f, double* t, PairAccum& acc) {
    sphere_pair_loop<Law, kDiag>(in, b, e, hist, f, t, acc);
  });
}

template <class Law, bool kDiag>
void Engine::compute_poly_forces_with() {
  const PairLoopInput in = loop_input();
  const double* q = scene_.particles.q.data();
  run_pair_loop<kDiag>(true, [&](int b, int e, double* f, double* t, PairAccum& acc) {
    polyhedron_pair_loop<Law, kDiag>(in, q, *poly_, b, e, pstate_.data(), f, t, acc);
  });
}

void Engine::compute_forces(bool diagnostics) {
  if (poly_) {
    if (frictional_) {
      if (diagnostics) compute_poly_forces_with<FrictionalLinear, true>();
      else compute_poly_forces_with<FrictionalLinear, false>();
    } else {
      if (diagnostics) compute_poly_forces_with<FrictionlessLinear, true>();
      else compute_poly_forces_with<FrictionlessLinear, false>();
    }
    return;
  }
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
  if (poly_) {
    double* L = p.angmom.data();
    const double* t = t_.data();
    for (int k = 0; k < 3 * n; ++k) L[k] = c * L[k] + h * t[k];
    update_angular_velocities();
  } else if (frictional_) {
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

void Engine::update_angular_velocities() {
  SphereParticles& p = scene_.particles;
  const int n = p.size();
  const double* L = p.angmom.data();
  double* w = p.w.data();
  if (isotropic_inertia_) {
    const double a = 1.0 / inertia_body_[0];
    for (int k = 0; k < 3 * n; ++k) w[k] = a * L[k];
    return;
  }
  for (int i = 0; i < n; ++i) {
    const Eigen::Quaterniond qi(p.q[4 * i], p.q[4 * i + 1], p.q[4 * i + 2], p.q[4 * i + 3]);
    const Eigen::Vector3d Lw(L[3 * i], L[3 * i + 1], L[3 * i + 2]);
    const Eigen::Vector3d pib = qi.conjugate() * Lw;
    const Eigen::Vector3d wb = pib.cwiseQuotient(inertia_body_);
    const Eigen::Vector3d ww = qi * wb;
    for (int k = 0; k < 3; ++k) w[3 * i + k] = ww[k];
  }
}

// Free rotation over a step h (between the two torque kicks, which change the
// world-frame angular momentum L only). Symmetric splitting of the rigid-rotor
// Hamiltonian T = sum_k pi_k^2 / (2 I_k) (pi = R^T L, body frame) into its
// three principal-axis terms, each solved exactly (rotation about body axis k
// by h pi_k / I_k, with pi rotating the other way), composed as
// R1(h/2) R2(h/2) R3(h) R2(h/2) R1(h/2): the NO_SQUISH / Dullweber-Leimkuhler-
// McLachlan scheme. It is symplectic and time-reversible, keeps |q| = 1 and
// L exactly, and conserves the rotational energy up to a bounded O(h^2) error
// for asymmetric bodies. For an isotropic inertia (every regular solid) the
// terms commute and the rotation is one exact rotation by h L / I.
void Engine::rotate(double h) {
  SphereParticles& p = scene_.particles;
  const int n = p.size();
  const double* L = p.angmom.data();
  for (int i = 0; i < n; ++i) {
    Eigen::Quaterniond qi(p.q[4 * i], p.q[4 * i + 1], p.q[4 * i + 2], p.q[4 * i + 3]);
    const Eigen::Vector3d Lw(L[3 * i], L[3 * i + 1], L[3 * i + 2]);
    if (isotropic_inertia_) {
      const Eigen::Vector3d wb = qi.conjugate() * Lw / inertia_body_[0];
      const double ang = h * wb.norm();
      if (ang > 0) qi = qi * Eigen::Quaterniond(Eigen::AngleAxisd(ang, wb / wb.norm()));
    } else {
      Eigen::Vector3d pib = qi.conjugate() * Lw;
      static const int axis[5] = {0, 1, 2, 1, 0};
      static const double frac[5] = {0.5, 0.5, 1.0, 0.5, 0.5};
      for (int s = 0; s < 5; ++s) {
        const int k = axis[s];
        const double ang = frac[s] * h * pib[k] / inertia_body_[k];
        const Eigen::AngleAxisd rot(ang, Eigen::Vector3d::Unit(k));
        qi = qi * Eigen::Quaterniond(rot);
        pib = rot.inverse() * pib;
      }
    }
    qi.normalize();
    p.q[4 * i] = qi.w(); p.q[4 * i + 1] = qi.x(); p.q[4 * i + 2] = qi.y(); p.q[4 * i + 3] = qi.z();
  }
  update_angular_velocities();
}

void Engine::drift() {
  SphereParticles& p = scene_.particles;
  const int n = p.size();
  double* x = p.x.data();
  const double* v = p.v.data();
  if (poly_) rotate(dt_);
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
  double h = 0.5 * dt_;
  double c = opt_.drag > 0 ? std::exp(-opt_.drag / tau_ * h) : 1.0;
  const bool hooked = static_cast<bool>(hook_);
  for (std::int64_t s = 0; s < nsteps; ++s) {
    if (s == 0 || hooked) kick(h, c);
    drift();
    if (nlist_.needs_rebuild(scene_.cell, p.x.data())) {
      rebuild();
      if (failed()) { kick(h, c); return; }
    }
    // Stress and counts only on the last step, where they are read; the
    // overlap bound every step, the finiteness of the forces once per call.
    const bool last = s + 1 == nsteps;
    compute_forces(last);
    if (!last && !hooked) kick((1 + c) * h, c * c);
    else kick(h, c);
    scene_.time += dt_;
    ++scene_.steps;
    if (acc_.cores_intersect > 0) {
      char buf[320];
      std::snprintf(buf, sizeof buf,
                    "cores intersect at step %lld: %d polyhedron pair(s), e.g. particles %d and %d, "
                    "overlap above 2 r_s = %.4g d (time step too large or rounding r_s too small "
                    "for this loading)",
                    static_cast<long long>(scene_.steps), acc_.cores_intersect, acc_.bad_i, acc_.bad_j,
                    2 * scene_.rounding);
      failure_ = buf;
      return;
    }
    if (max_relative_overlap() >= opt_.max_overlap || (last && !std::isfinite(acc_.sum_fn))) {
      failure_ = blow_up_message();
      return;
    }
    if (hooked) {
      hook_(*this);
      h = 0.5 * dt_;  // the hook may have changed the step
      c = opt_.drag > 0 ? std::exp(-opt_.drag / tau_ * h) : 1.0;
    }
  }
}

void Engine::deform_affinely(const Eigen::Matrix3d& F) {
  if (!F.allFinite() || !(F.determinant() > 0)) throw ConfigError("affine map must be finite with det F > 0");
  SphereParticles& p = scene_.particles;
  const int n = p.size();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d x(p.x[3 * i], p.x[3 * i + 1], p.x[3 * i + 2]);
    const Eigen::Vector3d y = F * x;
    for (int k = 0; k < 3; ++k) p.x[3 * i + k] = y[k];
  }
  scene_.cell = PeriodicCell(F * scene_.cell.h());
  NeighborList::shift_table(scene_.cell, shift_);
  if (nlist_.needs_rebuild(scene_.cell, p.x.data())) {
    rebuild();
    if (failed()) return;
  }
  std::vector<PolyPairState> saved_pstate = evaluate_frozen();
  if (poly_ && frictional_) pstate_ = std::move(saved_pstate);
}

Engine::DofSums Engine::dof_sums() const {
  const SphereParticles& p = scene_.particles;
  const int n3 = 3 * p.size();
  DofSums d;
  const double* v = p.v.data();
  const double* f = f_.data();
  for (int k = 0; k < n3; ++k) {
    d.power += f[k] * v[k];
    d.vv += v[k] * v[k];
    d.ff += f[k] * f[k];
  }
  if (poly_ || frictional_) {
    const double* w = p.w.data();
    const double* r = poly_ ? p.angmom.data() : p.w.data();
    const double* t = t_.data();
    for (int k = 0; k < n3; ++k) {
      d.power += t[k] * w[k];
      d.rr += r[k] * r[k];
      d.tt += t[k] * t[k];
    }
  }
  return d;
}

void Engine::mix_velocities(double cv, double cf, double cr, double ct) {
  SphereParticles& p = scene_.particles;
  const int n3 = 3 * p.size();
  double* v = p.v.data();
  const double* f = f_.data();
  for (int k = 0; k < n3; ++k) v[k] = cv * v[k] + cf * f[k];
  if (poly_ || frictional_) {
    double* r = poly_ ? p.angmom.data() : p.w.data();
    const double* t = t_.data();
    for (int k = 0; k < n3; ++k) r[k] = cr * r[k] + ct * t[k];
    if (poly_) update_angular_velocities();
  }
}

void Engine::set_drag(double per_tau) {
  if (!(per_tau >= 0) || !std::isfinite(per_tau)) throw ConfigError("drag must be >= 0");
  opt_.drag = per_tau;
}

void Engine::set_time_step(double dt) {
  if (!(dt > 0) || !std::isfinite(dt) || dt > dt_critical_ * (1 + 1e-12))
    throw ConfigError("time step " + std::to_string(dt / tau_) + " tau is outside (0, " +
                      std::to_string(dt_critical_ / tau_) + "] tau, the stability limit");
  dt_ = std::min(dt, dt_critical_);
  law_.dt = dt_;
}

double Engine::max_relative_overlap() const {
  // Polyhedra share one size d (their cores-intersect check at 2 r_s is the
  // sharper bound for r_s < max_overlap / 2).
  return poly_ ? acc_.max_overlap / mean_diameter_ : acc_.max_rel_overlap;
}

std::string Engine::blow_up_message() const {
  // Failure path only: find the pair with the largest relative overlap.
  const ContactNetwork net = contact_network();
  const SphereParticles& p = scene_.particles;
  int bi = -1, bj = -1;
  double worst = -1;
  for (const ContactPoint& c : net.points) {
    const double ri = p.radius[c.i], rj = p.radius[c.j];
    const double ref = poly_ ? mean_diameter_ : 4 * ri * rj / (ri + rj);
    if (c.overlap / ref > worst) worst = c.overlap / ref, bi = c.i, bj = c.j;
  }
  char buf[400];
  if (poly_ || bi < 0) {
    std::snprintf(buf, sizeof buf,
                  "blow-up at step %lld: largest overlap %.4g d (bound %.4g d)%s, sum of normal forces %.4g",
                  static_cast<long long>(scene_.steps), acc_.max_overlap / mean_diameter_, opt_.max_overlap,
                  std::isfinite(acc_.sum_fn) ? "" : ", forces not finite", acc_.sum_fn);
  } else {
    const double di = 2 * p.radius[bi] / mean_diameter_, dj = 2 * p.radius[bj] / mean_diameter_;
    std::snprintf(buf, sizeof buf,
                  "blow-up at step %lld: overlap %.4g of the reduced diameter 2 d_i d_j / (d_i + d_j) "
                  "(bound %.4g) between particles %d and %d (diameters %.4g d and %.4g d; largest "
                  "overlap %.4g d)%s, sum of normal forces %.4g",
                  static_cast<long long>(scene_.steps), acc_.max_rel_overlap, opt_.max_overlap, bi, bj, di, dj,
                  acc_.max_overlap / mean_diameter_, std::isfinite(acc_.sum_fn) ? "" : ", forces not finite",
                  acc_.sum_fn);
  }
  return buf;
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
  if (poly_) return n_particles() * poly_->volume / scene_.cell.volume();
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
    if (poly_) e += 0.5 * dot(V3::load(&p.angmom[3 * i]), V3::load(&p.w[3 * i]));  // L.w / 2
    else if (frictional_) e += 0.5 / inv_inertia_[i] * norm2(V3::load(&p.w[3 * i]));
  }
  return e;
}

Eigen::Vector3d Engine::angular_momentum() const {
  const SphereParticles& p = scene_.particles;
  Eigen::Vector3d J = Eigen::Vector3d::Zero();
  for (int i = 0; i < p.size(); ++i) {
    const Eigen::Vector3d x(p.x[3 * i], p.x[3 * i + 1], p.x[3 * i + 2]);
    const Eigen::Vector3d v(p.v[3 * i], p.v[3 * i + 1], p.v[3 * i + 2]);
    J += p.mass[i] * x.cross(v);
    if (poly_) J += Eigen::Vector3d(p.angmom[3 * i], p.angmom[3 * i + 1], p.angmom[3 * i + 2]);
    else if (frictional_) J += Eigen::Vector3d(p.w[3 * i], p.w[3 * i + 1], p.w[3 * i + 2]) / inv_inertia_[i];
  }
  return J;
}

double Engine::unbalanced_force_ratio() const {
  const int n = n_particles();
  if (acc_.n_contacts == 0 || !(acc_.sum_fn > 0)) return 1.0;
  double s = 0;
  for (int i = 0; i < n; ++i) s += norm(V3::load(&f_[3 * i]));
  return (s / n) / (acc_.sum_fn / acc_.n_contacts);
}

double Engine::unbalanced_torque_ratio() const {
  const int n = n_particles();
  if (acc_.n_contacts == 0 || !(acc_.sum_fn > 0)) return 1.0;
  if (t_.empty()) return 0.0;
  double s = 0;
  for (int i = 0; i < n; ++i) s += norm(V3::load(&t_[3 * i]));
  return (s / n) / (0.5 * mean_diameter_ * acc_.sum_fn / acc_.n_contacts);
}

double Engine::unbalanced_ratio() const {
  const double f = unbalanced_force_ratio();
  // Spheres keep the force ratio alone: frictionless ones have no contact
  // torques, and the frictional runs and their tests were set on this ratio.
  return poly_ ? std::max(f, unbalanced_torque_ratio()) : f;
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

// The same for polyhedral scenes: every contact point of every list pair,
// with the history handed over as in the pair loop (xi_stored: the spring
// before the law's dt = 0 evaluation, what a resumed run continues from).
template <class Law, class Visit>
void visit_poly_contacts(const PairLoopInput& in0, const double* q, const SpheroPolyhedron& shape, int n,
                         const std::vector<PolyPairState>& state, Visit&& visit) {
  PairLoopInput in = in0;
  in.law.dt = 0;
  std::vector<ContactGeometry> pts;
  std::vector<V3> xis;
  std::vector<char> claimed;
  for (int i = 0; i < n; ++i) {
    const V3 xi = V3::load(in.x + 3 * i);
    Pose pi;
    pi.orientation = Eigen::Quaterniond(q[4 * i], q[4 * i + 1], q[4 * i + 2], q[4 * i + 3]);
    for (int k = in.start[i]; k < in.start[i + 1]; ++k) {
      const int j = in.neighbor[k];
      const V3 l = V3::load(in.x + 3 * j) - xi + in.shift[in.image[k]];
      Pose pj;
      pj.position = E(l);
      pj.orientation = Eigen::Quaterniond(q[4 * j], q[4 * j + 1], q[4 * j + 2], q[4 * j + 3]);
      pts.clear();
      detect(shape, pi, shape, pj, pts, nullptr, in.contact_normal, in.merge_length);
      const int m = static_cast<int>(pts.size());
      if (m == 0) continue;
      xis.assign(m, V3{});
      if constexpr (Law::kHistory) {
        claimed.resize(state[k].points.size() + 1);
        match_histories(state[k].points, pts.data(), m, xis.data(), claimed.data());
      }
      const V3 vaff = V3::load(in.v + 3 * j) - V3::load(in.v + 3 * i) + matvec(in.L, l);
      const V3 wi = V3::load(in.w + 3 * i), wj = V3::load(in.w + 3 * j);
      const double mi = in.mass[i], mj = in.mass[j];
      for (int c = 0; c < m; ++c) {
        const ContactGeometry& g = pts[c];
        const V3 vrel = vaff + cross(wj, g.rj) - cross(wi, g.ri);
        typename Law::History h{};
        if constexpr (Law::kHistory) h = xis[c];
        ContactResult r = Law::force({g.n, g.overlap, vrel, std::sqrt(mi * mj / (mi + mj))}, in.law, h);
        weigh(r, g.weight);
        V3 xi_out{};
        if constexpr (Law::kHistory) xi_out = h;
        visit(i, j, k, l, g, r, xi_out, xis[c]);
      }
    }
  }
}

}  // namespace

double Engine::elastic_energy() const {
  double e = 0;
  const double kt = law_.kt;
  if (poly_) {
    auto addp = [&](int, int, int, const V3&, const ContactGeometry& g, const ContactResult&, const V3& xi,
                    const V3&) { e += g.weight * (0.5 * law_.kn * g.overlap * g.overlap + 0.5 * kt * norm2(xi)); };
    if (frictional_)
      visit_poly_contacts<FrictionalLinear>(loop_input(), scene_.particles.q.data(), *poly_, n_particles(), pstate_, addp);
    else
      visit_poly_contacts<FrictionlessLinear>(loop_input(), scene_.particles.q.data(), *poly_, n_particles(), pstate_, addp);
    return e;
  }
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
    net.volumes[i] = poly_ ? poly_->volume : 4.0 / 3.0 * M_PI * std::pow(p.radius[i], 3);
  }
  net.rotations = frictional_ || poly_;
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
    // A merged point's share of the spring (apply_point_merge) is its stiffness.
    c.kn = g.weight * law_.kn;
    c.kt = frictional_ ? g.weight * law_.kt : 0.0;
    c.sliding = r.sliding;
    net.points.push_back(c);
  };
  if (poly_) {
    auto addp = [&](int i, int j, int k, const V3& l, const ContactGeometry& g, const ContactResult& r,
                    const V3& xi, const V3&) { add(i, j, k, l, g, r, xi); };
    if (frictional_)
      visit_poly_contacts<FrictionalLinear>(loop_input(), p.q.data(), *poly_, n, pstate_, addp);
    else
      visit_poly_contacts<FrictionlessLinear>(loop_input(), p.q.data(), *poly_, n, pstate_, addp);
    return net;
  }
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
  if (poly_) {
    auto addp = [&](int i, int j, int, const V3&, const ContactGeometry& g, const ContactResult& r, const V3&,
                    const V3& stored) {
      ContactRecord c;
      c.i = i;
      c.j = j;
      c.feature = g.feature;
      if (frictional_) c.history = E(stored);
      c.force = E(r.force);
      s.contacts.push_back(c);
    };
    if (frictional_)
      visit_poly_contacts<FrictionalLinear>(loop_input(), s.particles.q.data(), *poly_, n_particles(), pstate_, addp);
    else
      visit_poly_contacts<FrictionlessLinear>(loop_input(), s.particles.q.data(), *poly_, n_particles(), pstate_, addp);
    return s;
  }
  if (frictional_) visit_contacts<FrictionalLinear>(loop_input(), n_particles(), history_.data(), add);
  else visit_contacts<FrictionlessLinear>(loop_input(), n_particles(), nullptr, add);
  return s;
}

}  // namespace polyelastic::dem
