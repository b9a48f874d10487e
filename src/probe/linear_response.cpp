#include "polyelastic/probe/linear_response.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <utility>

#include <Eigen/Eigenvalues>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include "polyelastic/common/error.hpp"

namespace polyelastic::probe {

const char* name(LinearSolver s) {
  switch (s) {
    case LinearSolver::Auto: return "auto";
    case LinearSolver::SimplicialLDLT: return "ldlt";
    case LinearSolver::ConjugateGradient: return "cg";
    case LinearSolver::ConjugateGradientIC: return "cg-ic";
  }
  return "?";
}

LinearSolver linear_solver_from_name(const std::string& n) {
  if (n == "auto") return LinearSolver::Auto;
  if (n == "ldlt") return LinearSolver::SimplicialLDLT;
  if (n == "cg") return LinearSolver::ConjugateGradient;
  if (n == "cg-ic") return LinearSolver::ConjugateGradientIC;
  throw ConfigError("unknown linear solver '" + n + "' (expected auto, ldlt, cg or cg-ic)");
}

void LinearResponseOptions::validate() const {
  if (rattler_min_contacts < -1) throw ConfigError("rattler_min_contacts must be >= -1");
  if (!(pivot_tol > 0 && pivot_tol < 1)) throw ConfigError("pivot_tol must be in (0, 1)");
  if (!(local_mode_tol > 0 && local_mode_tol < 1))
    throw ConfigError("local_mode_tol must be in (0, 1)");
  if (!(residual_tol > 0)) throw ConfigError("residual_tol must be positive");
  if (!(cg_tolerance > 0 && cg_tolerance < 1)) throw ConfigError("cg_tolerance must be in (0, 1)");
  if (cg_max_iterations < 0) throw ConfigError("cg_max_iterations must be >= 0");
  if (threads < 1 || threads > 256) throw ConfigError("threads must be in [1, 256]");
}

std::string LinearResponseSummary::brief() const {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "%s: solver %s, %d dof (%s), %d contact points used (%d dropped), %d rattlers "
                "removed, %d local modes deflated, residual %.2e, min pivot ratio %.2e, "
                "iterations %d, asymmetry %.2e, prestress ratio %.2e",
                status == LinearResponseStatus::Ok ? "ok" : "failed", solver.c_str(), n_dof,
                rotations ? "translations and rotations" : "translations", n_contacts_used,
                n_contacts_dropped, n_rattlers, n_local_modes, residual, min_pivot_ratio,
                iterations, asymmetry, prestress_ratio);
  return buf;
}

Eigen::Matrix<double, 3, 6> affine_operator(const Eigen::Vector3d& l) {
  // (eps l)_a = eps_ab l_b with eps_yz = gamma_yz / 2 etc. (engineering shears).
  Eigen::Matrix<double, 3, 6> B = Eigen::Matrix<double, 3, 6>::Zero();
  B(0, kXX) = l.x();
  B(1, kYY) = l.y();
  B(2, kZZ) = l.z();
  B(1, kYZ) = 0.5 * l.z();
  B(2, kYZ) = 0.5 * l.y();
  B(0, kZX) = 0.5 * l.z();
  B(2, kZX) = 0.5 * l.x();
  B(0, kXY) = 0.5 * l.y();
  B(1, kXY) = 0.5 * l.x();
  return B;
}

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& r) {
  Eigen::Matrix3d m;
  m << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
  return m;
}

// One contact point's operators: its stiffness K (k_n along the normal, k_t
// across it), the projector P across the normal, and the relative displacement
// Delta = G_i q_i + G_j q_j + B e of the contact from the particles' dofs
// q = (u, theta) and the strain e (Voigt, engineering shears).
struct ContactOperators {
  Eigen::Matrix3d K, P;
  Eigen::Matrix<double, 3, 6> Gi, Gj, B;
};

ContactOperators contact_operators(const ContactPoint& p, double kt, bool rot) {
  ContactOperators op;
  const Eigen::Matrix3d nn = p.normal * p.normal.transpose();
  op.P = Eigen::Matrix3d::Identity() - nn;
  op.K = p.kn * nn + kt * op.P;
  op.Gi.setZero();
  op.Gj.setZero();
  op.Gi.leftCols<3>() = -Eigen::Matrix3d::Identity();
  op.Gj.leftCols<3>() = Eigen::Matrix3d::Identity();
  if (rot) {
    op.Gi.rightCols<3>() = cross_matrix(p.ri);   // -theta_i x r_i = r_i x theta_i
    op.Gj.rightCols<3>() = -cross_matrix(p.rj);  //  theta_j x r_j
  }
  op.B = affine_operator(p.branch);
  return op;
}

void check_network(const ContactNetwork& net) {
  const int np = net.n_particles();
  if (np == 0) throw ConfigError("contact network has no particle");
  for (const auto& x : net.positions)
    if (!x.allFinite()) throw ConfigError("contact network: non-finite particle position");
  for (const auto& c : net.points) {
    if (c.i < 0 || c.j < 0 || c.i >= np || c.j >= np || c.i == c.j)
      throw ConfigError("contact network: contact point with invalid particle indices");
    if (!c.branch.allFinite() || !c.normal.allFinite() || !c.ri.allFinite() || !c.rj.allFinite())
      throw ConfigError("contact network: non-finite contact geometry");
    if (std::abs(c.normal.norm() - 1.0) > 1e-6)
      throw ConfigError("contact network: contact normal is not a unit vector");
    if (!(c.kn >= 0) || !(c.kt >= 0) || !std::isfinite(c.kn) || !std::isfinite(c.kt))
      throw ConfigError("contact network: contact stiffness must be finite and >= 0");
  }
}

// Six right-hand sides, one CG solve each (the preconditioner is set up once).
// auto_cap > 0: the iteration cap when a stalled CG gives way to LDL^T (Auto),
// unless the user set cg_max_iterations.
template <class CG>
void solve_cg(CG& cg, const Eigen::SparseMatrix<double>& H, const Eigen::MatrixXd& Xi,
              Eigen::MatrixXd& X, const LinearResponseOptions& opt, LinearResponseSummary& sum,
              int auto_cap = 0) {
  const int n = static_cast<int>(H.rows());
  const int max_it = opt.cg_max_iterations > 0 ? opt.cg_max_iterations
                                                : (auto_cap > 0 ? std::min(10 * n, auto_cap) : 10 * n);
  // Columns are independent: with threads, each thread solves whole columns
  // with its own solver (same H, same preconditioner, same arithmetic), so the
  // result does not depend on the thread count. Errors are collected per
  // column and thrown outside the parallel region.
  std::array<int, 6> iterations{}, ok{};
  std::array<double, 6> error{};
  auto solve_column = [&](CG& s, int k) {
    if (Xi.col(k).norm() == 0) {
      X.col(k).setZero();
      ok[k] = 1;
      return;
    }
    X.col(k) = s.solve(Xi.col(k));
    iterations[k] = static_cast<int>(s.iterations());
    error[k] = s.error();
    ok[k] = s.info() == Eigen::Success;
  };
#ifdef _OPENMP
  const int threads = std::min(opt.threads, 6);
  if (threads > 1) {
    std::array<int, 6> built{};
#pragma omp parallel num_threads(threads)
    {
      CG local;
      local.setTolerance(opt.cg_tolerance);
      local.setMaxIterations(max_it);
      local.compute(H);
      const bool good = local.info() == Eigen::Success;
#pragma omp for schedule(dynamic, 1)
      for (int k = 0; k < 6; ++k) {
        built[k] = good;
        if (good) solve_column(local, k);
      }
    }
    for (int k = 0; k < 6; ++k)
      if (!built[k]) throw NumericalError("conjugate gradient: the preconditioner could not be built");
  } else
#endif
  {
    cg.setTolerance(opt.cg_tolerance);
    cg.setMaxIterations(max_it);
    cg.compute(H);
    if (cg.info() != Eigen::Success)
      throw NumericalError("conjugate gradient: the preconditioner could not be built");
    for (int k = 0; k < 6; ++k) {
      solve_column(cg, k);
      if (!ok[k]) break;  // the error below names this column; the others would stall too
    }
  }
  for (int k = 0; k < 6; ++k) {
    sum.iterations = std::max(sum.iterations, iterations[k]);
    if (!ok[k])
      throw NumericalError("conjugate gradient did not converge for strain " + std::to_string(k) +
                           " (" + std::to_string(iterations[k]) + " iterations, error " +
                           std::to_string(error[k]) + ")");
  }
}

}  // namespace

// Auto: largest system for which a stalled CG gives way to LDL^T (frictional
// N = 1000, 6000 unknowns: 1.7 s, bench/RESULTS.md; the fill-in grows ~N^2.8).
constexpr int kAutoLdltFallbackUnknowns = 20000;
// Auto, below that size: CG iterations before it gives way. Networks with
// rotations converge in 130-520 iterations (bench/RESULTS.md: N = 150-8000,
// sticking contacts, spheres and polyhedra); a stalled one (a frictionless
// polyhedral network, hypostatic) went on to 10 n = 60 000 per column at
// N = 1000, more than 10 minutes before the fallback.
constexpr int kAutoCgIterationsBeforeLdlt = 3000;

LinearResponse linear_response(const ContactNetwork& net, const LinearResponseOptions& opt) {
  opt.validate();
  check_network(net);
  const auto t_start = Clock::now();
  const int np = net.n_particles();
  LinearResponse out;
  LinearResponseSummary& sum = out.summary;
  sum.n_particles = np;

  // Effective tangential stiffness per point (sliding points may lose it).
  const std::size_t npts = net.points.size();
  std::vector<double> kt(npts);
  bool tangential = false;
  double length_scale = 0;
  for (std::size_t c = 0; c < npts; ++c) {
    const ContactPoint& p = net.points[c];
    kt[c] = (opt.sliding_drops_tangential && p.sliding) ? 0.0 : p.kt;
    tangential = tangential || kt[c] > 0;
    length_scale = std::max(length_scale, p.branch.norm());
  }
  if (length_scale == 0) length_scale = net.mean_diameter;

  // Rotations carry stiffness only through tangential springs or lever arms
  // off the normal (polyhedra); frictionless spheres have neither, and their
  // rotations are left out (they are decoupled from everything).
  bool off_normal = false;
  for (const auto& p : net.points) {
    const double tol = 1e-9 * length_scale;
    off_normal = off_normal || p.ri.cross(p.normal).norm() > tol || p.rj.cross(p.normal).norm() > tol;
  }
  const bool rot = net.rotations && (tangential || off_normal);
  sum.rotations = rot;
  const int ndp = rot ? 6 : 3;

  // Rattlers: iterative removal by the number of stiff neighbours (pairs).
  const int min_contacts =
      opt.rattler_min_contacts >= 0 ? opt.rattler_min_contacts : (tangential ? 2 : 4);
  std::vector<std::set<int>> nbr(np);
  for (std::size_t c = 0; c < npts; ++c) {
    const ContactPoint& p = net.points[c];
    if (p.kn > 0 || kt[c] > 0) {
      nbr[p.i].insert(p.j);
      nbr[p.j].insert(p.i);
    }
  }
  out.removed.assign(np, 0);
  {
    std::vector<int> degree(np), stack;
    for (int k = 0; k < np; ++k) {
      degree[k] = static_cast<int>(nbr[k].size());
      if (degree[k] < min_contacts) {
        out.removed[k] = 1;
        stack.push_back(k);
      }
    }
    while (!stack.empty()) {
      const int k = stack.back();
      stack.pop_back();
      for (int b : nbr[k])
        if (!out.removed[b] && --degree[b] < min_contacts) {
          out.removed[b] = 1;
          stack.push_back(b);
        }
    }
  }
  sum.n_rattlers = static_cast<int>(std::count(out.removed.begin(), out.removed.end(), 1));

  std::vector<std::size_t> used;
  used.reserve(npts);
  for (std::size_t c = 0; c < npts; ++c) {
    const ContactPoint& p = net.points[c];
    if (!out.removed[p.i] && !out.removed[p.j] && (p.kn > 0 || kt[c] > 0)) used.push_back(c);
  }
  sum.n_contacts_used = static_cast<int>(used.size());
  sum.n_contacts_dropped = static_cast<int>(npts - used.size());
  if (used.empty()) {
    if (npts == 0) throw ConfigError("contact network has no contact point: no elastic response");
    throw NumericalError("every contact touches a rattler (" + std::to_string(sum.n_rattlers) +
                         " of " + std::to_string(np) +
                         " particles removed): the network is not rigid");
  }

  // Degrees of freedom: ndp per kept particle; the translations of one
  // reference particle (the best connected) are fixed to remove the three
  // global translations. -1 marks a dof that is not solved for.
  int ref = -1;
  for (int k = 0; k < np; ++k)
    if (!out.removed[k] && (ref < 0 || nbr[k].size() > nbr[ref].size())) ref = k;
  std::vector<int> dof(static_cast<std::size_t>(np) * ndp, -1);
  int n = 0;
  for (int k = 0; k < np; ++k) {
    if (out.removed[k]) continue;
    for (int a = 0; a < ndp; ++a)
      if (!(k == ref && a < 3)) dof[static_cast<std::size_t>(k) * ndp + a] = n++;
  }
  sum.n_dof = n;
  // Crossover measured in bench/RESULTS.md (see LinearSolver::Auto).
  const LinearSolver solver =
      opt.solver != LinearSolver::Auto
          ? opt.solver
          : (!rot && n <= 7000 ? LinearSolver::SimplicialLDLT : LinearSolver::ConjugateGradient);
  sum.solver = name(solver);

  // Assembly of H (triplets), Xi (dense, n x 6), A (6 x 6), and each kept
  // particle's own block of H (for the local mechanisms).
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(used.size() * static_cast<std::size_t>(4 * ndp * ndp));
  Eigen::MatrixXd Xi = Eigen::MatrixXd::Zero(n, 6);
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
  std::vector<Eigen::Matrix<double, 6, 6>> block(np, Eigen::Matrix<double, 6, 6>::Zero());
  std::vector<Eigen::Matrix<double, 6, 6>> xi_block(np, Eigen::Matrix<double, 6, 6>::Zero());
  double kscale = 0;
  for (std::size_t c : used) {
    const ContactPoint& p = net.points[c];
    kscale = std::max(kscale, std::max(p.kn, kt[c]));
    // G = [G_i | G_j], each 3 x ndp: Delta = G_i q_i + G_j q_j + B e.
    const ContactOperators op = contact_operators(p, kt[c], rot);
    const Eigen::Matrix3d& K = op.K;
    const Eigen::Matrix<double, 3, 6>& Gi = op.Gi;
    const Eigen::Matrix<double, 3, 6>& Gj = op.Gj;
    const Eigen::Matrix<double, 3, 6>& B = op.B;
    const Eigen::Matrix<double, 3, 6> KB = K * B;
    A += B.transpose() * KB;
    const int parts[2] = {p.i, p.j};
    const Eigen::Matrix<double, 3, 6>* G[2] = {&Gi, &Gj};
    for (int s = 0; s < 2; ++s) {
      const int ps = parts[s];
      const Eigen::Matrix<double, 6, 6> gx = G[s]->transpose() * KB;
      xi_block[ps] += gx;
      for (int t = 0; t < 2; ++t) {
        const int pt = parts[t];
        const Eigen::Matrix<double, 6, 6> h = G[s]->transpose() * K * (*G[t]);
        if (ps == pt) block[ps] += h;
        for (int a = 0; a < ndp; ++a) {
          const int ra = dof[static_cast<std::size_t>(ps) * ndp + a];
          if (ra < 0) continue;
          for (int b = 0; b < ndp; ++b) {
            const int cb = dof[static_cast<std::size_t>(pt) * ndp + b];
            if (cb >= 0 && h(a, b) != 0.0) trip.emplace_back(ra, cb, h(a, b));
          }
        }
      }
      for (int a = 0; a < ndp; ++a) {
        const int ra = dof[static_cast<std::size_t>(ps) * ndp + a];
        if (ra >= 0) Xi.row(ra) += gx.row(a);
      }
    }
  }

  // Local mechanisms: null vectors of each particle's block over its free dofs
  // are null vectors of H; add a stiffness along them (exact, as Xi is
  // orthogonal to them, which is checked).
  for (int k = 0; k < np; ++k) {
    if (out.removed[k]) continue;
    std::vector<int> local;
    for (int a = 0; a < ndp; ++a)
      if (dof[static_cast<std::size_t>(k) * ndp + a] >= 0) local.push_back(a);
    const int m = static_cast<int>(local.size());
    if (m == 0) continue;  // the reference particle without rotations
    Eigen::MatrixXd Hk(m, m);
    Eigen::MatrixXd Xk(m, 6);
    for (int a = 0; a < m; ++a) {
      for (int b = 0; b < m; ++b) Hk(a, b) = block[k](local[a], local[b]);
      Xk.row(a) = xi_block[k].row(local[a]);
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Hk);
    const double lmax = std::max(es.eigenvalues().maxCoeff(), kscale);
    for (int e = 0; e < m; ++e) {
      if (es.eigenvalues()[e] > opt.local_mode_tol * lmax) continue;
      const Eigen::VectorXd v = es.eigenvectors().col(e);
      // |v^T Xi_k| <= |K^1/2 G v| |K^1/2 B| ~ sqrt(lambda lmax) l: allow a margin.
      const double bound =
          10.0 * std::sqrt(std::max(es.eigenvalues()[e], 0.0) * lmax) * length_scale +
          1e-12 * lmax * length_scale;
      if ((v.transpose() * Xk).cwiseAbs().maxCoeff() > bound)
        throw NumericalError("local zero mode of particle " + std::to_string(k) +
                             " couples to the strain: inconsistent contact geometry");
      for (int a = 0; a < m; ++a)
        for (int b = 0; b < m; ++b)
          trip.emplace_back(dof[static_cast<std::size_t>(k) * ndp + local[a]],
                            dof[static_cast<std::size_t>(k) * ndp + local[b]],
                            lmax * v[a] * v[b]);
      ++sum.n_local_modes;
    }
  }

  // Maxwell count: fewer independent constraints than unknowns means
  // mechanisms, whatever the solver.
  {
    long long constraints = 0;
    for (std::size_t c : used) constraints += kt[c] > 0 ? 3 : 1;
    if (constraints < static_cast<long long>(n) - sum.n_local_modes)
      throw NumericalError("the contact network is floppy: " + std::to_string(constraints) +
                           " contact constraints for " +
                           std::to_string(n - sum.n_local_modes) + " degrees of freedom");
  }

  Eigen::SparseMatrix<double> H(n, n);
  H.setFromTriplets(trip.begin(), trip.end());
  trip.clear();
  trip.shrink_to_fit();
  sum.seconds_assemble = seconds_since(t_start);

  // Solve H X = Xi for the six unit strains.
  const auto t_solve = Clock::now();
  Eigen::MatrixXd X(n, 6);
  auto solve_ldlt = [&]() {
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower> ldlt(H);
    const Eigen::VectorXd D = ldlt.info() == Eigen::Success ? Eigen::VectorXd(ldlt.vectorD())
                                                             : Eigen::VectorXd();
    const double dmax = D.size() ? D.cwiseAbs().maxCoeff() : 0.0;
    const double dmin = D.size() ? D.minCoeff() : 0.0;
    sum.min_pivot_ratio = dmax > 0 ? dmin / dmax : 0.0;
    if (ldlt.info() != Eigen::Success || !(dmin > opt.pivot_tol * dmax)) {
      int small = 0;
      for (int k = 0; k < D.size(); ++k) small += !(D[k] > opt.pivot_tol * dmax);
      char buf[320];
      std::snprintf(buf, sizeof buf,
                    "the contact network is singular (floppy): %d pivot(s) of the stiffness "
                    "matrix below %.1e of the largest (smallest ratio %.2e) after removing "
                    "%d rattlers and %d local modes",
                    ldlt.info() != Eigen::Success ? -1 : small, opt.pivot_tol,
                    sum.min_pivot_ratio, sum.n_rattlers, sum.n_local_modes);
      throw NumericalError(buf);
    }
    X = ldlt.solve(Xi);
    sum.iterations = 1;
  };
  const double xi_norm = Xi.norm();
  if (n == 0 || xi_norm == 0) {
    X.setZero();
    sum.iterations = 0;
  } else if (solver == LinearSolver::SimplicialLDLT) {
    solve_ldlt();
  } else if (solver == LinearSolver::ConjugateGradient) {
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper,
                             Eigen::DiagonalPreconditioner<double>>
        cg;
    try {
      solve_cg(cg, H, Xi, X, opt, sum,
               opt.solver == LinearSolver::Auto && n <= kAutoLdltFallbackUnknowns ? kAutoCgIterationsBeforeLdlt : 0);
    } catch (const NumericalError& e) {
      // Jacobi-preconditioned CG stalls on ill-conditioned networks (measured:
      // a frictionless-compacted N = 150 dodecahedra packing with every contact
      // sticking, 891 unknowns, smallest LDL^T pivot 3.7e-9 of the largest: CG
      // at 8910 iterations, error 3.5e-5). Chosen by auto, it gives way to
      // LDL^T where the factorisation is affordable (and LDL^T certifies the
      // rigidity); chosen by the user, or too large, the error says what to try.
      if (opt.solver != LinearSolver::Auto || n > kAutoLdltFallbackUnknowns)
        throw NumericalError(std::string(e.what()) + "; try --solver cg-ic" +
                             (n <= 4 * kAutoLdltFallbackUnknowns ? " or ldlt" : ""));
      sum.solver = "ldlt (cg did not converge)";
      solve_ldlt();
    }
  } else {
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower,
                             Eigen::IncompleteCholesky<double, Eigen::Lower, Eigen::AMDOrdering<int>>>
        cg;
    solve_cg(cg, H, Xi, X, opt, sum);
  }
  sum.residual = xi_norm > 0 ? (H * X - Xi).norm() / xi_norm : 0.0;
  sum.seconds_solve = seconds_since(t_solve);
  if (!X.allFinite() || !(sum.residual <= opt.residual_tol)) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "linear response solve failed: relative residual %.2e above %.1e (singular or "
                  "ill-conditioned network)",
                  sum.residual, opt.residual_tol);
    throw NumericalError(buf);
  }

  // C = (A - Xi^T H^+ Xi) / V (DESIGN.md "Linear response, written out").
  const Voigt6 raw = (A - Xi.transpose() * X) / net.cell.volume();
  sum.asymmetry = asymmetry(raw);
  out.voigt = 0.5 * (raw + raw.transpose());
  out.ti = ti_entries(out.voigt);
  out.ti_average = ti_rotational_average(out.voigt);
  out.sym_residual = out.ti.sym_residual();

  // The prestress check (LinearResponseSummary::prestress_ratio): the energy the
  // neglected geometric stiffness would add to each unit strain's field, over
  // the contact energy of that field (= V C_kk). Delta = G_i q_i + G_j q_j + B e
  // with q = -X e, as in the assembly. The contact energy is summed here rather
  // than read off V raw(k, k) = (A - Xi^T X)_kk: on a near-floppy network that
  // difference cancels to ~1e-5 of A, while the sum of squares stays positive.
  {
    Eigen::Matrix<double, 6, 1> e_el = Eigen::Matrix<double, 6, 1>::Zero(), e_geo = e_el;
    auto q_of = [&](int part, int k) {
      Eigen::Matrix<double, 6, 1> q = Eigen::Matrix<double, 6, 1>::Zero();
      for (int a = 0; a < ndp; ++a) {
        const int d = dof[static_cast<std::size_t>(part) * ndp + a];
        if (d >= 0) q(a) = -X(d, k);
      }
      return q;
    };
    for (std::size_t c : used) {
      const ContactPoint& p = net.points[c];
      const ContactOperators op = contact_operators(p, kt[c], rot);
      const double len = p.branch.norm();
      const double kgeo = len > 0 ? p.force.norm() / len : 0.0;
      for (int k = 0; k < 6; ++k) {
        const Eigen::Vector3d delta = op.Gi * q_of(p.i, k) + op.Gj * q_of(p.j, k) + op.B.col(k);
        e_el(k) += delta.dot(op.K * delta);
        e_geo(k) += kgeo * (op.P * delta).squaredNorm();
      }
    }
    double ratio = 0;
    for (int k = 0; k < 6; ++k)
      if (e_el(k) > 0) ratio = std::max(ratio, e_geo(k) / e_el(k));
    sum.prestress_ratio = ratio;
  }

  // Non-affine fields q = -X e_k, zero mean translation over kept particles.
  const int nkept = np - sum.n_rattlers;
  for (int k = 0; k < 6; ++k) {
    if (!opt.keep_all_fields && k != kZZ) continue;
    Eigen::MatrixXd T = Eigen::MatrixXd::Zero(np, 3);
    Eigen::MatrixXd R = Eigen::MatrixXd::Zero(rot ? np : 0, 3);
    for (int p = 0; p < np; ++p)
      for (int a = 0; a < ndp; ++a) {
        const int d = dof[static_cast<std::size_t>(p) * ndp + a];
        if (d < 0) continue;
        if (a < 3) T(p, a) = -X(d, k);
        else R(p, a - 3) = -X(d, k);
      }
    Eigen::RowVector3d mean = Eigen::RowVector3d::Zero();
    for (int p = 0; p < np; ++p)
      if (!out.removed[p]) mean += T.row(p);
    mean /= nkept;
    for (int p = 0; p < np; ++p)
      if (!out.removed[p]) T.row(p) -= mean;
    out.translations[k] = std::move(T);
    out.rotations[k] = std::move(R);
  }

  // Eq. 30 for eps_z = 1 compressive: the paper's delta r^i - delta r^j under
  // compression equals the j - i relative displacement under the tensile unit
  // strain solved here, l_z + (u_j - u_i)_z; pairs are oriented so l_z >= 0.
  {
    const Eigen::MatrixXd& T = out.translations[kZZ];
    std::set<std::pair<int, int>> seen;
    std::vector<double> na_all;
    double s1 = 0, s2 = 0, a1 = 0, a2 = 0, n1 = 0, n2 = 0;
    int cnt = 0;
    for (std::size_t c : used) {
      const ContactPoint& p = net.points[c];
      if (!seen.insert({std::min(p.i, p.j), std::max(p.i, p.j)}).second) continue;
      const double len = p.branch.norm();
      const double sgn = p.branch.z() >= 0 ? 1.0 : -1.0;
      const double aff = sgn * p.branch.z() / len;
      const double na = sgn * (T(p.j, 2) - T(p.i, 2)) / len;
      const double de = aff + na;
      s1 += de;
      s2 += de * de;
      a1 += aff;
      a2 += aff * aff;
      n1 += na;
      n2 += na * na;
      na_all.push_back(na);
      ++cnt;
    }
    Nonaffinity& xi = out.nonaffinity;
    xi.n_pairs = cnt;
    const double mean = s1 / cnt, amean = a1 / cnt, nmean = n1 / cnt;
    xi.mean = mean;
    xi.mean_affine = amean;
    auto sd = [](double m2, double m) { return std::sqrt(std::max(m2 - m * m, 0.0)); };
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double nsd = sd(n2 / cnt, nmean);
    xi.xi = nsd;  // over the imposed strain eps_z = 1
    xi.xi_literal = mean > 0 ? sd(s2 / cnt, mean) / mean : nan;
    xi.xi_affine = amean > 0 ? sd(a2 / cnt, amean) / amean : nan;
    xi.xi_nonaffine = mean > 0 ? nsd / mean : nan;
    std::vector<double> dev2(na_all.size());
    for (std::size_t k = 0; k < na_all.size(); ++k) dev2[k] = (na_all[k] - nmean) * (na_all[k] - nmean);
    std::sort(dev2.begin(), dev2.end(), std::greater<double>());
    const std::size_t top = std::max<std::size_t>(1, (dev2.size() + 99) / 100);
    double total = 0, top_sum = 0;
    for (std::size_t k = 0; k < dev2.size(); ++k) {
      total += dev2[k];
      if (k < top) top_sum += dev2[k];
    }
    xi.max_deviation = dev2.empty() ? 0.0 : std::sqrt(dev2.front());
    xi.top_percent_share = total > 0 ? top_sum / total : 0.0;
  }

  sum.status = LinearResponseStatus::Ok;
  sum.message = sum.brief();
  return out;
}

}  // namespace polyelastic::probe
