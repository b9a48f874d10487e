#include "polyelastic/micro/microstructure.hpp"

#include <algorithm>
#include <map>
#include <utility>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "polyelastic/common/error.hpp"

namespace polyelastic {

void MicroOptions::validate() const {
  if (rattler_min_contacts < 0) throw ConfigError("rattler_min_contacts must be >= 0");
  if (!(collinear_tol > 0)) throw ConfigError("collinear_tol must be positive");
  if (!(force_tol >= 0)) throw ConfigError("force_tol must be >= 0");
}

namespace {

double normal_force(const ContactPoint& c) { return c.force.dot(c.normal); }

// Contact type of one pair from the geometry of its points (paper Sect. 2):
// one point = simple; points on a line = double (edge-face); otherwise triple.
PairType classify(const std::vector<const ContactPoint*>& pts, const ContactNetwork& net,
                  double tol) {
  if (pts.size() == 1) return PairType::Simple;
  // Contact point positions relative to the centre of particle i.
  Eigen::MatrixXd X(pts.size(), 3);
  const int i = pts.front()->i;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const ContactPoint& c = *pts[k];
    // Express every point from the same particle (the pair's i) even if the
    // list stores some points with i and j swapped.
    const Eigen::Vector3d r = (c.i == i) ? c.ri : Eigen::Vector3d(c.branch + c.rj);
    X.row(k) = r.transpose();
  }
  const Eigen::RowVector3d mean = X.colwise().mean();
  X.rowwise() -= mean;
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(X);
  const auto sv = svd.singularValues();
  const double scale = tol * net.mean_diameter * std::sqrt(static_cast<double>(pts.size()));
  if (sv.size() < 2 || sv[1] <= scale) {
    // All points within tol of a line (or of one point: a degenerate cluster of
    // coincident sub-element contacts is still one constraint).
    return sv[0] <= scale ? PairType::Simple : PairType::Double;
  }
  return PairType::Triple;
}

// Eq. 8 along the simulation axes: F_1 = F_zz (compression axis), F_2 the
// mean lateral value; this equals the eigenvalue form under TI symmetry.
double eq8_anisotropy(const Eigen::Matrix3d& F) { return 2.5 * (F(2, 2) - 0.5 * (F(0, 0) + F(1, 1))); }

}  // namespace

Microstructure analyze(const ContactNetwork& net, const MicroOptions& opt) {
  opt.validate();
  Microstructure ms;
  const int np = net.n_particles();
  ms.n_particles = np;
  if (static_cast<int>(net.volumes.size()) != np)
    throw ConfigError("contact network: volumes and positions differ in length");

  double vsum = 0;
  for (double v : net.volumes) vsum += v;
  ms.phi = vsum / net.cell.volume();

  // Force-bearing points grouped by particle pair.
  double fmean = 0;
  int nf = 0;
  for (const auto& c : net.points) {
    const double fn = normal_force(c);
    if (fn > 0) {
      fmean += fn;
      ++nf;
    }
  }
  fmean = nf ? fmean / nf : 0.0;
  const double fmin = opt.force_tol * fmean;
  std::map<std::pair<int, int>, std::vector<const ContactPoint*>> grouped;
  for (const auto& c : net.points) {
    if (c.i < 0 || c.j < 0 || c.i >= np || c.j >= np || c.i == c.j)
      throw ConfigError("contact network: contact point with invalid particle indices");
    if (normal_force(c) > fmin) grouped[{std::min(c.i, c.j), std::max(c.i, c.j)}].push_back(&c);
  }

  ms.pairs.reserve(grouped.size());
  for (auto& [key, pts] : grouped) {
    ContactPair p;
    p.i = key.first;
    p.j = key.second;
    p.n_points = static_cast<int>(pts.size());
    p.type = classify(pts, net, opt.collinear_tol);
    Eigen::Vector3d nsum = Eigen::Vector3d::Zero();
    for (const ContactPoint* c : pts) {
      const double fn = normal_force(*c);
      // Normals are oriented from i to j of the point; orient them from the pair's i.
      nsum += fn * (c->i == p.i ? c->normal : Eigen::Vector3d(-c->normal));
      p.normal_force += fn;
    }
    p.normal = nsum.normalized();
    ms.pairs.push_back(p);
    ms.n_points += p.n_points;
  }

  // Rattlers: iterative removal of particles with too few force-bearing
  // neighbours (pairs, not points).
  ms.rattler_min_contacts =
      opt.rattler_min_contacts > 0 ? opt.rattler_min_contacts : (net.frictional ? 2 : 4);
  std::vector<int> degree(np, 0);
  for (const auto& p : ms.pairs) {
    ++degree[p.i];
    ++degree[p.j];
  }
  ms.rattler.assign(np, 0);
  std::vector<std::vector<int>> adj(np);
  for (const auto& p : ms.pairs) {
    adj[p.i].push_back(p.j);
    adj[p.j].push_back(p.i);
  }
  std::vector<int> stack;
  for (int k = 0; k < np; ++k)
    if (degree[k] < ms.rattler_min_contacts) {
      ms.rattler[k] = 1;
      stack.push_back(k);
    }
  while (!stack.empty()) {
    const int k = stack.back();
    stack.pop_back();
    for (int nb : adj[k]) {
      if (ms.rattler[nb]) continue;
      if (--degree[nb] < ms.rattler_min_contacts) {
        ms.rattler[nb] = 1;
        stack.push_back(nb);
      }
    }
  }
  ms.n_rattlers = static_cast<int>(std::count(ms.rattler.begin(), ms.rattler.end(), 1));

  // Z, Z_c (Eq. 12), fabric with weights 1/2/3 (DESIGN.md), <l^2>.
  int pairs_nr = 0, constraints = 0, constraints_nr = 0;
  double wsum = 0, l2 = 0, fsum = 0;
  Eigen::Matrix3d F = Eigen::Matrix3d::Zero(), Ff = Eigen::Matrix3d::Zero();
  std::map<std::pair<int, int>, Eigen::Vector3d> branch_of;
  for (const auto& c : net.points)
    branch_of.emplace(std::make_pair(std::min(c.i, c.j), std::max(c.i, c.j)),
                      c.i < c.j ? c.branch : Eigen::Vector3d(-c.branch));
  for (const auto& p : ms.pairs) {
    const int w = static_cast<int>(p.type);
    switch (p.type) {
      case PairType::Simple: ++ms.n_simple; break;
      case PairType::Double: ++ms.n_double; break;
      case PairType::Triple: ++ms.n_triple; break;
    }
    constraints += w;
    if (!ms.rattler[p.i] && !ms.rattler[p.j]) {
      ++pairs_nr;
      constraints_nr += w;
    }
    F += w * p.normal * p.normal.transpose();
    wsum += w;
    Ff += p.normal_force * p.normal * p.normal.transpose();
    fsum += p.normal_force;
    l2 += branch_of.at({p.i, p.j}).squaredNorm();
  }
  const int np_nr = np - ms.n_rattlers;
  const double npairs = static_cast<double>(ms.pairs.size());
  ms.z = np ? 2.0 * npairs / np : 0.0;
  ms.zc = np ? 2.0 * constraints / np : 0.0;
  ms.z_nonrattler = np_nr ? 2.0 * pairs_nr / np_nr : 0.0;
  ms.zc_nonrattler = np_nr ? 2.0 * constraints_nr / np_nr : 0.0;
  ms.mean_l2 = ms.pairs.empty() ? 0.0 : l2 / npairs;
  if (wsum > 0) {
    ms.fabric = F / wsum;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(ms.fabric);
    ms.fabric_eigenvalues = es.eigenvalues();
    ms.ac = eq8_anisotropy(ms.fabric);
  }
  if (fsum > 0) {
    ms.force_fabric = Ff / fsum;
    ms.af = eq8_anisotropy(ms.force_fabric);
  }
  return ms;
}

Eigen::Matrix3d contact_stress(const ContactNetwork& net) {
  Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
  for (const auto& c : net.points) s += c.force * c.branch.transpose();
  s /= net.cell.volume();
  return 0.5 * (s + s.transpose());
}

}  // namespace polyelastic
