#pragma once
// The pair loop: the one place where contact forces are computed. It is a
// template on the contact law (contact_law.hpp), so each scene gets its own
// compiled loop: FrictionlessLinear has no history and no torques,
// FrictionalLinear has both. Shape-pair detection is the free detect()
// overload for the two shapes (detection.hpp); only spheres exist so far.
//
// The loop runs over a half neighbour list, over a range [i0, i1) of particles
// so that threads can share it; every thread writes forces into its own
// buffers f, t (reduced by the engine), and its own accumulator.
#include <cmath>
#include <cstdint>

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
  LawParams law;
};

/// Per-thread sums over the contacts of one force evaluation.
struct PairAccum {
  double stress[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};  ///< sum f (x) l (row-major), before / V
  double sum_fn = 0;       ///< sum of normal forces
  double sum_f = 0;        ///< sum of |f|
  int n_contacts = 0;      ///< overlapping pairs
  int n_sliding = 0;
  double max_overlap = 0;
  void add(const PairAccum& o) {
    for (int k = 0; k < 9; ++k) stress[k] += o.stress[k];
    sum_fn += o.sum_fn;
    sum_f += o.sum_f;
    n_contacts += o.n_contacts;
    n_sliding += o.n_sliding;
    max_overlap = max_overlap > o.max_overlap ? max_overlap : o.max_overlap;
  }
};

/// Sphere pair loop. hist has one entry per list pair (unused for laws
/// without history); f and t are 3n force and torque buffers, added to.
template <class Law>
void sphere_pair_loop(const PairLoopInput& in, int i0, int i1, typename Law::History* hist,
                      double* f, double* t, PairAccum& acc) {
  constexpr bool kRot = Law::kHistory;  // friction is what makes sphere rotations matter
  typename Law::History none{};
  const double* L = in.L;
  for (int i = i0; i < i1; ++i) {
    const V3 xi = V3::load(in.x + 3 * i);
    const V3 vi = V3::load(in.v + 3 * i);
    V3 wi;
    if constexpr (kRot) wi = V3::load(in.w + 3 * i);
    const Sphere si{in.radius[i]};
    const double mi = in.mass[i];
    V3 fi, ti;
    for (int k = in.start[i]; k < in.start[i + 1]; ++k) {
      const int j = in.neighbor[k];
      const V3 l = V3::load(in.x + 3 * j) - xi + in.shift[in.image[k]];
      ContactGeometry g;
      if (!detect(si, Sphere{in.radius[j]}, l, g)) {
        if constexpr (Law::kHistory) hist[k] = typename Law::History{};
        continue;
      }
      V3 vrel = V3::load(in.v + 3 * j) - vi + matvec(L, l);
      if constexpr (kRot) vrel += cross(V3::load(in.w + 3 * j), g.rj) - cross(wi, g.ri);
      const double mj = in.mass[j];
      const ContactKinematics ck{g.n, g.overlap, vrel, std::sqrt(mi * mj / (mi + mj))};
      const ContactResult r = Law::force(ck, in.law, Law::kHistory ? hist[k] : none);
      fi -= r.force;
      double* fj = f + 3 * j;
      fj[0] += r.force.x;
      fj[1] += r.force.y;
      fj[2] += r.force.z;
      if constexpr (kRot) {
        ti -= cross(g.ri, r.force);
        const V3 tj = cross(g.rj, r.force);
        double* tp = t + 3 * j;
        tp[0] += tj.x;
        tp[1] += tj.y;
        tp[2] += tj.z;
        acc.n_sliding += r.sliding;
        acc.sum_f += norm(r.force);
      } else {
        acc.sum_f += r.fn;
      }
      double* s = acc.stress;
      s[0] += r.force.x * l.x; s[1] += r.force.x * l.y; s[2] += r.force.x * l.z;
      s[3] += r.force.y * l.x; s[4] += r.force.y * l.y; s[5] += r.force.y * l.z;
      s[6] += r.force.z * l.x; s[7] += r.force.z * l.y; s[8] += r.force.z * l.z;
      acc.sum_fn += r.fn;
      ++acc.n_contacts;
      if (g.overlap > acc.max_overlap) acc.max_overlap = g.overlap;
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
}

}  // namespace polyelastic::dem
