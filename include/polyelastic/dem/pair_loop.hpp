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
  double sqrt_meff = 0;            ///< > 0: the same sqrt(m_eff) for every pair (monodisperse)
  LawParams law;
};

/// Per-thread sums over the contacts of one force evaluation.
struct PairAccum {
  double stress[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};  ///< sum f (x) l (row-major), before / V
  double sum_fn = 0;       ///< sum of normal forces
  int n_contacts = 0;      ///< overlapping pairs
  int n_sliding = 0;
  double max_overlap = 0;
  void add(const PairAccum& o) {
    for (int k = 0; k < 9; ++k) stress[k] += o.stress[k];
    sum_fn += o.sum_fn;
    n_contacts += o.n_contacts;
    n_sliding += o.n_sliding;
    max_overlap = max_overlap > o.max_overlap ? max_overlap : o.max_overlap;
  }
};

/// Sphere pair loop. hist has one entry per list pair (unused for laws
/// without history); f and t are 3n force and torque buffers, added to.
/// Everything the loop reads is copied into restrict-qualified locals and the
/// sums are kept in registers: the force stores would otherwise force the
/// compiler to reload every input after each contact (possible aliasing).
///
/// kDiag: also accumulate the stress and contact counts into acc (the engine
/// asks for them on the last step of each run() only); the largest overlap is
/// always tracked, for the blow-up check of every step.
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
  double sum_fn = 0, max_overlap = acc.max_overlap;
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
      max_overlap = g.overlap > max_overlap ? g.overlap : max_overlap;  // blow-up guard, every step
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
  if constexpr (!kDiag) return;
  const double s[9] = {s0, s1, s2, s3, s4, s5, s6, s7, s8};
  for (int k = 0; k < 9; ++k) acc.stress[k] += s[k];
  acc.sum_fn += sum_fn;
  acc.n_contacts += n_contacts;
  acc.n_sliding += n_sliding;
}

}  // namespace polyelastic::dem
