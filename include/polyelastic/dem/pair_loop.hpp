#pragma once
// The pair loop: the one place where contact forces are computed. It is a
// template on the contact law (contact_law.hpp), so each scene gets its own
// compiled loop: FrictionlessLinear has no history and no torques,
// FrictionalLinear has both. Shape-pair detection is the free detect()
// overload for the two shapes (detection.hpp): sphere_pair_loop for spheres,
// polyhedron_pair_loop (below) for sphero-polyhedra, both calling the same
// Law::force per contact point.
//
// The loop runs over a half neighbour list, over a range [i0, i1) of particles
// so that threads can share it; every thread writes forces into its own
// buffers f, t (reduced by the engine), and its own accumulator.
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "polyelastic/dem/contact_law.hpp"
#include "polyelastic/dem/detection.hpp"
#include "polyelastic/dem/vec3.hpp"

namespace polyelastic::dem {

struct PairLoopInput {
  const double* x = nullptr;       ///< positions, 3n
  const double* v = nullptr;       ///< peculiar velocities, 3n
  const double* w = nullptr;       ///< angular velocities, 3n (used with history laws)
  const double* radius = nullptr;
  const double* mass = nullptr;
  const int* start = nullptr;      ///< CSR of the half list
  const int* neighbor = nullptr;
  const std::uint8_t* image = nullptr;
  const V3* shift = nullptr;       ///< 27 lattice shift vectors
  const double* L = nullptr;       ///< velocity gradient, row-major
  double sqrt_meff = 0;            ///< > 0: the same sqrt(m_eff) for every pair (monodisperse)
  LawParams law;
  ContactNormal contact_normal = ContactNormal::PerPoint;  ///< polyhedra (Scene::contact_normal)
  double merge_length = 0;         ///< polyhedra (Scene::merge_length)
};

/// A contact point's share of its spring (ContactGeometry::weight, apply_point_merge):
/// the law's force, normal force included, scaled by it. Its history stays the
/// law's, so a weighted point slides at weight x mu f_n, the Coulomb bound of Eq. 2
/// on its scaled normal force.
inline void weigh(ContactResult& r, double weight) {
  r.force *= weight;
  r.fn *= weight;
}

/// Per-thread sums over the contacts of one force evaluation.
struct PairAccum {
  double stress[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};  ///< sum f (x) l (row-major), before / V
  double sum_fn = 0;       ///< sum of normal forces
  int n_contacts = 0;      ///< overlapping pairs
  int n_sliding = 0;
  double max_overlap = 0;  ///< largest overlap, code length units
  /// Largest overlap relative to the reduced diameter 2 d_i d_j / (d_i + d_j)
  /// of its pair (spheres; polyhedral loops leave it 0: their particles all
  /// have the same size).
  double max_rel_overlap = 0;
  int n_points = 0;        ///< contact points (polyhedral scenes; 0 for spheres: one per contact)
  int cores_intersect = 0; ///< polyhedron pairs whose cores overlap (the run must fail)
  int bad_i = -1, bad_j = -1;  ///< one such pair
  void add(const PairAccum& o) {
    n_points += o.n_points;
    cores_intersect += o.cores_intersect;
    if (bad_i < 0) bad_i = o.bad_i, bad_j = o.bad_j;
    for (int k = 0; k < 9; ++k) stress[k] += o.stress[k];
    sum_fn += o.sum_fn;
    n_contacts += o.n_contacts;
    n_sliding += o.n_sliding;
    max_overlap = max_overlap > o.max_overlap ? max_overlap : o.max_overlap;
    max_rel_overlap = max_rel_overlap > o.max_rel_overlap ? max_rel_overlap : o.max_rel_overlap;
  }
};

/// Sphere pair loop. hist has one entry per list pair (unused for laws
/// without history); f and t are 3n force and torque buffers, added to.
/// Everything the loop reads is copied into restrict-qualified locals and the
/// sums are kept in registers: the force stores would otherwise force the
/// compiler to reload every input after each contact (possible aliasing).
///
/// kDiag: also accumulate the stress and contact counts into acc (the engine
/// asks for them on the last step of each run() only); the largest overlap,
/// absolute and relative to the pair's reduced diameter, is always
/// tracked, for the blow-up check of every step.
template <class Law, bool kDiag = true>
void sphere_pair_loop(const PairLoopInput& in, int i0, int i1, typename Law::History* hist,
                      double* __restrict__ f, double* __restrict__ t, PairAccum& acc) {
  constexpr bool kRot = Law::kHistory;  // friction is what makes sphere rotations matter
  typename Law::History none{};
  const double* __restrict__ x = in.x;
  const double* __restrict__ v = in.v;
  const double* __restrict__ w = in.w;
  const double* __restrict__ radius = in.radius;
  const double* __restrict__ mass = in.mass;
  const int* __restrict__ start = in.start;
  const int* __restrict__ neighbor = in.neighbor;
  const std::uint8_t* __restrict__ image = in.image;
  const V3* __restrict__ shift = in.shift;
  double L[9];
  for (int k = 0; k < 9; ++k) L[k] = in.L[k];
  const LawParams law = in.law;
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0, s4 = 0, s5 = 0, s6 = 0, s7 = 0, s8 = 0;
  double sum_fn = 0, max_overlap = acc.max_overlap, max_rel = acc.max_rel_overlap;
  int n_contacts = 0, n_sliding = 0;
  for (int i = i0; i < i1; ++i) {
    const V3 xi = V3::load(x + 3 * i);
    const V3 vi = V3::load(v + 3 * i);
    V3 wi;
    if constexpr (kRot) wi = V3::load(w + 3 * i);
    const Sphere si{radius[i]};
    const double mi = mass[i];
    V3 fi, ti;
    const int kend = start[i + 1];
    for (int k = start[i]; k < kend; ++k) {
      const int j = neighbor[k];
      const V3 l = V3::load(x + 3 * j) - xi + shift[image[k]];
      ContactGeometry g;
      if (!detect(si, Sphere{radius[j]}, l, g)) {
        if constexpr (Law::kHistory) hist[k] = typename Law::History{};
        continue;
      }
      V3 vrel = V3::load(v + 3 * j) - vi + matvec(L, l);
      // Sphere lever arms lie along the normal, r_i = a_i n and r_j = -a_j n,
      // so w_j x r_j - w_i x r_i = -(a_j w_j + a_i w_i) x n: one cross product.
      const double ai = si.radius - 0.5 * g.overlap, aj = radius[j] - 0.5 * g.overlap;
      if constexpr (kRot) vrel -= cross(aj * V3::load(w + 3 * j) + ai * wi, g.n);
      double sqrt_meff = in.sqrt_meff;
      if (!(sqrt_meff > 0)) {
        const double mj = mass[j];
        sqrt_meff = std::sqrt(mi * mj / (mi + mj));
      }
      const ContactKinematics ck{g.n, g.overlap, vrel, sqrt_meff};
      const ContactResult r = Law::force(ck, law, Law::kHistory ? hist[k] : none);
      fi -= r.force;
      double* fj = f + 3 * j;
      fj[0] += r.force.x;
      fj[1] += r.force.y;
      fj[2] += r.force.z;
      if constexpr (kRot) {
        // Torques r_i x (-f) and r_j x f, both -(a n x f).
        const V3 nf = cross(g.n, r.force);
        ti -= ai * nf;
        const V3 tj = -aj * nf;
        double* tp = t + 3 * j;
        tp[0] += tj.x;
        tp[1] += tj.y;
        tp[2] += tj.z;
        if constexpr (kDiag) n_sliding += r.sliding;
      }
      if constexpr (kDiag) {
        s0 += r.force.x * l.x; s1 += r.force.x * l.y; s2 += r.force.x * l.z;
        s3 += r.force.y * l.x; s4 += r.force.y * l.y; s5 += r.force.y * l.z;
        s6 += r.force.z * l.x; s7 += r.force.z * l.y; s8 += r.force.z * l.z;
        sum_fn += r.fn;
        ++n_contacts;
      }
      // Blow-up guard, every step: the overlap over the pair's reduced
      // diameter 2 d_i d_j / (d_i + d_j) = 4 R* (the contact's strain delta/R*
      // up to the factor 4). The division is only taken on a new maximum.
      max_overlap = g.overlap > max_overlap ? g.overlap : max_overlap;
      const double rsum = si.radius + radius[j], r4 = 4 * si.radius * radius[j];
      if (g.overlap * rsum > max_rel * r4) max_rel = g.overlap * rsum / r4;
    }
    double* fp = f + 3 * i;
    fp[0] += fi.x;
    fp[1] += fi.y;
    fp[2] += fi.z;
    if constexpr (kRot) {
      double* tp = t + 3 * i;
      tp[0] += ti.x;
      tp[1] += ti.y;
      tp[2] += ti.z;
    }
  }
  acc.max_overlap = max_overlap;
  acc.max_rel_overlap = max_rel;
  if constexpr (!kDiag) return;
  const double s[9] = {s0, s1, s2, s3, s4, s5, s6, s7, s8};
  for (int k = 0; k < 9; ++k) acc.stress[k] += s[k];
  acc.sum_fn += sum_fn;
  acc.n_contacts += n_contacts;
  acc.n_sliding += n_sliding;
}

/// Tangential history of one contact point of a polyhedron pair (Rockable-style
/// persistent per-pair list): keyed by FeaturePair::key() (i = A, j = B, i < j).
struct PointHistory {
  std::uint64_t key = 0;
  V3 xi;   ///< xi of Eq. 2 (j relative to i)
  V3 r;    ///< contact point relative to the centre of i at the last evaluation (world)
};

/// What the engine keeps per neighbour pair of a polyhedral scene.
struct PolyPairState {
  SeparationCache cache;
  std::vector<PointHistory> points;  ///< frictional scenes only
};

/// Hands the histories of the pair's previous points to its current points:
/// the same feature key keeps its history; a point whose key is new (a vertex
/// slid off a face over its edge, a vertex-face became an edge-edge, ...)
/// takes the history of the nearest previous point whose key has gone, so that
/// a sub-element change does not reset the spring; other new points start at
/// zero. Writes the matched histories into xi (one per point of g).
inline void match_histories(const std::vector<PointHistory>& old, const ContactGeometry* g, int m,
                            V3* xi, char* claimed) {
  const int no = static_cast<int>(old.size());
  for (int a = 0; a < no; ++a) claimed[a] = 0;
  int unmatched = 0;
  for (int c = 0; c < m; ++c) {
    xi[c] = V3{};
    int hit = -1;
    for (int a = 0; a < no && hit < 0; ++a)
      if (old[a].key == g[c].feature) hit = a;
    if (hit >= 0) {
      xi[c] = old[hit].xi;
      claimed[hit] = 1;
    } else {
      ++unmatched;
    }
  }
  if (unmatched == 0) return;
  for (int c = 0; c < m; ++c) {
    bool has = false;
    for (int a = 0; a < no && !has; ++a) has = old[a].key == g[c].feature;
    if (has) continue;
    int best = -1;
    double bd = INFINITY;
    for (int a = 0; a < no; ++a) {
      if (claimed[a]) continue;
      // An unknown position (record read from a snapshot) counts as nearest.
      const double d2 = std::isfinite(old[a].r.x) ? norm2(old[a].r - g[c].ri) : 0.0;
      if (d2 < bd) bd = d2, best = a;
    }
    if (best >= 0) {
      xi[c] = old[best].xi;
      claimed[best] = 1;
    }
  }
}

/// Polyhedral pair loop: the same contact-law kernels (Law::force, Eqs. 1-2)
/// applied to every contact point of every sphero-polyhedron pair, with the
/// lever arms of each point in the relative velocity and the torques. One
/// shape per scene. q: orientations (4n, w x y z). state: one entry per list
/// pair. Torques are always accumulated (normal forces off the centre line
/// turn polyhedra even without friction).
///
/// History rotation: the law projects xi onto the current contact plane (which
/// follows a tilt of the normal); here xi is first rotated about the normal by
/// the mean spin of the two particles about it, dt (w_i + w_j).n / 2 (exact
/// Rodrigues rotation, norm-preserving), so that a rigidly rotating pair
/// carries its spring along instead of leaving it fixed in space.
template <class Law, bool kDiag = true>
void polyhedron_pair_loop(const PairLoopInput& in, const double* q, const SpheroPolyhedron& shape,
                          int i0, int i1, PolyPairState* state, double* __restrict__ f,
                          double* __restrict__ t, PairAccum& acc) {
  thread_local std::vector<ContactGeometry> pts;
  thread_local std::vector<PointHistory> next;
  thread_local std::vector<V3> xis;
  thread_local std::vector<char> claimed;
  double L[9];
  for (int k = 0; k < 9; ++k) L[k] = in.L[k];
  const LawParams law = in.law;
  PairAccum a;
  a.max_overlap = acc.max_overlap;
  for (int i = i0; i < i1; ++i) {
    const V3 xi = V3::load(in.x + 3 * i);
    const V3 vi = V3::load(in.v + 3 * i);
    const V3 wi = V3::load(in.w + 3 * i);
    Pose pi;
    pi.orientation = Eigen::Quaterniond(q[4 * i], q[4 * i + 1], q[4 * i + 2], q[4 * i + 3]);
    const double mi = in.mass[i];
    V3 fi, ti;
    for (int k = in.start[i]; k < in.start[i + 1]; ++k) {
      const int j = in.neighbor[k];
      const V3 l = V3::load(in.x + 3 * j) - xi + in.shift[in.image[k]];
      Pose pj;
      pj.position = Eigen::Vector3d(l.x, l.y, l.z);
      pj.orientation = Eigen::Quaterniond(q[4 * j], q[4 * j + 1], q[4 * j + 2], q[4 * j + 3]);
      pts.clear();
      const ContactSummary cs =
          detect(shape, pi, shape, pj, pts, &state[k].cache, in.contact_normal, in.merge_length);
      if (cs.cores_intersect) {
        if (a.bad_i < 0) a.bad_i = i, a.bad_j = j;
        ++a.cores_intersect;
      }
      const int m = static_cast<int>(pts.size());
      if (m == 0) {
        if constexpr (Law::kHistory) state[k].points.clear();
        continue;
      }
      if constexpr (Law::kHistory) {
        xis.resize(m);
        claimed.resize(state[k].points.size() + 1);
        match_histories(state[k].points, pts.data(), m, xis.data(), claimed.data());
        next.resize(m);
      }
      const V3 vj = V3::load(in.v + 3 * j), wj = V3::load(in.w + 3 * j);
      double sqrt_meff = in.sqrt_meff;
      if (!(sqrt_meff > 0)) {
        const double mj = in.mass[j];
        sqrt_meff = std::sqrt(mi * mj / (mi + mj));
      }
      const V3 vaff = vj - vi + matvec(L, l);
      const V3 wsum = 0.5 * (wi + wj);
      V3 fj, tj;
      for (int c = 0; c < m; ++c) {
        const ContactGeometry& g = pts[c];
        const V3 vrel = vaff + cross(wj, g.rj) - cross(wi, g.ri);
        typename Law::History none{};
        typename Law::History* h = &none;
        if constexpr (Law::kHistory) {
          h = &xis[c];
          const double ang = law.dt * dot(wsum, g.n);
          if (ang != 0 && norm2(*h) > 0) {
            // Rodrigues about the unit normal.
            const double cs_ = std::cos(ang), sn = std::sin(ang);
            const V3 x0 = *h;
            *h = cs_ * x0 + sn * cross(g.n, x0) + (1 - cs_) * dot(g.n, x0) * g.n;
          }
        }
        ContactResult r = Law::force({g.n, g.overlap, vrel, sqrt_meff}, law, *h);
        weigh(r, g.weight);
        fi -= r.force;
        fj += r.force;
        ti -= cross(g.ri, r.force);
        tj += cross(g.rj, r.force);
        if constexpr (Law::kHistory) {
          next[c] = PointHistory{g.feature, *h, g.ri};
          if constexpr (kDiag) a.n_sliding += r.sliding;
        }
        if constexpr (kDiag) {
          a.stress[0] += r.force.x * l.x; a.stress[1] += r.force.x * l.y; a.stress[2] += r.force.x * l.z;
          a.stress[3] += r.force.y * l.x; a.stress[4] += r.force.y * l.y; a.stress[5] += r.force.y * l.z;
          a.stress[6] += r.force.z * l.x; a.stress[7] += r.force.z * l.y; a.stress[8] += r.force.z * l.z;
          a.sum_fn += r.fn;
          ++a.n_points;
        }
        a.max_overlap = g.overlap > a.max_overlap ? g.overlap : a.max_overlap;
      }
      if constexpr (Law::kHistory) state[k].points.assign(next.begin(), next.begin() + m);
      if constexpr (kDiag) ++a.n_contacts;
      double* fp = f + 3 * j;
      fp[0] += fj.x; fp[1] += fj.y; fp[2] += fj.z;
      double* tp = t + 3 * j;
      tp[0] += tj.x; tp[1] += tj.y; tp[2] += tj.z;
    }
    double* fp = f + 3 * i;
    fp[0] += fi.x; fp[1] += fi.y; fp[2] += fi.z;
    double* tp = t + 3 * i;
    tp[0] += ti.x; tp[1] += ti.y; tp[2] += ti.z;
  }
  acc.max_overlap = a.max_overlap;
  acc.cores_intersect += a.cores_intersect;
  if (acc.bad_i < 0) acc.bad_i = a.bad_i, acc.bad_j = a.bad_j;
  if constexpr (!kDiag) return;
  for (int k = 0; k < 9; ++k) acc.stress[k] += a.stress[k];
  acc.sum_fn += a.sum_fn;
  acc.n_contacts += a.n_contacts;
  acc.n_sliding += a.n_sliding;
  acc.n_points += a.n_points;
}

}  // namespace polyelastic::dem
