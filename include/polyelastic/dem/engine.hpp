#pragma once
// The DEM engine for sphere scenes, and for scenes of one sphero-polyhedral
// shape (Scene::shape, Scene::rounding), in a tri-periodic cell (DESIGN.md, "The
// DEM engine"): velocity-Verlet integration with rotations, the contact law of
// paper Eqs. 1-2, an O(N) Verlet neighbour list, homogeneous cell deformation
// by a velocity gradient L, and the Love-Weber plus kinetic stress.
//
// Units (code units): d = 1 (mean diameter), k_n = 1 by default, rho = 1. The
// reported time unit of DESIGN.md is tau = sqrt(m / k_n) with m = rho pi d^3 / 6
// the mass of a sphere of diameter d; time_unit() returns tau in code units.
//
// Kinematics under deformation: velocities are peculiar (relative to the
// affine flow L x). A step moves x <- (I + L dt)(x + v dt) and h <- (I + L dt) h,
// so fractional coordinates follow only the peculiar motion, and the relative
// velocity at a contact includes the affine part L l. The SLLOD correction
// -L v of the peculiar acceleration is neglected: it is O(L) relative to the
// velocities themselves, and quasi-static runs keep |L| tau below 1e-3.
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "polyelastic/dem/contact_law.hpp"
#include "polyelastic/dem/neighbor_list.hpp"
#include "polyelastic/dem/pair_loop.hpp"
#include "polyelastic/dem/particles.hpp"
#include "polyelastic/micro/contact_network.hpp"

namespace polyelastic::dem {

struct EngineOptions {
  double kn = 1.0;                 ///< normal stiffness k_n (E* = k_n / d)
  double alpha_t = 0.8;            ///< k_t / k_n, in [0, 1]
  double mu = 0.0;                 ///< Coulomb friction mu_s >= 0 (0: no history, no rotations)
  double restitution = 0.5;        ///< normal restitution e in (0, 1] -> damping ratio (Eq. 1's gamma)
  double tangential_damping = 0.0; ///< gamma_t / gamma_n (Eq. 2 has none; LAMMPS' default is 0.5)
  double density = 1.0;            ///< rho
  double dt_fraction = 0.1;        ///< time step in units of tau = sqrt(m(d=1) / k_n)
  double skin = 0.1;               ///< Verlet skin, in d
  double drag = 0.0;               ///< global viscous drag rate on peculiar velocities, per tau
  /// Blow-up bound on any overlap, relative to the reduced diameter
  /// 2 d_i d_j / (d_i + d_j) of the pair (spheres: a static overlap grows with
  /// the pair's size, so an absolute bound in mean diameters trips on the
  /// largest spheres of a soft, wide polydisperse packing; the reduced
  /// diameter, 4 R*, sets the contact's strain delta / R*, and is d for equal
  /// spheres of diameter d) or to the equal-volume diameter d (polyhedra,
  /// all of one size; their cores-intersect check, overlap >= 2 r_s, is the
  /// sharper bound when r_s < max_overlap / 2). A guard against numerical
  /// blow-up, which grows past any bound within a few steps, so it sits a
  /// factor 2 above the largest static overlap of the loads the protocols
  /// admit (p/E* <= 1e-2): 0.025 d for equal spheres, 0.041 of the reduced
  /// diameter in a packing of w = 0.8, mu = 1, and 0.054 in its triaxial run
  /// to eps_q = 0.02 (docs/stability-dem.md).
  double max_overlap = 0.1;
  /// OpenMP threads for the pair loop (one parallel region per step, per-thread
  /// force buffers). On a shared, oversubscribed machine run with
  /// OMP_WAIT_POLICY=passive: spinning threads at the two barriers per step
  /// then cost far more than they save (measured: bench/RESULTS.md).
  int threads = 1;
  /// Sphere scenes with fewer particles run the pair loop and the neighbour
  /// build on one thread whatever `threads` says: below a few thousand spheres
  /// a step is too short to pay for the thread barriers (2 threads: 0.77x at
  /// N = 1000, 1.30x at N = 8000; bench/RESULTS.md). Polyhedral scenes (far
  /// more work per pair) always use `threads`. 0 = no serial fallback.
  int parallel_min_particles = 4000;

  /// Throws ConfigError naming the option that is out of range.
  void validate() const;
};

/// Largest stable time step, code units: 2 / omega_max with the Gershgorin
/// bound omega_max^2 = 2 Z_max k_eff / m_min over Z_max = 12 contacts (the
/// kissing number), k_eff = max(k_n, 7/2 k_t) with friction (tangential
/// contact stiffness acting on translation and rotation of solid spheres,
/// effective inverse mass 7/(2m) per sphere instead of 1/m), k_n without.
/// Sufficient for stability of the undamped contact network of any packing.
double critical_time_step(const EngineOptions& opt, double min_mass);

/// Most contact points assumed on one polyhedron by the critical time step
/// (12 neighbours, several of them face-face contacts of 4-10 points; measured
/// in the N = 200 packings of dodecahedra and icosahedra near p/E* = 1e-4:
/// 2 x points / N = 11.7-12.8 on average, bench/RESULTS.md).
constexpr int kMaxPointsPerPolyhedron = 40;

/// Largest stable time step of a polyhedral scene, code units: 2 / omega_max
/// with the Gershgorin bound omega_max^2 = 2 P k_max (1/m + R_b^2 / I_min)
/// over P = kMaxPointsPerPolyhedron points, k_max = max(k_n, k_t) the largest
/// eigenvalue of a point's stiffness, and 1/m + R_b^2/I_min the largest
/// inverse mass of a contact point (translation plus rotation with the lever
/// arm bounded by the bounding radius R_b, smallest principal moment I_min).
double critical_time_step_polyhedron(const EngineOptions& opt, double mass, double min_inertia,
                                     double bounding_radius);

/// The sphero-polyhedron of a scene's shape: shape_by_name(name).normalized()
/// (equal-volume diameter 1, principal axes), rounding r_s in units of d,
/// PreserveVolume core. Throws InputError / ConfigError.
SpheroPolyhedron scene_polyhedron(const std::string& shape, double rounding);

/// Time-step bound of critical_time_step_polyhedron() in units of tau for a
/// shape, so that a protocol can pick its step before building the engine.
double polyhedron_dt_limit_tau(const std::string& shape, double rounding, const EngineOptions& opt);

class Engine {
 public:
  /// Takes the scene (contact records, if any, seed the tangential history)
  /// and computes the initial forces. Throws ConfigError on invalid options, a
  /// time step above critical_time_step(), or a cell too small for the
  /// cut-off; NumericalError on a non-finite scene.
  Engine(Scene scene, const EngineOptions& opt);

  /// Advances nsteps steps, or fewer if the run fails (then failed() is true
  /// and the state is the one of the failing step, to be discarded). The
  /// overlap bound is checked every step (a non-finite position fails the next
  /// neighbour rebuild); the stress and contact diagnostics, and finiteness of
  /// the forces, are evaluated on the last step of the call.
  void run(std::int64_t nsteps);

  bool failed() const { return !failure_.empty(); }
  const std::string& failure() const { return failure_; }

  /// The scene with its contact records (key, history, force) filled in.
  Scene scene() const;
  const PeriodicCell& cell() const { return scene_.cell; }
  const SphereParticles& particles() const { return scene_.particles; }
  int n_particles() const { return scene_.particles.size(); }
  double time() const { return scene_.time; }
  std::int64_t steps() const { return scene_.steps; }
  const EngineOptions& options() const { return opt_; }

  /// Hook for velocity-mixing relaxers (FIRE, fire.hpp): called after every
  /// complete step, when velocities and forces belong to the same time; it may
  /// call mix_velocities() and set_time_step(). With a hook the closing and
  /// opening half kicks of two steps are not fused (same arithmetic up to
  /// rounding). An empty function removes the hook.
  using StepHook = std::function<void(Engine&)>;
  void set_step_hook(StepHook hook) { hook_ = std::move(hook); }

  /// Sums over all degrees of freedom at the end of the last step, for the
  /// power criterion of FIRE: P = sum F.v + T.omega (contact forces and
  /// torques; drag excluded), and the squared norms of the translational
  /// velocities and forces and of the rotational variable r and the torques.
  /// r is omega for spheres with friction and the angular momentum for
  /// polyhedra (the variable the integrator carries); frictionless spheres
  /// have no rotational dof (rr = tt = 0).
  struct DofSums {
    double power = 0;
    double vv = 0, ff = 0;  ///< sum |v_i|^2, sum |F_i|^2
    double rr = 0, tt = 0;  ///< sum |r_i|^2, sum |T_i|^2
  };
  DofSums dof_sums() const;
  /// v <- cv v + cf F and r <- cr r + ct T over all particles (r as in
  /// DofSums; omega follows the angular momentum of polyhedra). FIRE's mixing
  /// and its velocity reset are the cases (1 - a, a |v|/|F|) and (0, 0).
  void mix_velocities(double cv, double cf, double cr, double ct);

  /// Time step, code units: at most critical_dt() (the Gershgorin bound the
  /// constructor checks the initial step against). Throws ConfigError above
  /// it or for a non-positive step; relaxers clamp before calling.
  void set_time_step(double dt);
  /// Changes the global drag (per tau, >= 0; EngineOptions::drag) of the
  /// following steps. Throws ConfigError otherwise.
  void set_drag(double per_tau);
  double critical_dt() const { return dt_critical_; }

  /// Deforms cell and particle centres at once by x <- F x, h <- F h (an
  /// affine map of the whole scene, for protocols that set the volume between
  /// relaxations at fixed cell), then re-evaluates the forces without
  /// advancing the tangential history (which does not see the affine
  /// increment: a contact's spring keeps its stored value). Velocities are
  /// kept. Throws ConfigError for a non-finite F or det F <= 0.
  void deform_affinely(const Eigen::Matrix3d& F);

  /// Velocity gradient of the cell (code units), applied from the next step.
  void set_velocity_gradient(const Eigen::Matrix3d& L);
  const Eigen::Matrix3d& velocity_gradient() const { return scene_.velocity_gradient; }

  double dt() const { return dt_; }               ///< code units
  double time_unit() const { return tau_; }        ///< tau in code units
  double estar() const { return opt_.kn / mean_diameter_; }

  /// Stress of the last force evaluation, compressive positive: Love-Weber
  /// (1/V) sum_c f_c (x) l_c, symmetrised, plus kinetic (1/V) sum m v (x) v.
  Eigen::Matrix3d stress() const;
  Eigen::Matrix3d contact_stress() const;
  double pressure() const { return stress().trace() / 3.0; }
  double solid_fraction() const;
  double kinetic_energy() const;        ///< translational + rotational (peculiar)
  double elastic_energy() const;        ///< sum k_n delta^2/2 + k_t |xi|^2/2
  /// mean_i |F_i| / mean_c f_n,c: net contact force on particles relative to
  /// the mean normal contact force (0 in static equilibrium; 1 when no contacts).
  double unbalanced_force_ratio() const;
  /// mean_i |T_i| / (mean_c f_n,c d/2): the net contact torque, same scale.
  double unbalanced_torque_ratio() const;
  /// What "static" is judged on: polyhedra must balance their torques too (a
  /// face-face contact on two of its corners leaves a torque that tilts the
  /// particle onto the third, which the force sum does not see), so the larger
  /// of the two ratios; spheres the force ratio.
  double unbalanced_ratio() const;
  int n_contacts() const { return acc_.n_contacts; }
  int n_sliding() const { return acc_.n_sliding; }
  double max_overlap() const { return acc_.max_overlap; }  ///< code length units
  /// Largest overlap over the reduced diameter of its pair (polyhedra: over
  /// d), the quantity EngineOptions::max_overlap bounds.
  double max_relative_overlap() const;
  int neighbor_builds() const { return nlist_.builds(); }
  int n_pairs() const { return nlist_.n_pairs(); }

  /// The frozen contact network (every overlapping pair with its force of i
  /// on j evaluated at the current state without advancing the history; for
  /// polyhedra every contact point of every pair, with its lever arms).
  ContactNetwork contact_network() const;

  /// Polyhedral scenes: the particle shape (nullptr for spheres), the total
  /// number of contact points of the last diagnostic evaluation, and the
  /// world-frame angular momentum (sum of m x v + L_i, peculiar, about the origin).
  const SpheroPolyhedron* polyhedron() const { return poly_.get(); }
  bool polyhedral() const { return poly_ != nullptr; }
  int n_points() const { return polyhedral() ? acc_.n_points : acc_.n_contacts; }
  Eigen::Vector3d angular_momentum() const;
  /// Principal moments of inertia of one particle (body frame, with density).
  const Eigen::Vector3d& body_inertia() const { return inertia_body_; }

 private:
  template <class Law, bool kDiag> void compute_poly_forces_with();
  template <bool kDiag, class Loop> void run_pair_loop(bool torques, Loop&& loop);
  void update_angular_velocities();
  void rotate(double h);
  void compute_forces(bool diagnostics);
  /// Forces of the current state without advancing the sphere history; returns
  /// the polyhedral point lists as they were (frictional polyhedra), for the caller to keep.
  std::vector<PolyPairState> evaluate_frozen();
  template <class Law, bool kDiag> void compute_forces_with();
  void rebuild();
  void kick(double h, double c);  // v <- c v + h f / m
  void drift();
  void set_law();
  std::string blow_up_message() const;
  PairLoopInput loop_input() const;

  EngineOptions opt_;
  Scene scene_;
  LawParams law_;
  bool frictional_ = false;
  double dt_ = 0, dt_critical_ = 0, tau_ = 0, mean_diameter_ = 1;
  StepHook hook_;
  NeighborList nlist_;
  std::vector<V3> history_;          // per list pair (frictional scenes only)
  std::vector<V3> history_scratch_;
  std::array<V3, 27> shift_{};
  double L_[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  bool deforming_ = false;
  std::vector<double> f_, t_;        // contact forces and torques
  std::vector<std::vector<double>> fbuf_, tbuf_;  // per extra thread
  std::vector<int> chunk_;           // thread ranges over i (balanced by pair count)
  int threads_ = 1;                  // threads used (opt_.threads or 1: parallel_min_particles)
  std::vector<double> inv_mass_, inv_inertia_;
  double uniform_sqrt_meff_ = 0;     // > 0 when all masses are equal
  std::shared_ptr<const SpheroPolyhedron> poly_;  // polyhedral scenes
  std::vector<PolyPairState> pstate_;             // per list pair (polyhedral scenes)
  Eigen::Vector3d inertia_body_ = Eigen::Vector3d::Zero();
  bool isotropic_inertia_ = true;
  PairAccum acc_;
  std::string failure_;
};

}  // namespace polyelastic::dem
