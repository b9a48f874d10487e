// Build (from the worktree root, after building build-tests):
//   g++ -O2 -std=c++17 -Iinclude -isystem /usr/include/eigen3 scripts/diag/unbalanced.cpp \
//     build-tests/src/{dem/libpolyelastic_dem,micro/libpolyelastic_micro,geometry/libpolyelastic_geometry,elasticity/libpolyelastic_elasticity,common/libpolyelastic_common}.a -fopenmp -o /tmp/unbalanced
//   /tmp/unbalanced SNAPSHOT_OR_CHECKPOINT
// Findings: docs/relaxation.md ("Seed 2 at N = 1000").
// Diagnostic (not part of the build): where the unbalanced force and torque of a
// near-static frictionless polyhedral packing sit. Per particle, |F_i| / <f_n> and
// |T_i| / (<f_n> d/2) from the contact network, and the kinetic energy; the share of
// the top 1 % and 10 % of particles, and the eight largest with their contact
// pairs and points. One flickering pair shows as one or two particles carrying
// most of the sum; a creep along soft modes as a spread over the packing.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <vector>
#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/snapshot.hpp"
using namespace polyelastic;
using namespace polyelastic::dem;
int main(int argc, char** argv) {
  Snapshot snap = read_snapshot(argv[1]);
  Scene s = snap.scene;
  s.velocity_gradient.setZero();
  EngineOptions o;
  o.mu = 0; o.restitution = 0.5; o.drag = 1.0;

  o.threads = 1;
  Engine e(s, o);
  std::printf("unbalanced force %.3e torque %.3e  p %.4e\n", e.unbalanced_force_ratio(), e.unbalanced_torque_ratio(), e.pressure()/e.estar());
  const ContactNetwork net = e.contact_network();
  const int n = net.n_particles();
  std::vector<Eigen::Vector3d> F(n, Eigen::Vector3d::Zero()), T(n, Eigen::Vector3d::Zero());
  std::vector<int> npts(n, 0);
  std::map<std::pair<int,int>, int> pairs;
  double fsum = 0;
  for (const auto& c : net.points) {
    F[c.j] += c.force; F[c.i] -= c.force;
    T[c.j] += c.rj.cross(c.force); T[c.i] -= c.ri.cross(c.force);
    npts[c.i]++; npts[c.j]++;
    pairs[{std::min(c.i,c.j), std::max(c.i,c.j)}]++;
    fsum += std::abs(c.force.dot(c.normal));
  }
  const double fmean = fsum / net.points.size();
  std::vector<int> npair(n, 0);
  for (auto& [k, v] : pairs) { npair[k.first]++; npair[k.second]++; }
  std::vector<double> uf(n), ut(n), ke(n);
  double d = net.mean_diameter;
  for (int i = 0; i < n; ++i) { uf[i] = F[i].norm() / fmean; ut[i] = T[i].norm() / (fmean * d / 2); }
  // velocity of each particle
  const auto& P = e.scene().particles;
  for (int i = 0; i < n; ++i) ke[i] = 0.5 * P.mass[i] * (P.v[3*i]*P.v[3*i]+P.v[3*i+1]*P.v[3*i+1]+P.v[3*i+2]*P.v[3*i+2]);
  auto report = [&](const char* name, std::vector<double> v) {
    std::vector<int> idx(n); for (int i = 0; i < n; ++i) idx[i] = i;
    std::sort(idx.begin(), idx.end(), [&](int a, int b){ return v[a] > v[b]; });
    double tot = 0; for (double x : v) tot += x;
    double top1 = 0, top10 = 0;
    for (int k = 0; k < n; ++k) { if (k < n/100) top1 += v[idx[k]]; if (k < n/10) top10 += v[idx[k]]; }
    std::printf("%s: mean %.3e  share of top 1%% %.2f, top 10%% %.2f\n", name, tot / n, top1 / tot, top10 / tot);
    for (int k = 0; k < 8; ++k) { int i = idx[k]; std::printf("   particle %4d  %.3e  (force %.3e torque %.3e ke %.3e)  pairs %d points %d\n", i, v[i], uf[i], ut[i], ke[i], npair[i], npts[i]); }
  };
  report("|F_i|/<f>", uf);
  report("|T_i|/(<f> d/2)", ut);
  report("kinetic energy", ke);
}
