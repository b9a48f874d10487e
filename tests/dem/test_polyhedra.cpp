// Polyhedral scenes of the DEM engine (issue 5): contact types of exact
// analytic configurations, forces against the contact sum, history under
// rigid rotation, energy conservation, torque-free rotation, snapshots.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <fstream>
#include <map>
#include <string>
#include <tuple>
#include <unistd.h>

#include <Eigen/Geometry>

#include "support/tumbling.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/engine.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/geometry/polyhedron_contact.hpp"
#include "polyelastic/micro/microstructure.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

namespace {

constexpr double kRs = 0.02;

// Half width of the sphero-cube (core half width + r_s), d = 1.
double cube_half_core() {
  const SpheroPolyhedron sp = scene_polyhedron("cube", kRs);
  double h = 0;
  for (const auto& v : sp.core.vertices()) h = std::max(h, v.x());
  return h;
}

Scene pair_scene(const std::string& shape, const Eigen::Vector3d& xa, const Eigen::Quaterniond& qa,
                 const Eigen::Vector3d& xb, const Eigen::Quaterniond& qb, double cell = 8.0) {
  Scene s;
  s.shape = shape;
  s.rounding = kRs;
  s.cell = PeriodicCell::cubic(cell);
  s.particles.add(xa, 0.5, 1.0);
  s.particles.add(xb, 0.5, 1.0);
  for (const auto& q : {qa, qb}) {
    s.particles.q.push_back(q.w());
    s.particles.q.push_back(q.x());
    s.particles.q.push_back(q.y());
    s.particles.q.push_back(q.z());
  }
  return s;
}

EngineOptions static_options(double mu = 0) {
  EngineOptions o;
  o.mu = mu;
  o.restitution = 1.0;  // no dashpot: the forces at rest are the springs only
  o.dt_fraction = 0.02;
  return o;
}

Eigen::Quaterniond about(const Eigen::Vector3d& axis, double angle) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis.normalized()));
}

struct PairResult {
  Microstructure micro;
  ContactNetwork net;
  Eigen::Vector3d fb, ta, tb;  // force on B, torques on A and B
};

PairResult evaluate(const Scene& s, double mu = 0) {
  Engine e(s, static_options(mu));
  PairResult r;
  r.net = e.contact_network();
  r.micro = analyze(r.net);
  const Scene out = e.scene();
  r.fb = Eigen::Vector3d(out.force[3], out.force[4], out.force[5]);
  r.ta = Eigen::Vector3d(out.torque[0], out.torque[1], out.torque[2]);
  r.tb = Eigen::Vector3d(out.torque[3], out.torque[4], out.torque[5]);
  return r;
}

}  // namespace

TEST(PolyhedralEngine, CubesFaceToFaceGiveOneTripleContactWithTheContactSumForceAndNoTorque) {
  const double h = cube_half_core(), delta = 1e-3;
  const Eigen::Vector3d xa(4, 4, 4), xb = xa + Eigen::Vector3d(2 * (h + kRs) - delta, 0, 0);
  const PairResult r = evaluate(pair_scene("cube", xa, Eigen::Quaterniond::Identity(), xb,
                                           Eigen::Quaterniond::Identity()));
  ASSERT_EQ(r.net.points.size(), 4u);
  EXPECT_EQ(r.micro.n_triple, 1);
  EXPECT_EQ(r.micro.n_double + r.micro.n_simple, 0);
  // Four points of overlap delta: the contact sum is 4 k_n delta along x.
  EXPECT_NEAR(r.fb.x(), 4 * delta, 1e-12);
  EXPECT_NEAR(r.fb.y(), 0, 1e-12);
  EXPECT_NEAR(r.fb.z(), 0, 1e-12);
  for (const auto& p : r.net.points) EXPECT_NEAR(p.overlap, delta, 1e-12);
  EXPECT_LT(r.ta.norm(), 1e-13);
  EXPECT_LT(r.tb.norm(), 1e-13);
  // Eq. 12: one triple contact between 2 particles -> Z_c = 2 x 3 / 2.
  EXPECT_NEAR(r.micro.zc, 3.0, 1e-12);
}

TEST(PolyhedralEngine, MergedPointsShareTheirSpringInForceEnergyNetworkAndSnapshot) {
  // Cubes face to face along x, B shifted sideways by nearly a face width: the
  // faces overlap in a strip 0.01 d wide, whose four corners lie in two pairs
  // 0.01 d apart. Each pair is a vertex of B on A's face (vertex-face) and the
  // crossing of that vertex's edge with A's edge (edge-edge, 0.01 from the
  // vertex: its margin). Merged within 0.05 d, with one overlap, the weights of
  // apply_point_merge are w_vf = 1 / (1 + g K) and w_ee = g / (g + K), with
  // K = (1 - s^2)^2 and g = s^2 (3 - 2 s) at s = 0.01 / 0.05, in the force, the
  // torques, the elastic energy and the network's stiffness; the snapshot keeps
  // the length.
  const double h = cube_half_core(), delta = 1e-3, strip = 0.01;
  const Eigen::Vector3d xa(4, 4, 4), xb = xa + Eigen::Vector3d(2 * (h + kRs) - delta, 2 * h - strip, 0.3);
  Scene s = pair_scene("cube", xa, Eigen::Quaterniond::Identity(), xb, Eigen::Quaterniond::Identity());
  const PairResult raw = evaluate(s);
  ASSERT_EQ(raw.net.points.size(), 4u);
  s.merge_length = 0.05;
  const PairResult m = evaluate(s);
  ASSERT_EQ(m.net.points.size(), 4u);
  const double x = strip / 0.05, k = std::pow(1 - x * x, 2), g = x * x * (3 - 2 * x);
  const double w_vf = 1 / (1 + g * k), w_ee = g / (g + k);
  EXPECT_NEAR(raw.fb.x(), 4 * delta, 1e-12);
  EXPECT_NEAR(m.fb.x(), 2 * (w_vf + w_ee) * delta, 1e-12);
  std::vector<double> kn;
  for (const auto& p : m.net.points) kn.push_back(p.kn);
  std::sort(kn.begin(), kn.end());
  EXPECT_NEAR(kn[0], w_ee, 1e-12);
  EXPECT_NEAR(kn[1], w_ee, 1e-12);
  EXPECT_NEAR(kn[2], w_vf, 1e-12);
  EXPECT_NEAR(kn[3], w_vf, 1e-12);
  // The torque on A is the network's points' weighted lever sum, as without merging.
  auto lever_sum = [&](const ContactNetwork& n) {
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    for (const auto& p : n.points) t -= p.ri.cross(p.kn * p.overlap * p.normal);
    return t;
  };
  EXPECT_LT((raw.ta - lever_sum(raw.net)).norm(), 1e-13);
  EXPECT_LT((m.ta - lever_sum(m.net)).norm(), 1e-13);
  EXPECT_GT((m.ta - raw.ta).norm(), 1e-6);
  EXPECT_EQ(m.micro.n_triple, raw.micro.n_triple);  // the count of Eq. 12 is the points', unchanged
  Engine e(s, static_options());
  EXPECT_NEAR(e.elastic_energy(), 2 * (w_vf + w_ee) * 0.5 * delta * delta, 1e-15);
  const std::string path = polyelastic::test::temp_path("merge", "snapshot.txt");
  Snapshot snap;
  snap.scene = e.scene();
  write_snapshot(path, snap);
  const Snapshot back = read_snapshot(path);
  EXPECT_EQ(back.scene.merge_length, 0.05);
  EXPECT_EQ(back.scene.contact_normal, ContactNormal::PerPoint);
  Engine f(back.scene, static_options());
  EXPECT_EQ(f.elastic_energy(), e.elastic_energy());
  // Without merging the shape line is that of the files written before the option.
  s.merge_length = 0;
  snap.scene = Engine(s, static_options()).scene();
  EXPECT_EQ(format_snapshot(snap).find("merge"), std::string::npos);
  std::remove(path.c_str());
}

TEST(PolyhedralEngine, EdgeOnFaceIsADoubleContact) {
  const double h = cube_half_core(), delta = 1e-3;
  // B turned 45 degrees about z: its edge along z faces A's +x face; shifted
  // in z so that one end lies on the face and the edge crosses A's top edge.
  const Eigen::Vector3d xa(4, 4, 4);
  const Eigen::Vector3d xb = xa + Eigen::Vector3d(h + kRs + h * std::sqrt(2.0) + kRs - delta, 0, 0.3 * h);
  const PairResult r = evaluate(pair_scene("cube", xa, Eigen::Quaterniond::Identity(), xb,
                                           about(Eigen::Vector3d::UnitZ(), M_PI / 4)));
  ASSERT_EQ(r.net.points.size(), 2u);
  EXPECT_EQ(r.micro.n_double, 1);
  EXPECT_EQ(r.micro.n_simple + r.micro.n_triple, 0);
  EXPECT_NEAR(r.fb.x(), 2 * delta, 1e-12);
  EXPECT_NEAR(r.fb.norm(), 2 * delta, 1e-12);
  // The line of the two points is off A's centre in z: the torque on A is the
  // lever-arm sum, r x f over the points, and balances with B's about the pair.
  Eigen::Vector3d ta = Eigen::Vector3d::Zero();
  for (const auto& p : r.net.points) ta -= p.ri.cross(p.force);
  EXPECT_LT((r.ta - ta).norm(), 1e-14);
  EXPECT_GT(r.ta.norm(), 1e-5);
  const Eigen::Vector3d branch = xb - xa;
  EXPECT_LT((r.ta + r.tb + branch.cross(r.fb)).norm(), 1e-14);  // angular momentum balance
}

TEST(PolyhedralEngine, VertexOnFaceAndCrossedEdgesAreSimpleContacts) {
  const double h = cube_half_core(), delta = 1e-3;
  const Eigen::Vector3d xa(4, 4, 4);
  {
    // B's corner (1,1,1) turned to point along -x, onto the centre of A's +x face.
    const Eigen::Quaterniond qb =
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d(1, 1, 1).normalized(), -Eigen::Vector3d::UnitX());
    const Eigen::Vector3d xb = xa + Eigen::Vector3d(h + kRs + h * std::sqrt(3.0) + kRs - delta, 0, 0);
    const PairResult r = evaluate(pair_scene("cube", xa, Eigen::Quaterniond::Identity(), xb, qb));
    ASSERT_EQ(r.net.points.size(), 1u);
    EXPECT_EQ(r.micro.n_simple, 1);
    EXPECT_NEAR(r.fb.x(), delta, 1e-12);
    EXPECT_NEAR(r.fb.norm(), delta, 1e-12);
    EXPECT_LT(r.ta.norm(), 1e-13);  // the point is on the centre line
    EXPECT_LT(r.tb.norm(), 1e-13);
  }
  {
    // A's +x edge along z, B's -x edge along y: crossed edges.
    const Eigen::Vector3d xb = xa + Eigen::Vector3d(2 * (h * std::sqrt(2.0) + kRs) - delta, 0, 0);
    const PairResult r = evaluate(pair_scene("cube", xa, about(Eigen::Vector3d::UnitZ(), M_PI / 4), xb,
                                             about(Eigen::Vector3d::UnitY(), M_PI / 4)));
    ASSERT_EQ(r.net.points.size(), 1u);
    EXPECT_EQ(r.micro.n_simple, 1);
    EXPECT_NEAR(r.fb.x(), delta, 1e-12);
    EXPECT_NEAR(r.fb.norm(), delta, 1e-12);
    EXPECT_LT(r.ta.norm(), 1e-13);
  }
}

TEST(PolyhedralEngine, CoresIntersectingFailTheRunWithAClearMessage) {
  const double h = cube_half_core();
  const Eigen::Vector3d xa(4, 4, 4);
  // Initial state beyond 2 r_s of overlap: refused.
  EXPECT_THROW(Engine(pair_scene("cube", xa, Eigen::Quaterniond::Identity(),
                                 xa + Eigen::Vector3d(2 * h - 0.01, 0, 0), Eigen::Quaterniond::Identity()),
                      static_options()),
               NumericalError);
  // A head-on collision far too fast for r_s: the run fails, naming the cause.
  Scene s = pair_scene("cube", xa, Eigen::Quaterniond::Identity(), xa + Eigen::Vector3d(2 * (h + kRs) + 0.01, 0, 0),
                       Eigen::Quaterniond::Identity());
  s.particles.v[3] = -2.0;
  Engine e(s, static_options());
  e.run(2000);
  ASSERT_TRUE(e.failed());
  EXPECT_NE(e.failure().find("cores intersect"), std::string::npos) << e.failure();
  EXPECT_NE(e.failure().find("r_s"), std::string::npos) << e.failure();
}

TEST(PolyhedralEngine, HistoryPersistsUnderARigidRotationOfThePair) {
  // A sheared face-face contact with friction: build history by sliding B
  // along y (sticking, mu large), then rotate the whole scene rigidly.
  const double h = cube_half_core(), delta = 1e-3;
  const Eigen::Vector3d xa(4, 4, 4), xb = xa + Eigen::Vector3d(2 * (h + kRs) - delta, 0, 0);
  Scene s = pair_scene("cube", xa, Eigen::Quaterniond::Identity(), xb, Eigen::Quaterniond::Identity());
  s.particles.v[4] = 1e-3;
  Engine e(s, static_options(10.0));
  e.run(20);
  ASSERT_FALSE(e.failed()) << e.failure();
  const Scene s0 = e.scene();
  ASSERT_EQ(s0.contacts.size(), 4u);
  double hist = 0;
  for (const auto& c : s0.contacts) hist += c.history.norm();
  ASSERT_GT(hist, 1e-6);

  // Rotate positions about the cell centre, orientations, velocities, spins,
  // angular momenta and histories by R.
  const Eigen::Matrix3d R = about(Eigen::Vector3d(0.3, -0.5, 0.8), 1.1).toRotationMatrix();
  const Eigen::Quaterniond qR(R);
  const Eigen::Vector3d c(4, 4, 4);
  Scene s1 = s0;
  auto rot3 = [&](std::vector<double>& a, int i) {
    const Eigen::Vector3d v = R * Eigen::Vector3d(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
    for (int k = 0; k < 3; ++k) a[3 * i + k] = v[k];
  };
  for (int i = 0; i < 2; ++i) {
    const Eigen::Vector3d x = c + R * (Eigen::Vector3d(s0.particles.x[3 * i], s0.particles.x[3 * i + 1],
                                                       s0.particles.x[3 * i + 2]) - c);
    for (int k = 0; k < 3; ++k) s1.particles.x[3 * i + k] = x[k];
    rot3(s1.particles.v, i);
    rot3(s1.particles.w, i);
    rot3(s1.particles.angmom, i);
    rot3(s1.force, i);
    rot3(s1.torque, i);
    const Eigen::Quaterniond q = qR * Eigen::Quaterniond(s0.particles.q[4 * i], s0.particles.q[4 * i + 1],
                                                         s0.particles.q[4 * i + 2], s0.particles.q[4 * i + 3]);
    s1.particles.q[4 * i] = q.w(); s1.particles.q[4 * i + 1] = q.x();
    s1.particles.q[4 * i + 2] = q.y(); s1.particles.q[4 * i + 3] = q.z();
  }
  for (auto& rec : s1.contacts) {
    rec.history = R * rec.history;
    rec.force = R * rec.force;
  }
  Engine e0(s0, static_options(10.0)), e1(s1, static_options(10.0));
  const Scene a = e0.scene(), b = e1.scene();
  ASSERT_EQ(a.contacts.size(), b.contacts.size());
  for (std::size_t k = 0; k < a.contacts.size(); ++k) {
    // Same feature keys (body-frame ids), rotated springs and forces.
    EXPECT_EQ(a.contacts[k].feature, b.contacts[k].feature);
    EXPECT_LT((R * a.contacts[k].history - b.contacts[k].history).norm(), 1e-12);
    EXPECT_LT((R * a.contacts[k].force - b.contacts[k].force).norm(), 1e-12);
  }
  // And both runs go on as rotated copies of each other.
  e0.run(200);
  e1.run(200);
  const Scene a2 = e0.scene(), b2 = e1.scene();
  ASSERT_EQ(a2.contacts.size(), b2.contacts.size());
  double fscale = 0;
  for (const auto& rec : a2.contacts) fscale = std::max(fscale, rec.force.norm());
  for (std::size_t k = 0; k < a2.contacts.size(); ++k)
    EXPECT_LT((R * a2.contacts[k].force - b2.contacts[k].force).norm(), 1e-8 * fscale);
}

TEST(PolyhedralEngine, HistoryTurnsWithAPairSpinningAboutItsNormal) {
  // Face-face cubes with a tangential spring along y, both spinning rigidly
  // about the contact normal x: the spring must keep its direction in the
  // pair's (A's body) frame instead of staying fixed in space.
  const double h = cube_half_core(), delta = 1e-3;
  const Eigen::Vector3d xa(4, 4, 4), xb = xa + Eigen::Vector3d(2 * (h + kRs) - delta, 0, 0);
  Scene s = pair_scene("cube", xa, Eigen::Quaterniond::Identity(), xb, Eigen::Quaterniond::Identity());
  for (int i = 0; i < 4; ++i) {
    ContactRecord c;
    c.i = 0;
    c.j = 1;
    s.contacts.push_back(c);
  }
  {
    Engine probe(s, static_options(10.0));
    s.contacts = probe.scene().contacts;  // the four feature keys
  }
  ASSERT_EQ(s.contacts.size(), 4u);
  for (auto& c : s.contacts) c.history = Eigen::Vector3d(0, 1e-4, 0);
  const double omega = 0.5;
  s.particles.w = {omega, 0, 0, omega, 0, 0};
  Engine e(s, static_options(10.0));
  const std::int64_t steps = 200;  // rotation by omega t ~ 1.45 rad
  e.run(steps);
  ASSERT_FALSE(e.failed()) << e.failure();
  const Scene out = e.scene();
  const Eigen::Quaterniond qa(out.particles.q[0], out.particles.q[1], out.particles.q[2], out.particles.q[3]);
  const double angle = omega * e.time();
  ASSERT_GT(angle, 1.0);
  for (const auto& c : out.contacts) {
    const Eigen::Vector3d body = qa.conjugate() * c.history;
    // In A's frame the spring stays along y (up to the slow oscillation it
    // drives, which is along y too).
    EXPECT_LT(std::abs(body.z()) / body.norm(), 2e-3) << body.transpose();
    EXPECT_GT(body.y(), 0);
  }
}

namespace {

using test::tumbling_cluster;

struct EnergyTrace {
  double drift_smooth = 0;  // |sum of dE over steps without a point appearing or vanishing| / E0
  double max_drift = 0;     // max |E/E0 - 1| over the run, switches included
  int switches = 0;         // steps where the set of contact points changed
  int steps_in_contact = 0;
  double switch_abs = 0;          // sum over switch steps of |dE| / E0
  double switch_unexplained = 0;  // ... of |dE - k_n/2 (sum d_new^2 - sum d_gone^2)| / E0
  double max_new_overlap = 0;     // largest overlap of a point when it appears (units of d)
};

// Overlap of every contact point, keyed by (i, j, feature pair), from the
// geometry itself (pairs within the bounding spheres, minimum image).
std::map<std::tuple<int, int, std::uint64_t>, double> point_overlaps(const Engine& e) {
  std::map<std::tuple<int, int, std::uint64_t>, double> m;
  const SpheroPolyhedron& sp = *e.polyhedron();
  const auto& p = e.particles();
  std::vector<ContactFeature> out;
  auto pose = [&](int i) {
    Pose ps;
    ps.position = Eigen::Vector3d(p.x[3 * i], p.x[3 * i + 1], p.x[3 * i + 2]);
    ps.orientation = Eigen::Quaterniond(p.q[4 * i], p.q[4 * i + 1], p.q[4 * i + 2], p.q[4 * i + 3]);
    return ps;
  };
  for (int i = 0; i < p.size(); ++i)
    for (int j = i + 1; j < p.size(); ++j) {
      const Pose pa = pose(i);
      Pose pb = pose(j);
      pb.position = pa.position + e.cell().minimum_image(pb.position - pa.position);
      out.clear();
      polyhedron_contacts(sp, pa, sp, pb, out);
      for (const auto& c : out) m[{i, j, c.id.key()}] = c.overlap;
    }
  return m;
}

// Energy of a free run step by step. The sub-element model is a sum of point
// springs whose set changes when a feature pair starts or stops qualifying
// (a vertex leaves a face, an edge-edge closest point leaves an end): a point
// can then appear with a finite overlap (the geometry's rule, not an
// integration error), so the energy is followed over the steps where the set
// of points (pair, feature key) is unchanged, where the force field is a
// smooth potential and only the integrator can make it drift.
EnergyTrace trace_energy(Engine& e, int steps) {
  EnergyTrace t;
  const double e0 = e.kinetic_energy() + e.elastic_energy();
  auto keys = [&] {
    std::vector<std::tuple<int, int, std::uint64_t>> k;
    for (const auto& c : e.scene().contacts) k.emplace_back(c.i, c.j, c.feature);
    return k;
  };
  auto prev_keys = keys();
  auto prev_ov = point_overlaps(e);
  double prev = e0, smooth = 0;
  for (int s = 0; s < steps; ++s) {
    e.run(1);
    if (e.failed()) return {INFINITY, INFINITY, 0, 0};
    const double E = e.kinetic_energy() + e.elastic_energy();
    auto now = keys();
    if (now == prev_keys) {
      smooth += E - prev;
    } else {
      ++t.switches;
      // The jump a switch makes is the spring energy of the points that came
      // or went (k_n = 1, frictionless: the normal springs only).
      const auto ov = point_overlaps(e);
      double du = 0;
      for (const auto& [k, d] : ov)
        if (!prev_ov.count(k)) du += 0.5 * d * d, t.max_new_overlap = std::max(t.max_new_overlap, d);
      for (const auto& [k, d] : prev_ov)
        if (!ov.count(k)) du -= 0.5 * d * d;
      t.switch_abs += std::abs(E - prev) / e0;
      t.switch_unexplained += std::abs(E - prev - du) / e0;
    }
    prev_ov = point_overlaps(e);
    t.steps_in_contact += !now.empty();
    t.max_drift = std::max(t.max_drift, std::abs(E / e0 - 1));
    prev = E;
    prev_keys.swap(now);
  }
  t.drift_smooth = std::abs(smooth) / e0;
  return t;
}

// The trace of an undamped frictionless cluster (dt = 0.01 tau, 20000 steps),
// printed as one line of figures.
EnergyTrace trace_tumbling(const Scene& sc, const char* what) {
  EngineOptions o = static_options(0.0);
  o.dt_fraction = 0.01;
  o.max_overlap = 0.1;
  Engine e(sc, o);
  const EnergyTrace t = trace_energy(e, 20000);
  std::printf("[ energy ] %s, 8 dodecahedra, mu = 0: drift between point-set changes %.3e; max |E/E0 - 1| "
              "%.3e; %d steps in contact, %d point-set changes\n",
              what, t.drift_smooth, t.max_drift, t.steps_in_contact, t.switches);
  return t;
}

}  // namespace

TEST(PolyhedralEngine, EnergyIsConservedForATumblingClusterWithoutDamping) {
  // 8 dodecahedra (r_s = 0.05) tumbling and colliding in a periodic cell, no
  // dashpot, no friction, 20000 steps at dt = 0.01 tau.
  //
  // Measured (facets, 2026-12-13; docs/polyhedral-contact-continuity.md): drift
  // between point-set changes 8.4e-6; max |E/E0 - 1| with them 6.0e-2 over 251
  // changes; the energy changes of the switch steps sum to 0.162 E0 of which all
  // but 0.016 E0 is the spring energy of the points that appeared or vanished
  // (the rest is the integrator's first-order error across the force jump).
  // So the jumps are the sub-element rules' (a point born with finite overlap
  // in a multi-point contact: an edge-edge crossing reaching an end while the
  // end vertex is on a face, a second crossing born at a corner, ...), not an
  // integration or force error. Bounds: smooth drift 1e-4 (12x the measurement),
  // unexplained share of the switch energy 0.2 (2x), total excursion 0.1 (1.7x:
  // this bounds the model's discontinuity as it is, it is not a target).
  EngineOptions o = static_options(0.0);
  o.dt_fraction = 0.01;
  o.max_overlap = 0.1;
  Engine e(tumbling_cluster("dodecahedron", 8, 2.9, 11), o);
  const EnergyTrace t = trace_energy(e, 20000);
  std::printf("[ energy ] 8 dodecahedra, mu = 0: drift between point-set changes %.3e; max |E/E0 - 1| "
              "with them %.3e; %d steps in contact, %d point-set changes; switch steps: sum |dE| %.3e E0, "
              "not explained by the points' springs %.3e E0; largest overlap of a new point %.4f d\n",
              t.drift_smooth, t.max_drift, t.steps_in_contact, t.switches, t.switch_abs, t.switch_unexplained,
              t.max_new_overlap);
  EXPECT_GT(t.steps_in_contact, 2000);  // the test is about collisions
  EXPECT_GT(t.switches, 0);
  EXPECT_LT(t.drift_smooth, 1e-4);
  EXPECT_LT(t.switch_unexplained, 0.2 * t.switch_abs);
  EXPECT_LT(t.max_drift, 0.1);
}

TEST(PolyhedralEngine, PairNormalTumblingClusterSharesOneNormalPerPairAndStaysBounded) {
  // The cluster above with ContactNormal::PerPair: every point of a pair gets
  // the pair's overlap-weighted normal. The forces are then not the gradient
  // of the point springs' energy (the mean normal turns with the pair), so the
  // energy between point-set changes is not conserved to the integrator's
  // accuracy any more; this measures by how much, and checks the convention.
  // Measured (2026-12-14): drift between point-set changes 2.3e-3 (per-point
  // normals: 8.4e-6), max |E/E0 - 1| 5.2e-2 (6.0e-2) over 237 changes. Bounds
  // 2e-2 (9x) and 0.1, as for per-point normals: the switches still dominate.
  EngineOptions o = static_options(0.0);
  o.dt_fraction = 0.01;
  o.max_overlap = 0.1;
  Scene sc = tumbling_cluster("dodecahedron", 8, 2.9, 11);
  sc.contact_normal = ContactNormal::PerPair;
  Engine e(sc, o);
  int multi = 0;
  for (int round = 0; round < 200; ++round) {
    e.run(50);
    ASSERT_FALSE(e.failed()) << e.failure();
    std::map<std::pair<int, int>, std::vector<Eigen::Vector3d>> normals;
    for (const ContactPoint& p : e.contact_network().points) normals[{p.i, p.j}].push_back(p.normal);
    for (const auto& [pr, ns] : normals) {
      if (ns.size() < 2) continue;
      ++multi;
      for (const auto& n : ns) EXPECT_LT((n - ns[0]).norm(), 1e-15);
    }
  }
  EXPECT_GT(multi, 10);  // the check saw multi-point contacts
  const EnergyTrace t = trace_tumbling(sc, "pair normals");
  EXPECT_GT(t.steps_in_contact, 2000);
  EXPECT_GT(t.drift_smooth, 1e-4);  // not conservative: the documented price (ContactNormal)
  EXPECT_LT(t.drift_smooth, 2e-2);
  EXPECT_LT(t.max_drift, 0.1);
}

TEST(PolyhedralEngine, MergedTumblingClusterStaysBoundedWithoutTheWeightsGradient) {
  // The cluster above with Scene::merge_length = 0.05 d. The weights' gradient
  // is left out of the force (apply_point_merge), so the energy is not conserved
  // between point-set changes: by O(delta / ell) of the work, large here where
  // collisions reach delta ~ 0.03 d (1e-3 of it at a packing's p/E* = 1e-4).
  // Measured (2026-12-24, energy shares faded in): drift between point-set
  // changes 1.2e-2 (equal shares, session 20: 6.2e-2; none: 8.4e-6), max
  // |E/E0 - 1| 2.3e-2 (5.2e-2; 6.0e-2) over 227 changes. Bounds: the excursion
  // as for the other conventions (0.1), and the drift shows that the term is
  // missing (> 1e-4).
  Scene sc = tumbling_cluster("dodecahedron", 8, 2.9, 11);
  sc.merge_length = 0.05;
  const EnergyTrace t = trace_tumbling(sc, "merged within 0.05 d");
  EXPECT_GT(t.steps_in_contact, 2000);
  EXPECT_GT(t.drift_smooth, 1e-4);
  EXPECT_LT(t.max_drift, 0.1);
}

TEST(PolyhedralEngine, EnergyIsConservedForAVibratingTumblingChainWithStickingFriction) {
  // Frictional collisions dissipate by Eq. 2 itself (the spring is lost when
  // the contact opens, and it slides as f_n -> 0), so the frictional check
  // needs contacts that stay closed: a periodic chain of four cubes along x,
  // every other one turned 10 degrees about x (face-face contacts of 8
  // edge-edge points each), compressed, shaken and spun. Sticking friction
  // (mu = 10) stores energy in the tangential springs, which must turn with
  // the pair (history rotation) for the sum to be conserved.
  const double h = cube_half_core(), delta = 2e-3;
  const double pitch = 2 * (h + kRs) - delta, Lx = 4 * pitch;
  // (Without friction the same chain shears apart sideways, its points slide
  // off the faces: the frictionless case is the tumbling cluster above.)
  for (double mu : {10.0}) {
    Scene s = pair_scene("cube", {0.5 * pitch, 4, 4}, Eigen::Quaterniond::Identity(), {1.5 * pitch, 4, 4},
                         about(Eigen::Vector3d::UnitX(), 10 * M_PI / 180));
    const Scene s2 = pair_scene("cube", {2.5 * pitch, 4, 4}, Eigen::Quaterniond::Identity(), {3.5 * pitch, 4, 4},
                                about(Eigen::Vector3d::UnitX(), 10 * M_PI / 180));
    for (int i = 0; i < 2; ++i) {
      s.particles.add({s2.particles.x[3 * i], s2.particles.x[3 * i + 1], s2.particles.x[3 * i + 2]}, 0.5, 1.0);
      for (int k = 0; k < 4; ++k) s.particles.q.push_back(s2.particles.q[4 * i + k]);
    }
    s.cell = PeriodicCell(Eigen::Vector3d(Lx, 8, 8).asDiagonal());
    s.particles.v = {0, -2e-4, 1e-4, 3e-4, 2e-4, -1e-4, -1e-4, 1e-4, 2e-4, -2e-4, -1e-4, -2e-4};
    s.particles.w = {2e-3, 1e-4, -2e-4, -1e-3, 3e-4, 2e-4, 5e-4, -3e-4, 1e-4, -1.5e-3, -1e-4, -1e-4};
    EngineOptions o = static_options(mu);
    o.dt_fraction = 0.02;
    Engine e(s, o);
    ASSERT_EQ(e.n_points(), 32);
    const EnergyTrace t = trace_energy(e, 20000);
    std::printf("[ energy ] vibrating cube chain, mu = %g, dt = 0.02 tau, 20000 steps: max |E/E0 - 1| = %.3e "
                "(%d point-set changes), %d points, %d sliding\n",
                mu, t.max_drift, t.switches, e.n_points(), e.n_sliding());
    EXPECT_EQ(t.switches, 0);
    EXPECT_EQ(e.n_sliding(), 0);
    EXPECT_LT(t.max_drift, 1e-3);
  }
}

TEST(PolyhedralEngine, EnergyIsConservedThroughCollisionsWithoutSubElementSwitches) {
  // Single collisions whose points only open and close (face-face head on,
  // vertex-face and edge-edge off centre, turning the bodies): the whole
  // collision conserves energy to the Verlet error.
  const double h = cube_half_core();
  const Eigen::Vector3d xa(4, 4, 4);
  auto run = [&](Scene s) {
    EngineOptions o = static_options();
    o.dt_fraction = 0.01;
    Engine e(s, o);
    const double e0 = e.kinetic_energy();
    double worst = 0;
    int points = 0;
    for (int b = 0; b < 4000; ++b) {
      e.run(5);
      worst = std::max(worst, std::abs((e.kinetic_energy() + e.elastic_energy()) / e0 - 1));
      points = std::max(points, e.n_points());
    }
    EXPECT_EQ(e.n_contacts(), 0);  // separated again
    EXPECT_GT(points, 0);
    return worst;
  };
  Scene ff = pair_scene("cube", xa, Eigen::Quaterniond::Identity(), xa + Eigen::Vector3d(2 * (h + kRs) + 0.01, 0, 0),
                        Eigen::Quaterniond::Identity());
  ff.particles.v[3] = -0.05;
  const Eigen::Quaterniond corner =
      Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d(1, 1, 1).normalized(), -Eigen::Vector3d::UnitX());
  Scene vf = pair_scene("cube", xa, Eigen::Quaterniond::Identity(),
                        xa + Eigen::Vector3d(h + kRs + h * std::sqrt(3.0) + kRs + 0.01, 0.2, 0.1), corner);
  vf.particles.v[3] = -0.05;
  Scene ee = pair_scene("cube", xa, about(Eigen::Vector3d::UnitZ(), M_PI / 4),
                        xa + Eigen::Vector3d(2 * (h * std::sqrt(2.0) + kRs) + 0.01, 0.1, 0.05),
                        about(Eigen::Vector3d::UnitY(), M_PI / 4));
  ee.particles.v[3] = -0.05;
  const double dff = run(ff), dvf = run(vf), dee = run(ee);
  std::printf("[ energy ] collisions, dt = 0.01 tau: face-face %.2e, vertex-face %.2e, edge-edge %.2e\n", dff,
              dvf, dee);
  for (double d : {dff, dvf, dee}) EXPECT_LT(d, 1e-3);
}

TEST(PolyhedralEngine, TorqueFreeAsymmetricBodyConservesAngularMomentumAndEnergy) {
  // A brick 1 x 0.7 x 0.4 (three distinct principal moments) spinning about
  // an axis off its principal axes, far from the other particle.
  const std::string path = polyelastic::test::temp_path("polyhedra_", "brick.txt");
  {
    std::ofstream f(path);
    for (int a : {-1, 1})
      for (int b : {-1, 1})
        for (int c : {-1, 1}) f << 0.5 * a << " " << 0.35 * b << " " << 0.2 * c << "\n";
  }
  Scene s = pair_scene(path, {1, 1, 1}, Eigen::Quaterniond::Identity(), {5, 5, 5},
                       about(Eigen::Vector3d(1, 2, 3), 0.7));
  s.particles.w = {0.3, 0.9, -0.5, 0, 0, 0};
  EngineOptions o = static_options();
  o.dt_fraction = 0.05;
  Engine e(s, o);
  const Eigen::Vector3d L0(e.particles().angmom[0], e.particles().angmom[1], e.particles().angmom[2]);
  const Eigen::Vector3d w0(e.particles().w[0], e.particles().w[1], e.particles().w[2]);
  const double E0 = e.kinetic_energy();
  double worst = 0, turn = 0;
  for (int b = 0; b < 100; ++b) {
    e.run(200);
    ASSERT_FALSE(e.failed()) << e.failure();
    const Eigen::Vector3d L(e.particles().angmom[0], e.particles().angmom[1], e.particles().angmom[2]);
    const Eigen::Vector3d w(e.particles().w[0], e.particles().w[1], e.particles().w[2]);
    EXPECT_LT((L - L0).norm(), 1e-14 * L0.norm());
    worst = std::max(worst, std::abs(e.kinetic_energy() / E0 - 1));
    turn = std::max(turn, std::acos(std::clamp(w.dot(w0) / (w.norm() * w0.norm()), -1.0, 1.0)));
  }
  std::printf("[ rotor  ] brick, dt = 0.05 tau, 20000 steps: max |E/E0 - 1| = %.3e, angular velocity "
              "turned by up to %.3f rad\n", worst, turn);
  EXPECT_LT(worst, 1e-3);
  EXPECT_GT(turn, 0.1);  // the spin axis precesses: the asymmetric dynamics is exercised
  std::remove(path.c_str());
}

TEST(PolyhedralEngine, SnapshotRoundTripResumesTheRunExactly) {
  EngineOptions o = static_options(0.4);
  o.restitution = 0.5;
  o.dt_fraction = 0.02;
  Engine a(tumbling_cluster("icosahedron", 8, 2.8, 5), o);
  a.run(3000);
  ASSERT_FALSE(a.failed()) << a.failure();
  Snapshot snap;
  snap.scene = a.scene();
  const std::string text = format_snapshot(snap);
  EXPECT_EQ(text.rfind("polyelastic-snapshot 2\n", 0), 0u);
  const Snapshot back = parse_snapshot(text, "mem.txt");
  EXPECT_EQ(back.scene.shape, "icosahedron");
  EXPECT_EQ(back.scene.rounding, 0.05);
  ASSERT_EQ(back.scene.contacts.size(), snap.scene.contacts.size());
  for (std::size_t k = 0; k < back.scene.contacts.size(); ++k) {
    EXPECT_EQ(back.scene.contacts[k].feature, snap.scene.contacts[k].feature);
    EXPECT_EQ(back.scene.contacts[k].history, snap.scene.contacts[k].history);
  }
  Engine b(back.scene, o);
  a.run(1000);
  b.run(1000);
  const auto &pa = a.particles(), &pb = b.particles();
  double dx = 0;
  for (std::size_t k = 0; k < pa.x.size(); ++k) dx = std::max(dx, std::abs(pa.x[k] - pb.x[k]));
  for (std::size_t k = 0; k < pa.q.size(); ++k) dx = std::max(dx, std::abs(pa.q[k] - pb.q[k]));
  EXPECT_LT(dx, 1e-12);
  // The contact normal convention round-trips; the default keeps the old line.
  EXPECT_EQ(back.scene.contact_normal, ContactNormal::PerPoint);
  EXPECT_NE(text.find("\nshape polyhedron icosahedron 0.050000000000000003\n"), std::string::npos);
  {
    Snapshot pair = snap;
    pair.scene.contact_normal = ContactNormal::PerPair;
    const std::string pt = format_snapshot(pair);
    EXPECT_NE(pt.find("\nshape polyhedron icosahedron 0.050000000000000003 pair\n"), std::string::npos);
    EXPECT_EQ(parse_snapshot(pt, "pair.txt").scene.contact_normal, ContactNormal::PerPair);
    std::string wrong = pt;
    wrong.replace(wrong.find(" pair\n"), 5, " mean");
    try {
      parse_snapshot(wrong, "wrong.txt");
      ADD_FAILURE() << "an unknown contact normal was accepted";
    } catch (const InputError& err) {
      EXPECT_NE(std::string(err.what()).find("mean"), std::string::npos) << err.what();
    }
  }
  // Truncated or malformed polyhedron lines are refused with the line number.
  std::string bad = text;
  const auto pos = bad.find("\n0 ");
  bad.insert(bad.find('\n', pos + 1), " 7");
  EXPECT_THROW(parse_snapshot(bad, "bad.txt"), InputError);
}

#ifdef _OPENMP
TEST(PolyhedralEngine, TwoThreadsMatchOneThreadToRounding) {
  // The polyhedron pair loop shares the engine's thread split with the sphere
  // loop (Engine::run_pair_loop): same ranges, buffers summed in a fixed order.
  EngineOptions o = static_options(0.4);
  o.restitution = 0.5;
  o.dt_fraction = 0.02;
  EngineOptions o2 = o;
  o2.threads = 2;
  const Scene s = tumbling_cluster("icosahedron", 27, 4.2, 7);
  Engine a(s, o), b(s, o2);
  a.run(2000);
  b.run(2000);
  ASSERT_FALSE(a.failed()) << a.failure();
  ASSERT_FALSE(b.failed()) << b.failure();
  EXPECT_GT(a.scene().contacts.size(), 0u);
  const auto &pa = a.particles(), &pb = b.particles();
  double dx = 0;
  for (std::size_t k = 0; k < pa.x.size(); ++k) dx = std::max(dx, std::abs(pa.x[k] - pb.x[k]));
  for (std::size_t k = 0; k < pa.q.size(); ++k) dx = std::max(dx, std::abs(pa.q[k] - pb.q[k]));
  EXPECT_LT(dx, 1e-12);
  EXPECT_NEAR(a.pressure(), b.pressure(), 1e-12 * std::abs(a.pressure()) + 1e-18);
}
#endif

TEST(PolyhedralEngine, CriticalTimeStepAccountsForInertiaAndManyPoints) {
  EngineOptions o;
  const double dodeca = polyhedron_dt_limit_tau("dodecahedron", 0.02, o);
  const double cube = polyhedron_dt_limit_tau("cube", 0.02, o);
  // Sphere bound over 12 contacts without lever arms: ~0.41 tau. Polyhedra
  // have 40 points and lever arms: well below it, and the cube (largest
  // R_b^2 / I) below the dodecahedron.
  const double tau = std::sqrt(M_PI / 6);
  EXPECT_LT(dodeca, 0.5 * critical_time_step(o, M_PI / 6) / tau);
  EXPECT_LT(cube, dodeca);
  o.dt_fraction = 1.05 * cube;
  const double h = cube_half_core();
  EXPECT_THROW(Engine(pair_scene("cube", {4, 4, 4}, Eigen::Quaterniond::Identity(),
                                 {4 + 2 * h + 0.2, 4, 4}, Eigen::Quaterniond::Identity()), o),
               ConfigError);
}


