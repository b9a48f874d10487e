#pragma once
// Microstructure of a contact network (paper Sect. 5): contact types, Z, Z_c
// (Eq. 12), rattlers, fabric tensor (Eqs. 7-9) and anisotropy a_c (Eq. 8),
// solid fraction Phi, and the Love-Weber contact stress.
#include <vector>

#include <Eigen/Core>

#include "polyelastic/micro/contact_network.hpp"

namespace polyelastic {

struct MicroOptions {
  /// Rattler rule: a particle with fewer than this many force-bearing
  /// neighbours is a rattler, removed iteratively (its removal can make others
  /// rattlers). <= 0 picks the default: d + 1 = 4 for frictionless packings,
  /// 2 for frictional ones (DESIGN.md: the frictionless rule would remove
  /// nearly everything once Z < 5 in frictional packings).
  int rattler_min_contacts = 0;
  /// Contact points of one pair whose positions span a line (second singular
  /// value of their spread below collinear_tol x mean_diameter) make a double
  /// contact; a plane makes a triple.
  double collinear_tol = 1e-3;
  /// A point bears force when its normal force exceeds force_tol x the mean
  /// normal force of the network (0 keeps every overlapping point).
  double force_tol = 0.0;

  void validate() const;  ///< throws ConfigError
};

enum class PairType : int { Simple = 1, Double = 2, Triple = 3 };

struct ContactPair {
  int i = -1, j = -1;            ///< i < j
  PairType type = PairType::Simple;
  int n_points = 0;
  Eigen::Vector3d normal;        ///< force-weighted mean of the points' normals, unit
  double normal_force = 0;       ///< sum of the points' normal forces
};

struct Microstructure {
  int n_particles = 0;
  int n_rattlers = 0;
  int rattler_min_contacts = 0;   ///< the rule actually used
  double phi = 0;                 ///< solid fraction
  double z = 0;                   ///< 2 N_pairs / N_p over all particles
  double z_nonrattler = 0;        ///< 2 N_pairs / N_p over non-rattlers
  double zc = 0;                  ///< Eq. 12 over all particles: 2 (N_s + 2 N_d + 3 N_t) / N_p
  double zc_nonrattler = 0;       ///< Eq. 12 over non-rattlers
  int n_simple = 0, n_double = 0, n_triple = 0;
  int n_points = 0;               ///< force-bearing contact points
  Eigen::Matrix3d fabric = Eigen::Matrix3d::Zero();  ///< F_ij, weights 1/2/3 (DESIGN.md)
  Eigen::Vector3d fabric_eigenvalues = Eigen::Vector3d::Zero();  ///< ascending
  double ac = 0;                  ///< Eq. 8 with F_1 = F_zz, F_2 = (F_xx + F_yy)/2
  /// Normal-force-weighted fabric chi = sum f_n n n / sum f_n over the
  /// force-bearing pairs (pair normal, pair normal force), and its anisotropy
  /// by the formula of Eq. 8: a_c + a_n to first order, a_n the anisotropy of
  /// the mean normal force by orientation (stress-force-fabric relation,
  /// q/p ~ (2/5)(a_c + a_n + ...)). Not in the paper's model: recorded to find
  /// what carries the friction dependence of the moduli's anisotropy that
  /// a_c alone does not (docs/calibrate.md, "The friction bias of a_c").
  Eigen::Matrix3d force_fabric = Eigen::Matrix3d::Zero();
  double af = 0;
  double mean_l2 = 0;             ///< <l^2> over force-bearing pairs (Eq. 26)
  std::vector<char> rattler;      ///< per particle
  std::vector<ContactPair> pairs; ///< force-bearing pairs
};

/// Full analysis of a network. Throws ConfigError on invalid options.
Microstructure analyze(const ContactNetwork& net, const MicroOptions& opt = {});

/// Love-Weber stress of the contact forces, sigma = (1/V) sum_c f_c (x) l_c,
/// compressive positive (f_c the force of i on j, l_c the branch from i to j).
Eigen::Matrix3d contact_stress(const ContactNetwork& net);

}  // namespace polyelastic
