// Build (from the repository root, after building build-cc):
//   g++ -O2 -std=c++17 -Iinclude -isystem /usr/include/eigen3 scripts/diag/floppy_modes.cpp \
//     build-cc/src/{dem/libpolyelastic_dem,probe/libpolyelastic_probe,io/libpolyelastic_io,micro/libpolyelastic_micro,geometry/libpolyelastic_geometry,elasticity/libpolyelastic_elasticity,common/libpolyelastic_common}.a -fopenmp -o /tmp/floppy
// Diagnostic (not part of the build; findings in docs/relaxation.md,
// "Polyhedra"): is a frictionless polyhedral packing with Z_c below 12
// hypostatic, i.e. does its contact network leave zero-energy motions that
// the constraint count of Eq. 12 predicts?
//
// For every contact point c (overlap > 0) the normal relative displacement is
//     g_c . q = n.(u_j - u_i) + (r_j x n).theta_j - (r_i x n).theta_i ,
// so the first-order rigidity of the frictionless network is the rank of the
// compatibility matrix G (one row per point, 6 N columns). Maxwell-Calladine:
//     zero modes - states of self-stress = 6 N - rank-sum,
// and zero modes = 6 N - rank(G). The trivial zero modes are the 3 global
// translations (periodic cell) and 6 per particle without any contact. Every
// other zero mode is a floppy mechanism of the network: it costs no elastic
// energy to first order and only the prestress (geometric) stiffness, of
// relative order p/E*, can hold it. Printed: the rank of each pair's rows
// (1, 2, 3 for simple, double, triple), rank(G), the zero modes beyond the
// trivial ones, and the states of self-stress.
//
// Also printed: Z_c over the particles kept by a constraint-based rattler
// rule (a particle with fewer than 7 = 6 + 1 constraints carries no load in a
// frictionless packing: removed iteratively, like the d + 1 rule of spheres).
#include <cstdio>
#include <cstdlib>
#include <map>
#include <vector>

#include <Eigen/Dense>

#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/micro/microstructure.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: floppy SNAPSHOT [rank_tol=1e-9] [pair_tol=1e-2] [pair_normals=0: 1 = one normal per pair, whatever the snapshot says]\n");
    return 2;
  }
  const double rank_tol = argc > 2 ? std::atof(argv[2]) : 1e-9;
  // A pair's rows: singular values below pair_tol x its largest are not counted as
  // constraints (the normals of the points of one face-face contact differ by the
  // small tilt of the faces, which gives tiny extra singular values).
  const double pair_tol = argc > 3 ? std::atof(argv[3]) : 1e-2;
  const Snapshot snap = read_snapshot(argv[1]);
  const Scene& sc = snap.scene;
  if (!sc.polyhedral()) return 2;
  // The engine's own frozen network: the points its forces and the linear
  // response use (dt only has to pass the engine's check; nothing is run).
  EngineOptions eo;
  eo.dt_fraction = 0.5 * polyhedron_dt_limit_tau(sc.shape, sc.rounding, eo);
  const Engine eng(snap.scene, eo);
  ContactNetwork net = eng.contact_network();
  net.frictional = false;
  const int n = net.n_particles();
  const Microstructure m = analyze(net);
  const int np = static_cast<int>(net.points.size());
  // Optional: give every point of a pair the pair's overlap-weighted mean normal
  // (one normal per contact, as for sharp faces), to see which constraints the
  // per-point normals of the rounded model add.
  if (argc > 4 && std::atoi(argv[4]) == 1) {
    std::map<std::pair<int, int>, Eigen::Vector3d> mean_n;
    for (const ContactPoint& p : net.points) {
      auto key = std::make_pair(std::min(p.i, p.j), std::max(p.i, p.j));
      const double sgn = p.i < p.j ? 1.0 : -1.0;
      auto [it, ins] = mean_n.try_emplace(key, Eigen::Vector3d::Zero());
      it->second += sgn * p.overlap * p.normal;
    }
    for (ContactPoint& p : net.points) {
      auto key = std::make_pair(std::min(p.i, p.j), std::max(p.i, p.j));
      const double sgn = p.i < p.j ? 1.0 : -1.0;
      p.normal = sgn * mean_n[key].normalized();
    }
    std::printf("pair normals: every point carries its pair's overlap-weighted mean normal\n");
  }

  // Rows of G, scaled by a length so that translations and rotations weigh alike.
  const double a = 0.5;  // ~ d/2
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(np, 6 * n);
  std::map<std::pair<int, int>, std::vector<int>> rows_of_pair;
  for (int c = 0; c < np; ++c) {
    const ContactPoint& p = net.points[c];
    const Eigen::Vector3d& nn = p.normal;
    G.block<1, 3>(c, 6 * p.j) += nn.transpose();
    G.block<1, 3>(c, 6 * p.i) -= nn.transpose();
    G.block<1, 3>(c, 6 * p.j + 3) += p.rj.cross(nn).transpose() / a;
    G.block<1, 3>(c, 6 * p.i + 3) -= p.ri.cross(nn).transpose() / a;
    rows_of_pair[{std::min(p.i, p.j), std::max(p.i, p.j)}].push_back(c);
  }
  // Constraint count per pair from the rank of its rows (the classification of Eq. 12).
  int rank_hist[7] = {0, 0, 0, 0, 0, 0, 0};
  long rank_sum = 0;
  std::vector<int> constraints(n, 0);
  std::map<std::pair<int, int>, int> rank_of_pair;  // reused by the rattler rule below
  for (const auto& [pr, rows] : rows_of_pair) {
    Eigen::MatrixXd Gp(rows.size(), 12);
    for (size_t k = 0; k < rows.size(); ++k) {
      Gp.block(k, 0, 1, 6) = G.block(rows[k], 6 * pr.first, 1, 6);
      Gp.block(k, 6, 1, 6) = G.block(rows[k], 6 * pr.second, 1, 6);
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(Gp);
    const auto s = svd.singularValues();
    int r = 0;
    for (int k = 0; k < s.size(); ++k)
      if (s(k) > pair_tol * s(0)) ++r;
    rank_of_pair[pr] = r;
    rank_hist[std::min(r, 6)]++;
    rank_sum += r;
    constraints[pr.first] += r;
    constraints[pr.second] += r;
  }
  int isolated = 0;
  for (int i = 0; i < n; ++i)
    if (constraints[i] == 0) ++isolated;

  Eigen::BDCSVD<Eigen::MatrixXd> svd(G);
  const Eigen::VectorXd s = svd.singularValues();
  int rank = 0;
  for (int k = 0; k < s.size(); ++k)
    if (s(k) > rank_tol * s(0)) ++rank;
  const int zero_modes = 6 * n - rank;
  std::printf("singular values of G below t x sigma_max (of %d):", static_cast<int>(s.size()));
  for (double t : {1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8}) {
    int c = 0;
    for (int k = 0; k < s.size(); ++k)
      if (s(k) < t * s(0)) ++c;
    std::printf("  %.0e: %d", t, c);
  }
  std::printf("\n");
  const int trivial = 3 + 6 * isolated;
  const long self_stress = rank_sum - rank;

  // Constraint-based rattler rule: fewer than 7 constraints, removed iteratively.
  std::vector<char> rat(n, 0);
  std::vector<int> cons = constraints;
  bool changed = true;
  while (changed) {
    changed = false;
    for (int i = 0; i < n; ++i)
      if (!rat[i] && cons[i] < 7) {
        rat[i] = 1;
        changed = true;
        for (const auto& [pr, r] : rank_of_pair) {
          if (pr.first != i && pr.second != i) continue;
          const int other = pr.first == i ? pr.second : pr.first;
          if (rat[other]) continue;
          cons[other] -= r;
        }
      }
  }
  long cons_kept = 0;
  int kept = 0;
  for (int i = 0; i < n; ++i)
    if (!rat[i]) {
      ++kept;
      cons_kept += cons[i];
    }

  std::printf("%s: N %d, r_s %g, %d points, %zu pairs\n", argv[1], n, sc.rounding, np, rows_of_pair.size());
  std::printf("pair ranks (tol %.0e): 1 %d, 2 %d, 3 %d, 4 %d, 5 %d, 6 %d (Eq. 12 classes: simple %d double %d triple %d)\n",
              pair_tol, rank_hist[1], rank_hist[2], rank_hist[3], rank_hist[4], rank_hist[5], rank_hist[6], m.n_simple,
              m.n_double, m.n_triple);
  std::printf("Z_c all %.4f, non-rattler (4-neighbour rule, %d rattlers) %.4f\n", m.zc, m.n_rattlers,
              m.zc_nonrattler);
  std::printf("Z_c over particles with >= 7 constraints (iterative, %d removed): %.4f\n", n - kept,
              kept ? double(cons_kept) / kept : 0.0);
  std::printf("rank(G) %d of 6N = %d (tol %.0e; sigma_max %.3g, smallest kept %.3g, next %.3g)\n", rank, 6 * n,
              rank_tol, s(0), rank > 0 ? s(rank - 1) : 0.0, rank < s.size() ? s(rank) : 0.0);
  std::printf("zero modes %d = trivial %d (3 translations + 6 x %d isolated) + floppy %d; sum of pair ranks - rank(G) "
              "= %ld (the states of self-stress if >= 0; negative: G has more rank than the pair ranks at pair_tol count)\n",
              zero_modes, trivial, isolated, zero_modes - trivial, self_stress);
  std::printf("Maxwell: 6N - sum of pair ranks = %ld (= zero modes - self-stress states = %ld)\n",
              6L * n - rank_sum, static_cast<long>(zero_modes) - self_stress);
  return 0;
}
