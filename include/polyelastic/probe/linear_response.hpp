#pragma once
// Elastic moduli of a frozen contact network by static linear response
// (DESIGN.md "Elastic moduli of a packing", method 1, and "Linear response,
// written out"; the moduli are those of paper Eq. 3, the Eq. 6 residual is
// reported, and the non-affinity xi is paper Eq. 30).
//
// For contact point c between particles i and j (branch l from the centre of i
// to the centre of j's image, normal n, lever arms r_i, r_j from each centre to
// the contact point) the relative displacement of the contact point (j minus i)
// under particle translations u, small rotations theta and a homogeneous strain
// eps is
//     Delta_c = u_j - u_i + theta_j x r_j - theta_i x r_i + eps l = G_c q + B_c e,
// q all particle degrees of freedom, e the Voigt strain (xx yy zz yz zx xy,
// engineering shears, tension positive here: C does not depend on the sign
// convention). With K_c = k_n n n^T + k_t (I - n n^T) the elastic energy is
// W = 1/2 sum_c Delta_c^T K_c Delta_c = 1/2 q^T H q + q^T Xi e + 1/2 e^T A e;
// minimising over q at fixed e gives q = -H^+ Xi e and
//     C = (A - Xi^T H^+ Xi) / V .
//
// Approximation, stated: the prestress (geometric) stiffness of the contact
// forces -- the terms in f_c / l from the rotation of the contact normals and
// the stress terms of the elastic constants -- is NEGLECTED. Its relative order
// is p / E* (1e-4 for the packings of DESIGN.md, 4e-6 in the paper).
//
// Null space of H, handled explicitly (see Options):
//  - three global translations: the translations of one reference particle are
//    fixed (Xi is orthogonal to rigid translations, so C is unchanged; the
//    returned field has zero mean translation over the kept particles);
//  - rotations that carry no stiffness: frictionless spheres (k_t = 0 at every
//    point and lever arms along the normals) have decoupled rotations, which
//    are then left out altogether;
//  - rattlers: particles with fewer than rattler_min_contacts stiff
//    neighbours, removed iteratively with their contacts (the rule of
//    micro::analyze; they bear no force at mechanical equilibrium);
//  - local mechanisms of a kept particle (e.g. the rotation of a frictional
//    particle with two contact points about the line through them): the null
//    vectors of its own diagonal block of H are exact null vectors of H; they
//    are deflated by adding a stiffness along them, which leaves H^+ Xi exact
//    because Xi is orthogonal to them (checked);
//  - anything else singular (a floppy cluster of several particles, a network
//    that is not rigid) throws NumericalError: a network with fewer independent
//    constraints than unknowns (Maxwell count: 1 per frictionless point, 3 per
//    point with tangential stiffness) is refused by every solver; LDLT also
//    refuses any pivot below pivot_tol x the largest; every solve is checked by
//    its residual. CG cannot see a floppy mode that passes the count: started
//    from zero with Xi orthogonal to the null space it converges to the
//    pseudo-inverse solution, which is the exact C (not garbage), but the
//    mechanism goes unreported -- use LDLT to certify rigidity.
#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "polyelastic/elasticity/voigt.hpp"
#include "polyelastic/micro/contact_network.hpp"

namespace polyelastic::probe {

enum class LinearSolver {
  /// Default: SimplicialLDLT when only translations are solved for and there
  /// are at most 7000 unknowns (frictionless spheres, N <~ 2300: near-isostatic,
  /// ill-conditioned, cheap to factorise, and rigidity is certified), Jacobi CG
  /// otherwise (the factorisation's fill-in grows ~N^2.8, CG ~N^1.4). Measured
  /// in bench/RESULTS.md: N = 1000 frictionless LDLT 0.1 s vs CG 0.36 s;
  /// N = 8000 frictionless 35 s vs 5.3 s; frictional N = 1000 1.7 s vs 0.32 s.
  /// A CG that does not converge within 3000 iterations (or cg_max_iterations,
  /// when set) gives way to LDLT up to 20000 unknowns.
  Auto,
  SimplicialLDLT,     ///< sparse LDL^T (AMD ordering), detects singular networks
  ConjugateGradient,  ///< Jacobi-preconditioned CG; cannot tell a floppy cluster from a soft one
  ConjugateGradientIC,  ///< CG with an incomplete Cholesky preconditioner (AMD ordering); same caveat
};
const char* name(LinearSolver s);
/// "auto" | "ldlt" | "cg" | "cg-ic"; throws ConfigError otherwise.
LinearSolver linear_solver_from_name(const std::string& name);

struct LinearResponseOptions {
  LinearSolver solver = LinearSolver::Auto;
  /// Points flagged sliding (at the Coulomb limit) lose their tangential
  /// stiffness when true; by default every contact sticks.
  bool sliding_drops_tangential = false;
  /// Rattler rule: particles with fewer than this many stiff neighbours
  /// (pairs with k_n > 0) are removed iteratively with their contacts.
  /// -1 picks the micro::analyze default: 4 = d + 1 when no contact has
  /// tangential stiffness, 2 otherwise. 0 removes nothing.
  int rattler_min_contacts = -1;
  /// A factorisation pivot below pivot_tol x the largest pivot means a zero
  /// mode left in the network: NumericalError.
  double pivot_tol = 1e-10;
  /// Eigenvalues of a particle's own block of H below local_mode_tol x its
  /// largest are local mechanisms (deflated, see above).
  double local_mode_tol = 1e-9;
  /// Largest accepted relative residual |H X - Xi| / |Xi| of the solve.
  double residual_tol = 1e-8;
  /// CG: relative tolerance and iteration cap (0: 10 x number of unknowns).
  double cg_tolerance = 1e-12;
  int cg_max_iterations = 0;
  /// Keep the non-affine fields of all six unit strains (else only e_zz).
  bool keep_all_fields = true;
  /// OpenMP threads for the conjugate-gradient solves: the six right-hand
  /// sides (unit strains) are independent, so each thread solves whole
  /// columns with its own copy of the same preconditioner and the result is
  /// bit-identical to one thread. The LDLT path is serial (the factorisation
  /// dominates; its six back-substitutions are cheap). Ignored without OpenMP.
  int threads = 1;

  void validate() const;  ///< throws ConfigError
};

enum class LinearResponseStatus { Ok, Failed };

/// LinearResponseSummary::prestress_ratio above which the response is
/// dominated by modes softer than the neglected prestress stiffness.
inline constexpr double kPrestressRatioWarning = 0.1;

struct LinearResponseSummary {
  LinearResponseStatus status = LinearResponseStatus::Failed;
  std::string message;
  std::string solver;
  int iterations = 0;         ///< CG iterations (max over the 6 right-hand sides); 1 for LDLT
  double residual = 0;        ///< relative residual of the solve |H X - Xi|_F / |Xi|_F
  double min_pivot_ratio = 0; ///< LDLT: smallest / largest pivot
  int n_particles = 0;
  int n_rattlers = 0;         ///< particles removed (no dof in the solve)
  int n_contacts_used = 0;    ///< contact points in H and A
  int n_contacts_dropped = 0; ///< points touching a rattler, or without stiffness
  int n_dof = 0;              ///< unknowns of the solve (after pinning and removal)
  int n_local_modes = 0;      ///< local mechanisms deflated
  bool rotations = false;     ///< rotational dof included
  double asymmetry = 0;       ///< of A - Xi^T X before symmetrisation (asymmetry())
  /// How much the neglected prestress (geometric) stiffness would change the
  /// response: the largest, over the six unit strains, of
  ///   sum_c |f_c| / |l_c| |(1 - n_c n_c) Delta_c|^2  /  sum_c Delta_c^T K_c Delta_c,
  /// Delta_c the relative displacement of contact point c in the solved field,
  /// f_c its force, l_c its branch vector. |f| / |l| is the geometric stiffness
  /// of a sphere pair; the rounded corners and edges of a sphero-polyhedron
  /// (curvature radius r_s < |l|) are stiffer, so for polyhedra this is a lower
  /// bound. For repulsive contacts the term softens the response. An affine
  /// field gives ~p/E*; a field that runs along soft modes gives much more
  /// (measured, docs/moduli.md: sticking contacts 3e-5 to 5e-5, frictionless
  /// spheres at p/E* 1e-4 0.38, frictionless dodecahedra 3e5). Above
  /// kPrestressRatioWarning the moduli are not those of the prestressed packing.
  double prestress_ratio = 0;
  double seconds_assemble = 0, seconds_solve = 0;

  std::string brief() const;
};

/// Non-affinity of paper Eq. 30 for the unit compressive strain eps_z = 1
/// (DESIGN.md: compressive strain positive). For every particle pair alpha in
/// contact, delta eps_z = (delta r_z^i - delta r_z^j) / l, delta r the
/// displacement of the centres, l the branch length; each pair is ordered so
/// that the centre of j lies above that of i (l_z >= 0; Eq. 30 does not fix
/// the order, and only this one makes <delta eps_z> the mean affine value
/// rather than zero). delta eps_z = a + n: affine part a = |n_z| eps_z and
/// non-affine part n from the relaxation field.
///
/// Eq. 30 read literally, sd(a + n) / <a + n>, is NOT a level of non-affinity:
/// the affine field alone gives sd(|n_z|) / <|n_z|> = 0.577 for isotropic
/// contacts (1/sqrt 2 for FCC), it grows with the fabric anisotropy by
/// geometry alone, and its denominator <a + n> can come close to zero. The
/// paper's statements fix the reading: its "<delta eps_z> is simply equal to
/// the mean affine [strain] imposed" makes the denominator the imposed strain,
/// and its xi ~ 0.2 at the isotropic state is below the affine floor of the
/// literal formula, so the numerator is the spread of the non-affine part.
/// Hence (docs/moduli.md):
///     xi = sqrt(<n^2> - <n>^2) / eps_z,
/// zero for an affine response. Measured: 0.24-0.25 on jammed N = 1000
/// packings with sticking contacts (paper: ~0.2).
struct Nonaffinity {
  double xi = 0;            ///< reported: sd of the non-affine contact strain / imposed strain
  double xi_literal = 0;    ///< Eq. 30 as printed: sd(a + n) / <a + n>
  double xi_affine = 0;     ///< the literal formula on the affine field alone: sd(a) / <a>
  double xi_nonaffine = 0;  ///< sd(n) / <a + n> (the literal denominator)
  double mean = 0;          ///< <delta eps_z> = <a + n>
  double mean_affine = 0;   ///< <a> = <|n_z|>
  /// Outlier diagnostics of the non-affine part: the largest |n - <n>| over
  /// the pairs, and the share of sum (n - <n>)^2 carried by the 1 % pairs with
  /// the largest |n - <n>| (0.01 to ~0.1 for a spread-out field; close to 1
  /// when a few pairs of a near-mechanism carry the spread).
  double max_deviation = 0;
  double top_percent_share = 0;
  int n_pairs = 0;
};

struct LinearResponse {
  /// C over the volume, raw units (stiffness / length; k_n / d for k_n = d = 1).
  /// Divide by E* = k_n / mean_diameter for the normalized moduli.
  Voigt6 voigt = Voigt6::Zero();
  TIModuli ti;            ///< ti_entries(voigt)
  Voigt6 ti_average;      ///< ti_rotational_average(voigt)
  double sym_residual = 0;///< Eq. 6: (C22 - C23 - 2 C44) / C44 of ti
  /// Non-affine particle motion for each unit Voigt strain e_k (tension
  /// positive), index k = 0..5 in Voigt order: the centre of particle p moves by
  /// eps x_p + translations[k].row(p), and rotates by rotations[k].row(p).
  /// Rows of removed particles are zero. With keep_all_fields false only
  /// k = 2 (zz) is filled; rotations are 0 x 3 when rotations are not included.
  std::array<Eigen::MatrixXd, 6> translations;
  std::array<Eigen::MatrixXd, 6> rotations;
  std::vector<char> removed;  ///< per particle: rattler, not in the solve
  Nonaffinity nonaffinity;    ///< Eq. 30 for eps_z
  LinearResponseSummary summary;
};

/// Static linear response of a frozen network. Throws ConfigError for invalid
/// options or an invalid network (indices, non-finite data, no contact) and
/// NumericalError for a singular (floppy) network or a failed solve.
LinearResponse linear_response(const ContactNetwork& net, const LinearResponseOptions& opt = {});

/// B_c of the affine term: eps l = B(l) e for Voigt e with engineering shears.
Eigen::Matrix<double, 3, 6> affine_operator(const Eigen::Vector3d& l);

}  // namespace polyelastic::probe
