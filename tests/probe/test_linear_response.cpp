#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <Eigen/QR>

#include "polyelastic/common/error.hpp"
#include "polyelastic/probe/linear_response.hpp"

using namespace polyelastic;
using namespace polyelastic::probe;

namespace {

double max_rel_diff(const Voigt6& a, const Voigt6& b) {
  return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

// Sphere contacts by brute force (the test's own construction): every pair of
// centres closer than the sum of the radii, contact point in the middle of the
// overlap, force k_n overlap along the normal.
ContactNetwork spheres(const PeriodicCell& cell, const std::vector<Eigen::Vector3d>& x,
                       const std::vector<double>& radius, double kn, double kt, bool rotations) {
  ContactNetwork net;
  net.cell = cell;
  net.positions = x;
  for (double r : radius) net.volumes.push_back(4.0 / 3.0 * M_PI * r * r * r);
  const int n = static_cast<int>(x.size());
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const Eigen::Vector3d l = cell.minimum_image(x[j] - x[i]);
      const double d = l.norm(), overlap = radius[i] + radius[j] - d;
      if (overlap <= 0) continue;
      ContactPoint c;
      c.i = i;
      c.j = j;
      c.branch = l;
      c.normal = l / d;
      c.ri = (radius[i] - 0.5 * overlap) * c.normal;
      c.rj = c.ri - l;
      c.overlap = overlap;
      c.kn = kn;
      c.kt = kt;
      c.force = kn * overlap * c.normal;
      net.points.push_back(c);
    }
  net.rotations = rotations;
  net.frictional = kt > 0;
  net.mean_diameter = 2 * radius[0];
  return net;
}

// FCC crystal of nc^3 cubic cells of side a (4 spheres each) with radius 1/2:
// nearest neighbours at a / sqrt(2) < 1 overlap.
ContactNetwork fcc(int nc, double a, double kn, double kt, bool rotations) {
  std::vector<Eigen::Vector3d> x;
  const Eigen::Vector3d basis[4] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  for (int i = 0; i < nc; ++i)
    for (int j = 0; j < nc; ++j)
      for (int k = 0; k < nc; ++k)
        for (const auto& b : basis) x.push_back(a * (Eigen::Vector3d(i, j, k) + b));
  return spheres(PeriodicCell::cubic(nc * a), x, std::vector<double>(x.size(), 0.5), kn, kt,
                 rotations);
}

ContactNetwork simple_cubic(int nc, double a, double kn, double kt, bool rotations) {
  std::vector<Eigen::Vector3d> x;
  for (int i = 0; i < nc; ++i)
    for (int j = 0; j < nc; ++j)
      for (int k = 0; k < nc; ++k) x.push_back(a * Eigen::Vector3d(i, j, k));
  return spheres(PeriodicCell::cubic(nc * a), x, std::vector<double>(x.size(), 0.5), kn, kt,
                 rotations);
}

// Affine stiffness of the contact sum written as a tensor, independently of the
// B-matrix code: the energy of one point under a homogeneous strain is
// 1/2 l^2 [k_n (n.eps.n)^2 + k_t (|eps n|^2 - (n.eps.n)^2)], whose second
// derivative is
//   C_abcd = l^2 [k_n n_a n_b n_c n_d
//                 + k_t (1/4 (d_ac n_b n_d + d_ad n_b n_c + d_bc n_a n_d + d_bd n_a n_c)
//                        - n_a n_b n_c n_d)] / V;
// with engineering shears the Voigt entry (ab, cd) is C_abcd.
Voigt6 affine_tensor_sum(const ContactNetwork& net) {
  const int va[6] = {0, 1, 2, 1, 2, 0}, vb[6] = {0, 1, 2, 2, 0, 1};
  Voigt6 C = Voigt6::Zero();
  for (const auto& c : net.points) {
    const Eigen::Vector3d& n = c.normal;
    const double l2 = c.branch.squaredNorm();
    for (int I = 0; I < 6; ++I)
      for (int J = 0; J < 6; ++J) {
        const int a = va[I], b = vb[I], cc = va[J], d = vb[J];
        auto del = [](int p, int q) { return p == q ? 1.0 : 0.0; };
        const double nnnn = n[a] * n[b] * n[cc] * n[d];
        const double t = 0.25 * (del(a, cc) * n[b] * n[d] + del(a, d) * n[b] * n[cc] +
                                 del(b, cc) * n[a] * n[d] + del(b, d) * n[a] * n[cc]) -
                         nnnn;
        C(I, J) += l2 * (c.kn * nnnn + c.kt * t);
      }
  }
  return C / net.cell.volume();
}

// A disordered frictional network with polyhedron-like contacts: contact
// points off the line of centres and normals off the branch direction.
ContactNetwork disordered(int np, unsigned seed, double cutoff = 1.35) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double L = std::cbrt(np / 0.9);
  ContactNetwork net;
  net.cell = PeriodicCell(Eigen::Matrix3d{{L, 0.1 * L, 0}, {0, 0.95 * L, 0.05 * L}, {0, 0, L}});
  for (int k = 0; k < np; ++k) {
    net.positions.push_back(net.cell.to_cartesian(Eigen::Vector3d(u(rng), u(rng), u(rng))));
    net.volumes.push_back(M_PI / 6);
  }
  for (int i = 0; i < np; ++i)
    for (int j = i + 1; j < np; ++j) {
      const Eigen::Vector3d l = net.cell.minimum_image(net.positions[j] - net.positions[i]);
      if (l.norm() > cutoff) continue;
      ContactPoint c;
      c.i = i;
      c.j = j;
      c.branch = l;
      const Eigen::Vector3d jitter(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
      c.normal = (l.normalized() + 0.3 * jitter).normalized();
      const Eigen::Vector3d cp = 0.5 * l + 0.2 * Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
      c.ri = cp;
      c.rj = cp - l;
      c.kn = 0.5 + u(rng);
      c.kt = 0.7 * c.kn;
      c.overlap = 0.01;
      c.force = c.overlap * c.kn * c.normal;
      net.points.push_back(c);
    }
  net.rotations = true;
  net.frictional = true;
  return net;
}

// Independent reference: the Jacobian of the relative displacement of every
// contact point by central differences of the finite kinematics (rotation
// matrices of the particles, the cell deformed by I + eps), then the dense
// quadratic form and its Schur complement with a pseudo-inverse (complete
// orthogonal decomposition): no pinning, no deflation, no sparse solver.
struct DenseReference {
  Voigt6 C;
  Eigen::VectorXd q_zz;  // 6 N displacement (u, theta per particle) for e_zz = 1
};

DenseReference dense_reference(const ContactNetwork& net, bool rotations) {
  const int np = net.n_particles(), nc = static_cast<int>(net.points.size());
  const int nq = 6 * np;
  auto strain = [](const Eigen::Matrix<double, 6, 1>& e) {
    Eigen::Matrix3d eps;
    eps << e[0], 0.5 * e[5], 0.5 * e[4], 0.5 * e[5], e[1], 0.5 * e[3], 0.5 * e[4], 0.5 * e[3], e[2];
    return eps;
  };
  auto delta = [&](const Eigen::VectorXd& z) {  // z = (q, e)
    Eigen::VectorXd d(3 * nc);
    const Eigen::Matrix<double, 6, 1> e = z.tail<6>();
    const Eigen::Matrix3d F = Eigen::Matrix3d::Identity() + strain(e);
    for (int c = 0; c < nc; ++c) {
      const ContactPoint& p = net.points[c];
      auto rotation = [&](int k) {
        const Eigen::Vector3d th = z.segment<3>(6 * k + 3);
        if (!rotations || th.norm() == 0) return Eigen::Matrix3d(Eigen::Matrix3d::Identity());
        return Eigen::AngleAxisd(th.norm(), th.normalized()).toRotationMatrix();
      };
      // contact point of j minus contact point of i, after the motion, minus before (0)
      const Eigen::Vector3d lnew = F * p.branch + z.segment<3>(6 * p.j) - z.segment<3>(6 * p.i);
      d.segment<3>(3 * c) = lnew + rotation(p.j) * p.rj - rotation(p.i) * p.ri;
    }
    return d;
  };
  const double h = 1e-6;
  Eigen::MatrixXd J(3 * nc, nq + 6);
  Eigen::VectorXd z = Eigen::VectorXd::Zero(nq + 6);
  for (int k = 0; k < nq + 6; ++k) {
    Eigen::VectorXd zp = z, zm = z;
    zp[k] += h;
    zm[k] -= h;
    J.col(k) = (delta(zp) - delta(zm)) / (2 * h);
  }
  Eigen::MatrixXd Kbig = Eigen::MatrixXd::Zero(3 * nc, 3 * nc);
  for (int c = 0; c < nc; ++c) {
    const auto& p = net.points[c];
    const Eigen::Matrix3d nn = p.normal * p.normal.transpose();
    Kbig.block<3, 3>(3 * c, 3 * c) = p.kn * nn + p.kt * (Eigen::Matrix3d::Identity() - nn);
  }
  const Eigen::MatrixXd G = J.leftCols(nq), B = J.rightCols(6);
  const Eigen::MatrixXd H = G.transpose() * Kbig * G, Xi = G.transpose() * Kbig * B;
  const Eigen::MatrixXd A = B.transpose() * Kbig * B;
  Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(H);
  cod.setThreshold(1e-10);
  const Eigen::MatrixXd X = cod.solve(Xi);
  DenseReference ref;
  ref.C = (A - Xi.transpose() * X) / net.cell.volume();
  ref.C = 0.5 * (ref.C + ref.C.transpose()).eval();
  ref.q_zz = -X.col(2);
  return ref;
}

}  // namespace

TEST(LinearResponse, AffineOperatorIsTheStrainActingOnTheBranch) {
  const Eigen::Vector3d l(0.3, -0.7, 1.1);
  Eigen::Matrix<double, 6, 1> e;
  e << 0.1, -0.2, 0.3, 0.4, -0.5, 0.6;
  Eigen::Matrix3d eps;
  eps << e[0], e[5] / 2, e[4] / 2, e[5] / 2, e[1], e[3] / 2, e[4] / 2, e[3] / 2, e[2];
  EXPECT_LT((affine_operator(l) * e - eps * l).norm(), 1e-15);
}

TEST(LinearResponse, FccNormalSpringsMatchesClosedForm) {
  // Nearest neighbours at l = a/sqrt(2): 6 bonds per sphere along <110>,
  // V = a^3/4 per sphere: C11 = 2 k_n l^2 / (a^3/4) * (1/2 . 1/2 ... ) worked
  // out from sum n_x^4 = 1, sum n_x^2 n_y^2 = 1/2 over the 6 bonds:
  // C11 = 4 k_n l^2 / a^3 = 2 k_n / a, C12 = C44 = k_n / a.
  const double a = std::sqrt(2.0) * 0.999;
  const auto net = fcc(3, a, 1.0, 0.0, false);
  ASSERT_EQ(net.points.size(), 108u * 6u);
  const auto r = linear_response(net);
  EXPECT_EQ(r.summary.status, LinearResponseStatus::Ok);
  EXPECT_FALSE(r.summary.rotations);
  const double C11 = 2.0 / a, C12 = 1.0 / a;
  EXPECT_NEAR(r.voigt(kXX, kXX) / C11, 1.0, 1e-10);
  EXPECT_NEAR(r.voigt(kZZ, kZZ) / C11, 1.0, 1e-10);
  EXPECT_NEAR(r.voigt(kXX, kYY) / C12, 1.0, 1e-10);
  EXPECT_NEAR(r.voigt(kYZ, kYZ) / C12, 1.0, 1e-10);
  EXPECT_NEAR(r.voigt(kXX, kYZ), 0.0, 1e-12);
  EXPECT_NEAR(r.ti.K(), (C11 + 2 * C12) / 3, 1e-10);
}

TEST(LinearResponse, FccWithTangentialSpringsAndRotationsIsAffine) {
  // A cubic Bravais lattice: forces cancel on every sphere (contacts at +/- l)
  // and so do torques, sum_l l x (eps l) = 0 because sum_l l l^T is isotropic;
  // neither translations nor rotations relax, C is the affine contact sum.
  const double a = std::sqrt(2.0) * 0.995;
  const auto net = fcc(3, a, 1.0, 0.8, true);
  const auto r = linear_response(net);
  EXPECT_TRUE(r.summary.rotations);
  EXPECT_EQ(r.summary.n_rattlers, 0);
  const Voigt6 expected = affine_tensor_sum(net);
  EXPECT_LT(max_rel_diff(r.voigt, expected), 1e-6);
  EXPECT_LT(max_rel_diff(r.voigt, expected), 1e-10);  // in fact to rounding
  std::printf("FCC k_t = 0.8: |C - C_affine|/|C| = %.2e\n", max_rel_diff(r.voigt, expected));
  for (int k = 0; k < 6; ++k) {
    EXPECT_LT(r.translations[k].cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_LT(r.rotations[k].cwiseAbs().maxCoeff(), 1e-10);
  }
  // Cubic symmetry: TI about z with C22 = C11, C44 = C55, Eq. 6 fails as it
  // must for a cubic (not isotropic) crystal: C22 - C23 - 2 C44 = C11 - C12 - 2 C44.
  EXPECT_NEAR(r.ti.C11, r.ti.C22, 1e-12);
  EXPECT_NEAR(r.ti.C44, r.ti.C55, 1e-12);
  EXPECT_NEAR(r.sym_residual, (expected(0, 0) - expected(0, 1) - 2 * expected(5, 5)) / expected(5, 5), 1e-9);
  // Eq. 30: no non-affine part, so the reported xi vanishes; the literal
  // formula equals its affine value over the bonds.
  EXPECT_NEAR(r.nonaffinity.xi, 0.0, 1e-10);
  EXPECT_NEAR(r.nonaffinity.xi_nonaffine, 0.0, 1e-10);
  EXPECT_NEAR(r.nonaffinity.xi_literal, r.nonaffinity.xi_affine, 1e-10);
  // Per sphere: 6 bonds with |n_z| = 1/sqrt2 (4 of them) or 0 (2): mean sqrt2/3,
  // mean square 1/3, literal xi = sqrt(1/3 - 2/9) / (sqrt2/3) = 1/sqrt2.
  EXPECT_EQ(r.nonaffinity.n_pairs, 108 * 6);
  EXPECT_NEAR(r.nonaffinity.mean, std::sqrt(2.0) / 3, 1e-12);
  EXPECT_NEAR(r.nonaffinity.mean_affine, std::sqrt(2.0) / 3, 1e-12);
  EXPECT_NEAR(r.nonaffinity.xi_literal, 1 / std::sqrt(2.0), 1e-12);
  // The prestress check on an affine field, from the contact sum directly:
  // Delta = eps l for each unit strain (engineering shears: eps_ab = 1/2).
  double expected_ratio = 0;
  for (int k = 0; k < 6; ++k) {
    Eigen::Matrix3d eps = Eigen::Matrix3d::Zero();
    if (k < 3) {
      eps(k, k) = 1;
    } else {
      const int row = (k + 1) % 3, col = (k + 2) % 3;  // yz, zx, xy
      eps(row, col) = eps(col, row) = 0.5;
    }
    double el = 0, geo = 0;
    for (const auto& c : net.points) {
      const Eigen::Vector3d d = eps * c.branch;
      const double dn = d.dot(c.normal);
      el += c.kn * dn * dn + c.kt * (d - dn * c.normal).squaredNorm();
      geo += c.force.norm() / c.branch.norm() * (d - dn * c.normal).squaredNorm();
    }
    expected_ratio = std::max(expected_ratio, geo / el);
  }
  EXPECT_GT(expected_ratio, 0);
  EXPECT_NEAR(r.summary.prestress_ratio, expected_ratio, 1e-12 * expected_ratio);
  // Of the order of the overlap over the branch (f/l over k_n): an affine field is no warning.
  EXPECT_LT(r.summary.prestress_ratio, kPrestressRatioWarning);
}

TEST(LinearResponse, SimpleCubicTranslationsOnly) {
  // Bonds along the axes, l = a: C11 = k_n / a, C12 = 0, C44 = k_t / (2 a).
  const double a = 0.99;
  const auto net = simple_cubic(4, a, 1.0, 0.8, false);
  const auto r = linear_response(net);
  EXPECT_FALSE(r.summary.rotations);
  EXPECT_NEAR(r.ti.C11 * a, 1.0, 1e-10);
  EXPECT_NEAR(r.ti.C22 * a, 1.0, 1e-10);
  EXPECT_NEAR(r.ti.C12, 0.0, 1e-12);
  EXPECT_NEAR(r.ti.C23, 0.0, 1e-12);
  EXPECT_NEAR(r.ti.C44 * 2 * a / 0.8, 1.0, 1e-10);
  EXPECT_NEAR(r.ti.C55 * 2 * a / 0.8, 1.0, 1e-10);
  EXPECT_LT(max_rel_diff(r.voigt, affine_tensor_sum(net)), 1e-10);
}

TEST(LinearResponse, FrictionlessSimpleCubicIsFloppy) {
  // Central springs on a simple cubic lattice: whole planes slide freely
  // (C44 = 0, zero modes of H): must fail loudly, not return a number.
  const auto net = simple_cubic(4, 0.99, 1.0, 0.0, false);
  EXPECT_THROW(linear_response(net), NumericalError);
}

TEST(LinearResponse, FrictionalSimpleCubicHasGearModes) {
  // With rotations the bipartite lattice admits counter-rotating "gears"
  // (theta alternating in sign): zero tangential displacement at every
  // contact, a zero mode spread over the whole network.
  const auto net = simple_cubic(4, 0.99, 1.0, 0.8, true);
  LinearResponseOptions opt;
  opt.solver = LinearSolver::SimplicialLDLT;
  EXPECT_THROW(linear_response(net, opt), NumericalError);
  // CG never enters the null space (Xi is orthogonal to it) and returns the
  // pseudo-inverse response, here the affine one of a cubic Bravais lattice.
  opt.solver = LinearSolver::ConjugateGradient;
  const auto r = linear_response(net, opt);
  EXPECT_LT(max_rel_diff(r.voigt, affine_tensor_sum(net)), 1e-8);
}

TEST(LinearResponse, UnderconstrainedNetworkFailsTheMaxwellCountForEverySolver) {
  const auto net = disordered(40, 2, 0.9);  // about 2.8 contacts per particle
  LinearResponseOptions opt;
  opt.rattler_min_contacts = 0;
  for (const char* s : {"auto", "ldlt", "cg", "cg-ic"}) {
    opt.solver = linear_solver_from_name(s);
    EXPECT_THROW(linear_response(net, opt), NumericalError) << s;
  }
}

TEST(LinearResponse, FrictionlessSpheresDropDecoupledRotations) {
  const double a = std::sqrt(2.0) * 0.999;
  const auto with = linear_response(fcc(2, a, 1.0, 0.0, true));
  const auto without = linear_response(fcc(2, a, 1.0, 0.0, false));
  EXPECT_FALSE(with.summary.rotations);
  EXPECT_EQ(with.summary.n_dof, without.summary.n_dof);
  EXPECT_LT(max_rel_diff(with.voigt, without.voigt), 1e-14);
}

TEST(LinearResponse, DisorderedMatchesDenseFiniteDifferenceMinimisation) {
  const auto net = disordered(30, 7);
  LinearResponseOptions opt;
  opt.rattler_min_contacts = 0;  // keep everything: the dense reference has no rule
  const auto r = linear_response(net, opt);
  const auto ref = dense_reference(net, true);
  // Non-affine relaxation is substantial here (C well below the affine sum).
  const Voigt6 affine = affine_tensor_sum(net);
  EXPECT_GT(max_rel_diff(r.voigt, affine), 0.05);
  EXPECT_LT(max_rel_diff(r.voigt, ref.C), 1e-8);
  // Same non-affine field up to a rigid translation.
  Eigen::Vector3d shift = Eigen::Vector3d::Zero();
  for (int p = 0; p < net.n_particles(); ++p)
    shift += ref.q_zz.segment<3>(6 * p) - r.translations[kZZ].row(p).transpose();
  shift /= net.n_particles();
  double dmax = 0, qmax = 0;
  for (int p = 0; p < net.n_particles(); ++p) {
    const Eigen::Vector3d du = ref.q_zz.segment<3>(6 * p) - shift - r.translations[kZZ].row(p).transpose();
    const Eigen::Vector3d dt = ref.q_zz.segment<3>(6 * p + 3) - r.rotations[kZZ].row(p).transpose();
    dmax = std::max({dmax, du.cwiseAbs().maxCoeff(), dt.cwiseAbs().maxCoeff()});
    qmax = std::max(qmax, ref.q_zz.segment<6>(6 * p).cwiseAbs().maxCoeff());
  }
  EXPECT_GT(qmax, 1e-2);
  EXPECT_LT(dmax / qmax, 1e-7);
  EXPECT_GT(r.nonaffinity.xi_nonaffine, 0.01);
  // The reported xi is the non-affine spread over the imposed strain: the
  // literal denominator times xi_nonaffine.
  EXPECT_NEAR(r.nonaffinity.xi, r.nonaffinity.xi_nonaffine * r.nonaffinity.mean, 1e-12);
  EXPECT_GT(r.nonaffinity.top_percent_share, 0.0);
  EXPECT_LE(r.nonaffinity.top_percent_share, 1.0);
  std::printf("disordered N=30: |C - C_dense|/|C| = %.2e, |C - C_affine|/|C| = %.3f, field diff %.2e, "
              "xi = %.4f (literal %.4f, affine %.4f, non-affine %.4f), %d local modes, %s\n",
              max_rel_diff(r.voigt, ref.C), max_rel_diff(r.voigt, affine), dmax / qmax,
              r.nonaffinity.xi, r.nonaffinity.xi_literal, r.nonaffinity.xi_affine,
              r.nonaffinity.xi_nonaffine, r.summary.n_local_modes, r.summary.message.c_str());
}

TEST(LinearResponse, CgAgreesWithLdlt) {
  const auto net = disordered(40, 3);
  LinearResponseOptions opt;
  opt.rattler_min_contacts = 0;
  opt.solver = LinearSolver::SimplicialLDLT;
  const auto ldlt = linear_response(net, opt);
  EXPECT_EQ(ldlt.summary.solver, "ldlt");
  opt.solver = LinearSolver::ConjugateGradient;
  const auto cg = linear_response(net, opt);
  EXPECT_GT(cg.summary.iterations, 1);
  EXPECT_LT(max_rel_diff(cg.voigt, ldlt.voigt), 1e-9);
  opt.solver = linear_solver_from_name("cg-ic");
  const auto ic = linear_response(net, opt);
  EXPECT_LT(max_rel_diff(ic.voigt, ldlt.voigt), 1e-9);
  std::printf("N=40: CG-IC %d iterations\n", ic.summary.iterations);
  std::printf("N=40: CG %d iterations, |C_cg - C_ldlt|/|C| = %.2e\n", cg.summary.iterations,
              max_rel_diff(cg.voigt, ldlt.voigt));
}

// A CG that does not converge (here: held to 3 iterations) gives way to LDL^T
// when auto chose it, with the same moduli; chosen by the user, it fails and
// names the solvers to try.
TEST(LinearResponse, StalledCgChosenByAutoGivesWayToLdlt) {
  const auto net = disordered(40, 3);  // with tangential springs: auto picks cg
  LinearResponseOptions opt;
  opt.rattler_min_contacts = 0;
  opt.solver = LinearSolver::SimplicialLDLT;
  const auto ldlt = linear_response(net, opt);
  opt.solver = LinearSolver::Auto;
  const auto autod = linear_response(net, opt);
  ASSERT_EQ(autod.summary.solver, "cg");
  opt.cg_max_iterations = 3;
  const auto fallback = linear_response(net, opt);
  EXPECT_EQ(fallback.summary.solver, "ldlt (cg did not converge)");
  EXPECT_EQ(fallback.voigt, ldlt.voigt);
  opt.solver = LinearSolver::ConjugateGradient;
  try {
    linear_response(net, opt);
    ADD_FAILURE() << "a stalled CG chosen by the user did not fail";
  } catch (const NumericalError& e) {
    EXPECT_NE(std::string(e.what()).find("did not converge"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("try --solver cg-ic or ldlt"), std::string::npos) << e.what();
  }
}

TEST(LinearResponse, RigidRotationOfThePackingRotatesTheModuli) {
  const auto net = disordered(30, 11);
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -0.5).normalized()).toRotationMatrix();
  ContactNetwork rot = net;
  rot.cell = PeriodicCell(R * net.cell.h());
  for (auto& x : rot.positions) x = R * x;
  for (auto& c : rot.points) {
    c.branch = R * c.branch;
    c.normal = R * c.normal;
    c.ri = R * c.ri;
    c.rj = R * c.rj;
    c.force = R * c.force;
  }
  LinearResponseOptions opt;
  opt.rattler_min_contacts = 0;
  const auto a = linear_response(net, opt), b = linear_response(rot, opt);
  EXPECT_LT(max_rel_diff(b.voigt, rotate(a.voigt, R)), 1e-9);
}

TEST(LinearResponse, RattlersAreRemovedWithoutChangingTheModuli) {
  const auto base = disordered(30, 5);
  ContactNetwork net = base;
  const int free = net.n_particles(), single = free + 1;
  net.positions.push_back(Eigen::Vector3d(0.1, 0.2, 0.3));
  net.positions.push_back(Eigen::Vector3d(0.4, 0.5, 0.6));
  net.volumes.push_back(M_PI / 6);
  net.volumes.push_back(M_PI / 6);
  ContactPoint c = net.points.front();
  c.i = single;
  c.j = 0;
  c.branch = net.cell.minimum_image(net.positions[0] - net.positions[single]);
  c.normal = c.branch.normalized();
  c.ri = 0.5 * c.branch;
  c.rj = c.ri - c.branch;
  net.points.push_back(c);
  const auto r = linear_response(net);
  LinearResponseOptions keep;
  keep.rattler_min_contacts = 0;
  const auto ref = linear_response(base, keep);
  EXPECT_EQ(r.summary.n_rattlers, 2);
  EXPECT_TRUE(r.removed[free]);
  EXPECT_TRUE(r.removed[single]);
  EXPECT_EQ(r.summary.n_contacts_dropped, 1);
  EXPECT_EQ(r.translations[kZZ].row(free).norm(), 0.0);
  EXPECT_LT(max_rel_diff(r.voigt, ref.voigt), 1e-12);
}

TEST(LinearResponse, LocalMechanismOfATwoContactParticleIsDeflatedExactly) {
  // A frictional particle held at two contact points can still spin about the
  // line through them: an exact zero mode of H, removed without bias.
  ContactNetwork net = disordered(30, 5);
  const int extra = net.n_particles();
  net.positions.push_back(Eigen::Vector3d(0.2, 0.1, 0.4));
  net.volumes.push_back(M_PI / 6);
  for (int nb : {0, 1}) {
    ContactPoint c = net.points.front();
    c.i = extra;
    c.j = nb;
    c.branch = net.cell.minimum_image(net.positions[nb] - net.positions[extra]);
    c.normal = c.branch.normalized();
    c.ri = 0.5 * c.branch + Eigen::Vector3d(0.05, -0.02, 0.03);
    c.rj = c.ri - c.branch;
    net.points.push_back(c);
  }
  LinearResponseOptions opt;
  opt.rattler_min_contacts = 0;
  const auto r = linear_response(net, opt);
  EXPECT_GE(r.summary.n_local_modes, 1);
  const double d = max_rel_diff(r.voigt, dense_reference(net, true).C);
  EXPECT_LT(d, 1e-8);
  std::printf("two-contact particle: %d local modes, |C - C_dense|/|C| = %.2e\n",
              r.summary.n_local_modes, d);
}

TEST(LinearResponse, SlidingPointsLoseTangentialStiffnessOnRequest) {
  ContactNetwork net = disordered(30, 9, 1.5);
  ContactNetwork stick = net;
  for (std::size_t k = 0; k < net.points.size(); k += 3) {
    net.points[k].sliding = true;
    stick.points[k].kt = 0;
  }
  LinearResponseOptions opt;
  opt.rattler_min_contacts = 0;
  const auto sticking = linear_response(net, opt);
  opt.sliding_drops_tangential = true;
  const auto sliding = linear_response(net, opt);
  const auto reference = linear_response(stick, opt);
  EXPECT_LT(max_rel_diff(sliding.voigt, reference.voigt), 1e-12);
  EXPECT_GT(max_rel_diff(sticking.voigt, sliding.voigt), 1e-3);
}

TEST(LinearResponse, EmptyAndInvalidNetworksAreRejected) {
  ContactNetwork net = fcc(2, std::sqrt(2.0) * 1.001, 1.0, 0.0, false);  // no overlap
  ASSERT_TRUE(net.points.empty());
  EXPECT_THROW(linear_response(net), ConfigError);
  net = disordered(20, 1);
  net.points[0].j = net.points[0].i;
  EXPECT_THROW(linear_response(net), ConfigError);
  LinearResponseOptions bad;
  bad.pivot_tol = 0;
  EXPECT_THROW(bad.validate(), ConfigError);
  EXPECT_THROW(linear_solver_from_name("qr"), ConfigError);
}

TEST(LinearResponse, AllRattlersIsNumericalError) {
  // Four spheres in a chain: every particle has < 4 neighbours (frictionless rule).
  auto net = fcc(2, std::sqrt(2.0) * 0.99, 1.0, 0.0, false);
  net.points.resize(3);
  EXPECT_THROW(linear_response(net), NumericalError);
}
