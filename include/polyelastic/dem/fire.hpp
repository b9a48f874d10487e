#pragma once
// FIRE, the fast inertial relaxation engine (Bitzek, Koskinen, Gaehler, Moseler
// and Gumbsch, PRL 97, 170201 (2006); the FIRE 2.0 refinements of Guenole et
// al., Comput. Mater. Sci. 175, 109584 (2020)), as a velocity-mixing hook on
// the DEM engine: the engine's velocity-Verlet step and pair loop do all the
// dynamics, and after every step the relaxer
//   - computes the power P = sum F.v + T.omega over all degrees of freedom
//     (translations, and rotations for frictional spheres and polyhedra),
//   - if P > 0: mixes v <- (1 - a) v + a |v| F/|F| (and the rotational
//     variable the same way with its own norms, so that forces and torques of
//     different units are not added), and after n_min consecutive P > 0
//     steps raises the step dt <- min(f_inc dt, dt_max) and lowers
//     a <- f_alpha a;
//   - if P <= 0 (the system moves uphill): zeroes all velocities, resets
//     a <- alpha_start, lowers dt <- max(f_dec dt, dt_min).
// The DEM step is already set by the contact stiffness, so dt can only grow up
// to the stability bound: dt_max = min(max_dt_factor dt_0, Engine::critical_dt())
// with dt_0 the engine's step when the relaxer is attached, and
// dt_min = min_dt_factor dt_0. FIRE 2.0's half-step position correction on
// P <= 0 is not done: the engine's positions, tangential springs and
// neighbour list move together in its step, and an outside retraction would
// desynchronise them.
//
// A relaxer does not control the cell: protocols combine it with the stress
// servo (protocol.hpp). It changes no physics of a static state: with all
// velocities zero the mixing is the identity and P = 0 zeroes nothing new.
#include <cstdint>

#include "polyelastic/dem/engine.hpp"

namespace polyelastic::dem {

struct FireOptions {
  int n_min = 5;             ///< P > 0 steps before dt grows and a shrinks (N_delay)
  double f_inc = 1.1;        ///< dt growth factor, > 1
  double f_dec = 0.5;        ///< dt reduction factor on P <= 0, in (0, 1)
  double alpha_start = 0.1;  ///< initial mixing a, in (0, 1)
  double f_alpha = 0.99;     ///< a shrink factor, in (0, 1]
  /// dt_max / dt_0 (>= 1), capped by Engine::critical_dt(); the default lets dt
  /// grow to the critical step (measured: bench/RESULTS.md, "FIRE").
  double max_dt_factor = 10.0;
  double min_dt_factor = 1.0;  ///< dt_min / dt_0, in (0, 1]
  void validate() const;     ///< throws ConfigError naming the option
};

struct FireStats {
  std::int64_t steps = 0;     ///< steps seen by the hook
  std::int64_t restarts = 0;  ///< P <= 0 events (velocities zeroed)
  double dt = 0;              ///< current step, code units
  double alpha = 0;
};

/// Attaches itself to an engine as its step hook for its lifetime (the
/// destructor detaches it and restores the engine's step dt_0). Not copyable:
/// the hook holds a pointer to it.
class FireRelaxer {
 public:
  FireRelaxer(Engine& engine, const FireOptions& opt);
  ~FireRelaxer();
  FireRelaxer(const FireRelaxer&) = delete;
  FireRelaxer& operator=(const FireRelaxer&) = delete;

  /// Back to the start state (a = alpha_start, dt = dt_0, counter 0), e.g.
  /// after the caller changed the cell abruptly.
  void reset();
  const FireStats& stats() const { return stats_; }
  /// What the next steps depend on: the step, the mixing and the count of
  /// P > 0 steps. A protocol that checkpoints (run_isotropic) saves it and
  /// restores it on a relaxer attached to the engine rebuilt from the
  /// checkpoint, so that the relaxation goes on as if never stopped.
  struct State {
    double dt = 0, alpha = 0;
    int n_pos = 0;
  };
  State state() const { return {stats_.dt, stats_.alpha, n_pos_}; }
  void restore(const State& s);
  double dt_max() const { return dt_max_; }

 private:
  void after_step(Engine& e);

  Engine& engine_;
  FireOptions opt_;
  double dt0_ = 0, dt_max_ = 0, dt_min_ = 0;
  int n_pos_ = 0;
  FireStats stats_;
};

}  // namespace polyelastic::dem
