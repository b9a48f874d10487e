#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <unistd.h>

#include "support/fcc.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/dem/protocol.hpp"
#include "support/folder_busy.hpp"
#include "polyelastic/dem/snapshot.hpp"
#include "polyelastic/dem/strain_probe.hpp"
#include "polyelastic/dem/triaxial.hpp"
#include "polyelastic/model/trajectory.hpp"
#include "polyelastic/probe/linear_response.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

namespace {

// FCC crystal with nearest-neighbour distance 1 - overlap.
Scene fcc(int n, double overlap) { return test::fcc_crystal(n, 1.0 - overlap); }

// Affine stiffness of central springs k_n from the contact sum, in Voigt
// order: C_abcd = (1/V) sum_c k_n l^2 n_a n_b n_c n_d (exact for a Bravais
// lattice, whose particles are centres of inversion and so move affinely).
Voigt6 contact_sum_stiffness(const Engine& e) {
  static const int ia[6] = {0, 1, 2, 1, 2, 0}, ib[6] = {0, 1, 2, 2, 0, 1};
  const ContactNetwork net = e.contact_network();
  Voigt6 c = Voigt6::Zero();
  for (const ContactPoint& p : net.points) {
    const Eigen::Vector3d& l = p.branch;
    const Eigen::Vector3d n = l.normalized();
    for (int r = 0; r < 6; ++r)
      for (int q = 0; q < 6; ++q)
        c(r, q) += p.kn * l.squaredNorm() * n[ia[r]] * n[ib[r]] * n[ia[q]] * n[ib[q]];
  }
  return c / net.cell.volume();
}

// Exact stress of an affinely deformed crystal (a Bravais lattice: every
// particle is a centre of inversion and follows the cell exactly, at any
// strain) with normal springs f = k_n (r_i + r_j - |l|): the contact sum over
// the pairs of the reference network, each branch mapped by the stretch
// diag(s), compressive positive.
Eigen::Matrix3d affine_stress(const ContactNetwork& net, const Eigen::Vector3d& s) {
  Eigen::Matrix3d sig = Eigen::Matrix3d::Zero();
  for (const ContactPoint& p : net.points) {
    const Eigen::Vector3d l = s.asDiagonal() * p.branch;
    const double sum_radii = p.branch.norm() + p.overlap;
    const double f = std::max(0.0, p.kn * (sum_radii - l.norm()));
    sig += f * l * l.transpose() / l.norm();
  }
  return sig / (net.cell.volume() * s.prod());
}

}  // namespace

// Issue 4: the lateral stress servo against a closed form. Under imposed
// eps_zz with sigma_xx = sigma_yy held, a TI (here cubic) elastic body has
// lateral strain eps_xx = -C12 / (C22 + C23) eps_zz and axial stress
// increment (C11 - 2 C12^2 / (C22 + C23)) eps_zz (paper Eq. 4, third line,
// axis 1 = z). That linear closed form, with the C_ij of the contact sum,
// neglects the prestress (the f / l terms, relative order p / C = 1.4e-3 / 0.94
// here) and the geometric nonlinearity of the finite strain (order eps = 1e-3):
// the servo run differs from it by 0.13 % (eps_x) and 0.55 % (sigma_zz), which
// is what the two neglected terms give (0.30 % + 0.25 % on sigma_zz, from the
// exact solution below at eps -> 0 and at 1e-3). The exact solution of the
// same problem, the affine crystal deformed by diag(s_x, s_x, exp(-eps_z))
// with s_x such that sigma_xx keeps its initial value, is the reference the
// servo is held to.
TEST(TriaxialServo, FccCrystalFollowsTheClosedFormLateralStrain) {
  EngineOptions eo;
  eo.mu = 0;
  eo.drag = 0.05;
  Engine eng(fcc(3, 5e-4), eo);
  const ContactNetwork net0 = eng.contact_network();
  const Voigt6 C = contact_sum_stiffness(eng) / eng.estar();
  // axis 1 = z (Voigt 2), axes 2, 3 = x, y.
  const double C11 = C(2, 2), C12 = C(2, 0), C22 = C(0, 0), C23 = C(0, 1);
  EXPECT_NEAR(C12 / (C22 + C23), 1.0 / 3.0, 1e-3);  // FCC central springs: Cauchy, C12 = C23 = C22/2
  const double tau = eng.time_unit();
  const Eigen::Matrix3d s0 = eng.stress() / eng.estar();
  const double p = s0(0, 0);
  const Eigen::Vector3d h0 = eng.cell().h().diagonal();
  LateralServo servo(p, 0.1, 20 * tau, 200 * tau, 1e-4 / tau);
  const double rate = 1e-5 / tau, eps_target = 1e-3;
  const auto steps = static_cast<std::int64_t>(std::llround(eps_target / rate / eng.dt()));
  ASSERT_TRUE(load_triaxial(eng, servo, rate, steps));
  ASSERT_TRUE(load_triaxial(eng, servo, 0.0, 20000));  // axial strain held: servo settles
  const Eigen::Vector3d h = eng.cell().h().diagonal();
  const double ez = -std::log(h[2] / h0[2]), ex = -std::log(h[0] / h0[0]), ey = -std::log(h[1] / h0[1]);
  const Eigen::Matrix3d s = eng.stress() / eng.estar();
  EXPECT_NEAR(ez, eps_target, 1e-3 * eps_target);
  EXPECT_NEAR(s(0, 0) / p, 1.0, 1e-4);
  EXPECT_NEAR(s(1, 1) / p, 1.0, 1e-4);
  // Exact: bisection on s_x for sigma_xx(s_x, s_x, exp(-ez)) = sigma_xx(1, 1, 1).
  const Eigen::Matrix3d sig_exact0 = affine_stress(net0, Eigen::Vector3d::Ones());
  const double sz = std::exp(-ez), p_exact = sig_exact0(0, 0);
  EXPECT_NEAR(p_exact / eng.estar() / p, 1.0, 1e-9);
  double lo = 1.0, hi = 1.0 + 10 * eps_target;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (affine_stress(net0, Eigen::Vector3d(mid, mid, sz))(0, 0) > p_exact ? lo : hi) = mid;
  }
  const double sx = 0.5 * (lo + hi);
  const double ex_exact = -std::log(sx);
  const double dsz_exact =
      (affine_stress(net0, Eigen::Vector3d(sx, sx, sz))(2, 2) - sig_exact0(2, 2)) / eng.estar();
  const double ex_linear = -C12 / (C22 + C23) * ez;
  const double dsz_linear = (C11 - 2 * C12 * C12 / (C22 + C23)) * ez;
  std::printf("FCC: eps_z %.6e  eps_x %.6e (exact %.6e, linear closed form %.6e)  d sigma_zz %.6e "
              "(exact %.6e, linear %.6e)\n",
              ez, ex, ex_exact, ex_linear, s(2, 2) - s0(2, 2), dsz_exact, dsz_linear);
  // The servo holds the exact solution to the accuracy of its stress tolerance
  // (|sigma_xx / p - 1| < 1e-4 is 1.4e-7 E*, 1.5e-4 of d sigma_zz).
  EXPECT_NEAR(ex / ex_exact, 1.0, 1e-3);
  EXPECT_NEAR(ey / ex_exact, 1.0, 1e-3);
  EXPECT_NEAR((s(2, 2) - s0(2, 2)) / dsz_exact, 1.0, 1e-3);
  // And the linear closed form to its own order (p / C + eps ~ 3e-3).
  EXPECT_NEAR(ex / ex_linear, 1.0, 1e-2);
  EXPECT_NEAR((s(2, 2) - s0(2, 2)) / dsz_linear, 1.0, 1e-2);
}

TEST(Triaxial, InstanceSpacingResolvesSmallStrainsAndEndsAtMax) {
  const std::vector<double> t = instance_strains(16, 0.3);
  ASSERT_EQ(t.size(), 16u);
  EXPECT_EQ(t[0], 0.0);
  EXPECT_NEAR(t[1], 1e-3, 1e-15);
  EXPECT_NEAR(t.back(), 0.3, 1e-15);
  for (std::size_t k = 1; k < t.size(); ++k) EXPECT_GT(t[k], t[k - 1]);
  EXPECT_LT(t[4], 0.01);  // four instances below 1 % strain
}

// Its output folder is locked while it runs: a second process on the same
// --out is refused before it reads or writes anything (folder_lock.hpp).
TEST(Triaxial, OutputFolderHeldByAnotherProcessIsRefused) {
  test::expect_folder_busy("triaxial", [](const std::string& dir) {
    TriaxialOptions o;
    o.from = "no-such-packing.txt";  // the lock comes first
    o.out_dir = dir;
    run_triaxial(o);
  });
}

TEST(Triaxial, RejectsBadRequests) {
  int line = 0;
  auto bad = [&line](auto f) {
    TriaxialOptions o;
    f(o);
    ++line;
    EXPECT_THROW(o.validate(), ConfigError) << "request " << line;
  };
  bad([](TriaxialOptions& o) { o.mu = 0; });
  bad([](TriaxialOptions& o) { o.instances = 1; });
  bad([](TriaxialOptions& o) { o.max_strain = 0; });
  bad([](TriaxialOptions& o) { o.inertial_number = 0.5; });
  bad([](TriaxialOptions& o) { o.relax.max_time = 0; });
  // Polyhedra are supported (the shape comes from the snapshot); an unknown one is not.
  bad([](TriaxialOptions& o) { o.shape = "no-such-shape"; });
  StrainProbeOptions sp;
  sp.strain = 1e-4;
  EXPECT_THROW(sp.validate(), ConfigError);
}

namespace {

// A jammed frictionless packing of 216 spheres at p/E* = 1e-4 (isotropic
// protocol, shortened rates), made once for the tests below.
const std::string& small_packing() {
  static const std::string path = [] {
    const std::string dir = polyelastic::test::temp_path("triaxial_", "iso");
    std::filesystem::create_directories(dir);
    IsotropicOptions o;
    o.n_particles = 216;
    o.seed = 3;
    o.pressure = 1e-4;
    o.out_dir = dir;
    const IsotropicSummary s = run_isotropic(o);
    EXPECT_EQ(s.status, RunStatus::Converged) << s.message;
    return s.snapshot_path;
  }();
  return path;
}

// A three-instance run of the small packing, fast enough for the resume tests
// (the physics runs use I = 1e-3).
TriaxialOptions tiny_run() {
  TriaxialOptions o;
  o.from = small_packing();
  o.mu = 0.3;
  o.instances = 3;
  o.max_strain = 0.003;
  o.inertial_number = 1e-2;
  o.relax.max_time = 500;
  return o;
}

// Rows of two runs that must have stepped through the same states.
void expect_same_rows(const Trajectory& a, const Trajectory& b) {
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (std::size_t k = 0; k < a.rows.size(); ++k) {
    EXPECT_EQ(a.rows[k].eps_q, b.rows[k].eps_q) << k;
    EXPECT_EQ(a.rows[k].q_over_p, b.rows[k].q_over_p) << k;
    EXPECT_EQ(a.rows[k].phi, b.rows[k].phi) << k;
    EXPECT_EQ(a.rows[k].zc, b.rows[k].zc) << k;
    EXPECT_EQ(a.rows[k].zc_all, b.rows[k].zc_all) << k;
    EXPECT_EQ(a.rows[k].ac, b.rows[k].ac) << k;
    EXPECT_EQ(a.rows[k].C11, b.rows[k].C11) << k;
    EXPECT_EQ(a.rows[k].C44, b.rows[k].C44) << k;
  }
}

double max_rel_diff(const TIModuli& a, const TIModuli& b) {
  const double x[7] = {a.C11, a.C22, a.C12, a.C23, a.C44, a.C55, a.K()};
  const double y[7] = {b.C11, b.C22, b.C12, b.C23, b.C44, b.C55, b.K()};
  double m = 0;
  for (int k = 0; k < 7; ++k) m = std::max(m, std::abs(x[k] - y[k]) / std::abs(y[k]));
  return m;
}

}  // namespace

// Issue 4 acceptance: linear response and dynamic probes agree within 2 % on
// every TI modulus of a jammed frictional packing; Eq. 6 residual < 1 % at the
// isotropic state. Friction is switched on in the frictionless-made packing,
// so every contact sticks with zero tangential history (the assumption of the
// linear response); the probes include the prestress stiffness (order
// p / E* = 1e-4 relative) which the linear response neglects.
TEST(StrainProbe, AgreesWithLinearResponseOnAJammedFrictionalPacking) {
  const Snapshot snap = read_snapshot(small_packing());
  EngineOptions eo;
  eo.mu = 0.3;
  const Engine eng(snap.scene, eo);
  const ContactNetwork net = eng.contact_network();
  const probe::LinearResponse lr = probe::linear_response(net);
  const Voigt6 cl = lr.voigt / eng.estar();
  const TIModuli tl = ti_entries(cl);
  StrainProbeOptions po;
  const StrainProbeResult pr = strain_probe_moduli(snap.scene, eo, po);
  std::printf("linear: C11 %.5f C22 %.5f C12 %.5f C23 %.5f C44 %.5f C55 %.5f K %.5f  Eq6 %.4f\n",
              tl.C11, tl.C22, tl.C12, tl.C23, tl.C44, tl.C55, tl.K(), tl.sym_residual());
  std::printf("probe:  C11 %.5f C22 %.5f C12 %.5f C23 %.5f C44 %.5f C55 %.5f K %.5f  Eq6 %.4f  "
              "(%.2f s, Ek/Ee %.1e)\n",
              pr.ti.C11, pr.ti.C22, pr.ti.C12, pr.ti.C23, pr.ti.C44, pr.ti.C55, pr.ti.K(),
              pr.sym_residual, pr.seconds, pr.max_ke_ratio);
  EXPECT_LT(max_rel_diff(pr.ti, tl), 0.02);
  // Eq. 6 at the isotropic state, (C22 - C23 - 2 C44) / C44 with axis 1 taken
  // along each of x, y, z in turn and the entries averaged over the three
  // (a cubic average: it does not imply Eq. 6, which is the isotropy
  // condition C_aaaa - C_aabb = 2 C_abab; it only reduces sampling noise).
  auto eq6_cubic = [](const Voigt6& c) {
    const double caaaa = (c(0, 0) + c(1, 1) + c(2, 2)) / 3;
    const double caabb = (c(0, 1) + c(1, 2) + c(0, 2)) / 3;
    const double cabab = (c(3, 3) + c(4, 4) + c(5, 5)) / 3;
    return (caaaa - caabb - 2 * cabab) / cabab;
  };
  std::printf("Eq. 6 residual: linear %.4f (z axis %.4f), probe %.4f (z axis %.4f)\n", eq6_cubic(cl),
              tl.sym_residual(), eq6_cubic(pr.voigt), pr.sym_residual);
  // Measured here (N = 216, seed 3): -0.061 (cubic average) and -0.11 about z,
  // the same for both methods, so a property of this small packing and not of
  // the measurement: finite-size noise of rms 0.07 at N = 216 over 22 seeds
  // (bench/RESULTS.md; Eq. 6 at the isotropic state is tested over the shipped
  // N = 1000 packings in tests/probe/test_packing_moduli.cpp). What is
  // asserted here is that the two methods agree on it.
  EXPECT_NEAR(eq6_cubic(pr.voigt), eq6_cubic(cl), 0.01);
  EXPECT_NEAR(pr.sym_residual, tl.sym_residual(), 0.01);
}

// Issue 4 acceptance, the paper's own probe scheme (Eqs. 4-5): two
// stress-controlled axial probes (z with sigma_xx, sigma_yy held plus a zx
// shear; x with sigma_zz, sigma_yy held plus an xy shear) on the same jammed
// frictional packing. The scheme reads combinations of the full stiffness
// (lateral strains relax under held stresses), so it is compared both with
// the TI entries of the linear-response matrix and with the same scheme
// applied to that matrix (probe::ti_axial_probes_of), which isolates the
// dynamic measurement from the packing's departure from TI symmetry.
TEST(StrainProbe, PaperSchemeAgreesWithLinearResponseOnAJammedFrictionalPacking) {
  const Snapshot snap = read_snapshot(small_packing());
  EngineOptions eo;
  eo.mu = 0.3;
  const Engine eng(snap.scene, eo);
  const probe::LinearResponse lr = probe::linear_response(eng.contact_network());
  const Voigt6 cl = lr.voigt / eng.estar();
  const TIModuli entries = ti_entries(cl);
  const TIModuli same = probe::ti_axial_probes_of(cl).ti;
  StrainProbeOptions po;
  po.scheme = ProbeScheme::AxialPaper;
  const StrainProbeResult pr = strain_probe_moduli(snap.scene, eo, po);
  auto show = [](const char* what, const TIModuli& t) {
    std::printf("%-22s C11 %.5f C22 %.5f C12 %.5f C23 %.5f C44 %.5f C55 %.5f K %.5f  Eq6 %+.4f\n",
                what, t.C11, t.C22, t.C12, t.C23, t.C44, t.C55, t.K(), t.sym_residual());
  };
  show("linear, TI entries:", entries);
  show("linear, Eqs. 4-5:", same);
  show("probe, Eqs. 4-5:", pr.ti);
  std::printf("probe: %.2f s, %ld steps, lsq residual %.2e, held stress left %.2e, Ek/Ee %.1e\n",
              pr.seconds, pr.steps, pr.lsq_residual, pr.max_held_stress, pr.max_ke_ratio);
  std::printf("max rel diff: probe vs same scheme %.4f, probe vs TI entries %.4f\n",
              max_rel_diff(pr.ti, same), max_rel_diff(pr.ti, entries));
  EXPECT_EQ(pr.scheme, ProbeScheme::AxialPaper);
  EXPECT_LT(pr.max_held_stress, 0.01);  // the servo held the lateral stresses
  EXPECT_LT(max_rel_diff(pr.ti, same), 0.02);
  // Against the TI entries the scheme differs by what the packing lacks of TI
  // symmetry, not by measurement error. Measured on this N = 216 packing
  // (Eq. 6 residual -0.11 about z): 0.18, on C23 (0.0995 against the entry
  // 0.1212); C12 12.5 %, C44 and C55 4 %, K 4 %; the probe and the linear
  // response carry the same difference (probe vs same scheme 0.13 %). The
  // scheme is exact for a TI medium (tests/probe/test_ti_probes.cpp), and the
  // difference is a finite-size property (docs/moduli.md). What is asserted
  // here is that it is the scheme's, not the dynamics': the probe's distance
  // to the TI entries equals the linear response's own to within 2 %.
  EXPECT_NEAR(max_rel_diff(pr.ti, entries), max_rel_diff(same, entries), 0.02);
}

// The triaxial protocol writes its rows as it goes and a stopped run started
// again continues to the same rows as an uninterrupted one.
TEST(Triaxial, StoppedRunResumesToTheSameRows) {
  const std::string base = polyelastic::test::temp_path("triaxial_", "run");
  std::filesystem::remove_all(base);
  TriaxialOptions o = tiny_run();
  o.out_dir = base + "/a";
  std::filesystem::create_directories(o.out_dir);
  const TriaxialSummary full = run_triaxial(o);
  ASSERT_EQ(full.instances_done, 3) << full.message;
  o.out_dir = base + "/b";
  std::filesystem::create_directories(o.out_dir);
  o.stop_after = 2;
  const TriaxialSummary first = run_triaxial(o);
  EXPECT_EQ(first.instances_done, 2);
  EXPECT_EQ(read_trajectory(o.out_dir + "/trajectory.csv").rows.size(), 2u);
  o.stop_after = -1;
  o.from.clear();  // resuming needs only the directory
  const TriaxialSummary second = run_triaxial(o);
  EXPECT_EQ(second.resumed_from, 2);
  // The summary counts this call's steps, not the snapshot's (which include
  // the compaction of the packing): the loading steps of the uninterrupted run
  // are those between its source and its last checkpoint, and the stopped and
  // resumed calls share them, as they share the three relaxations.
  const std::int64_t source_steps = read_snapshot(tiny_run().from).scene.steps;
  EXPECT_GT(source_steps, 0);
  EXPECT_EQ(full.steps, read_snapshot(base + "/a/snapshot.txt").scene.steps - source_steps);
  EXPECT_GT(full.steps, 0);
  EXPECT_EQ(first.steps + second.steps, full.steps);
  EXPECT_GT(full.relax_steps, 0);
  EXPECT_EQ(first.relax_steps + second.relax_steps, full.relax_steps);
  const Trajectory ta = read_trajectory(base + "/a/trajectory.csv");
  const Trajectory tb = read_trajectory(base + "/b/trajectory.csv");
  ASSERT_EQ(ta.rows.size(), 3u);
  ASSERT_EQ(tb.rows.size(), 3u);
  // The running engine is rebuilt from each checkpoint in both runs, so the
  // resumed run steps through the same states: every row is the same, bit for
  // bit (before the checkpoint rebuild the resumed row differed by ~1e-4 in
  // q/p: the neighbour list was rebuilt at another step).
  expect_same_rows(ta, tb);
  // Eq. 12 over all particles (zc_all) and over the non-rattlers (zc): the
  // rattlers' own contacts count only in the first, so
  // zc_all N >= zc (N - n_rattlers), with equality without rattlers.
  for (const auto& r : ta.rows) {
    ASSERT_TRUE(std::isfinite(r.zc_all));
    const double all = r.zc_all * r.n_particles, nonr = r.zc * (r.n_particles - r.n_rattlers);
    EXPECT_GE(all, nonr - 1e-9 * all);
    if (r.n_rattlers == 0) {
      EXPECT_NEAR(all, nonr, 1e-9 * all);
    }
    // A frictional rattler keeps fewer than 2 contacts, fewer than the zc / 2
    // per particle of the others, so counting it lowers the mean.
    EXPECT_LE(r.zc_all, r.zc + 1e-12);
  }
  // Killed while measuring the last instance: the checkpoint of that instance
  // is on disk, its row is not. The resumed run measures it again from the
  // checkpoint and gets the same row.
  {
    const std::string path = o.out_dir + "/trajectory.csv";
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    std::string t = ss.str();
    t.erase(t.rfind('\n', t.size() - 2) + 1);
    std::ofstream(path, std::ios::trunc) << t;
    ASSERT_EQ(read_trajectory(path).rows.size(), 2u);
    const TriaxialSummary third = run_triaxial(o);
    EXPECT_EQ(third.resumed_from, 2);
    EXPECT_EQ(third.instances_done, 3);
    const Trajectory tc = read_trajectory(path);
    ASSERT_EQ(tc.rows.size(), 3u);
    EXPECT_EQ(tc.rows[2].q_over_p, ta.rows[2].q_over_p);
    EXPECT_EQ(tc.rows[2].C11, ta.rows[2].C11);
    EXPECT_EQ(tc.rows[2].zc, ta.rows[2].zc);
  }
  EXPECT_EQ(ta.meta("mu").value_or(""), "0.29999999999999999");
  EXPECT_TRUE(ta.meta("shape").has_value());
  // Under axial compression q/p rises from ~0 and the lateral stress is held.
  EXPECT_LT(std::abs(ta.rows[0].q_over_p), 0.02);
  EXPECT_GT(ta.rows[2].q_over_p, ta.rows[0].q_over_p + 0.02);
  EXPECT_GT(ta.rows[2].eps_q, 0.003 - 1e-4);
  for (const auto& r : ta.rows) EXPECT_LE(r.inertial_number, 1e-2);
  std::filesystem::remove_all(base);
}

// TriaxialOptions::stop (the app's signal flag): asked while loading and at
// every check of an instance's relaxation. A stop at either place leaves only
// the last checkpoint and the rows measured; the resumed runs reach the rows
// of the run never stopped, bit for bit. The calls are counted on an
// uninterrupted run first (the run is deterministic), so that the stops fall
// at known places: the first loading step after instance 1's row, and the last
// relaxation check of instance 3.
TEST(Triaxial, StopAskedWhileLoadingOrRelaxingResumesToTheSameRows) {
  const std::string base = polyelastic::test::temp_path("triaxial_", "stop");
  std::filesystem::remove_all(base);
  TriaxialOptions o = tiny_run();
  long calls = 0;
  std::vector<long> calls_at_row;  // calls of stop() when each row was on disk
  o.stop = [&] {
    ++calls;
    return false;
  };
  o.progress = [&](const TrajectoryRow* row, const std::string&) {
    if (row) calls_at_row.push_back(calls);
  };
  o.out_dir = base + "/a";
  std::filesystem::create_directories(o.out_dir);
  ASSERT_EQ(run_triaxial(o).status, RunStatus::Converged);
  ASSERT_EQ(calls_at_row.size(), 3u);
  // Instance 1 (eps_q = 0) is measured before any loading; instance 3's
  // relaxation ends with a check (static after >= 3 stable checks).
  ASSERT_GT(calls_at_row[0], 3);
  ASSERT_GT(calls_at_row[2] - calls_at_row[1], 3);
  const Trajectory ta = read_trajectory(o.out_dir + "/trajectory.csv");

  o.out_dir = base + "/b";
  std::filesystem::create_directories(o.out_dir);
  const auto stop_at = [&](long n) {
    calls = 0;
    o.stop = [&calls, n] { return ++calls >= n; };  // sticky, as a signal flag
  };
  stop_at(calls_at_row[0] + 1);  // the first loading step after row 1
  const TriaxialSummary s1 = run_triaxial(o);
  EXPECT_EQ(s1.status, RunStatus::NotConverged);
  EXPECT_EQ(s1.instances_done, 1);
  EXPECT_EQ(s1.message.rfind("interrupted at eps_q", 0), 0u) << s1.message;
  EXPECT_NE(s1.message.find("1 of 3 instances measured"), std::string::npos) << s1.message;
  EXPECT_NE(s1.message.find("checkpoint of instance 1 "), std::string::npos) << s1.message;
  EXPECT_EQ(read_trajectory(o.out_dir + "/trajectory.csv").rows.size(), 1u);

  // Resumed from instance 1's checkpoint with its row present, the run loads
  // at once: its call j is call calls_at_row[0] + j of the uninterrupted run.
  o.from.clear();
  stop_at(calls_at_row[2] - calls_at_row[0]);  // instance 3's last relaxation check
  const TriaxialSummary s2 = run_triaxial(o);
  EXPECT_EQ(s2.status, RunStatus::NotConverged);
  EXPECT_EQ(s2.resumed_from, 1);
  EXPECT_EQ(s2.instances_done, 2);
  EXPECT_NE(s2.message.find("2 of 3 instances measured"), std::string::npos) << s2.message;
  EXPECT_NE(s2.message.find("checkpoint of instance 3 "), std::string::npos) << s2.message;
  EXPECT_EQ(read_trajectory(o.out_dir + "/trajectory.csv").rows.size(), 2u);

  o.stop = nullptr;
  const TriaxialSummary s3 = run_triaxial(o);
  EXPECT_EQ(s3.status, RunStatus::Converged) << s3.message;
  EXPECT_EQ(s3.resumed_from, 2);
  const Trajectory tb = read_trajectory(o.out_dir + "/trajectory.csv");
  ASSERT_EQ(tb.rows.size(), 3u);
  expect_same_rows(ta, tb);
  std::filesystem::remove_all(base);
}
