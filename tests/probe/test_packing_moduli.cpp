#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <vector>

#include "polyelastic/common/error.hpp"
#include "polyelastic/io/lammps_dump.hpp"
#include "polyelastic/micro/microstructure.hpp"
#include "polyelastic/probe/packing_moduli.hpp"
#include "polyelastic/probe/ti_probes.hpp"
#include "support/net_forces.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;
using namespace polyelastic::probe;

namespace {
const std::string kShipped =
    std::string(POLYELASTIC_SOURCE_DIR) + "/data/examples/jammed-spheres-N250.dump";
// The static N = 27 000 packing of data/packings/README.md and its target pressure.
const std::string kLargePacking = "isotropic-N27000-1.dump";
constexpr double kLargePackingPressure = 1e-4;
}

TEST(PackingModuli, ShippedJammedPacking) {
  PackingModuliOptions opt;
  const auto r = packing_moduli(kShipped, opt);
  EXPECT_EQ(r.n_particles, 250);
  EXPECT_NEAR(r.p_over_estar, 1e-4, 1e-6);
  EXPECT_EQ(r.response.summary.n_rattlers, r.micro.n_rattlers);  // same rule, same set
  EXPECT_TRUE(r.response.summary.rotations);
  // Non-affine relaxation only lowers the energy: K below the affine contact
  // sum K_a = sum_c k_n l^2 / (9 V) (tangential springs do not enter K_a).
  double ka = 0;
  const auto net = io::sphere_network(io::read_lammps_dump(kShipped), opt.contacts);
  for (const auto& c : net.points) ka += c.kn * c.branch.squaredNorm();
  ka /= 9 * net.cell.volume() * r.estar;
  EXPECT_GT(r.ti.K(), 0.5 * ka);
  EXPECT_LT(r.ti.K(), ka);
  // Isotropic packing: the TI entries agree within the finite-size scatter of 250 spheres.
  EXPECT_LT(std::abs(r.ti.C11 / r.ti.C22 - 1), 0.1);
  EXPECT_LT(std::abs(r.ti.C44 / r.ti.C55 - 1), 0.1);
  EXPECT_LT(std::abs(r.micro.ac), 0.1);
  EXPECT_EQ(r.response.summary.solver, "cg");  // auto with rotations
  // LDLT gives the same matrix.
  opt.linear.solver = LinearSolver::SimplicialLDLT;
  const auto cg = packing_moduli(kShipped, opt);
  EXPECT_LT((cg.voigt - r.voigt).cwiseAbs().maxCoeff(), 1e-9 * r.voigt.cwiseAbs().maxCoeff());
  // Frictionless response of a packing at p = 1e-4: shear modulus far below K
  // (G/K ~ Z - Z_iso near jamming), bulk modulus close to the affine value.
  opt.contacts.alpha_t = 0;
  opt.linear.solver = LinearSolver::Auto;
  const auto fl = packing_moduli(kShipped, opt);
  EXPECT_FALSE(fl.response.summary.rotations);
  EXPECT_EQ(fl.response.summary.solver, "ldlt");
  EXPECT_LT(fl.ti.C44 / fl.ti.K(), 0.1);
  EXPECT_GT(fl.ti.K(), 0.5 * ka);
  std::printf("N=250: K/E* = %.4f (affine %.4f), C44/E* = %.4f, Eq.6 residual %.4f, xi = %.4f; "
              "frictionless K = %.4f, G/K = %.4f\n",
              r.ti.K(), ka, r.ti.C44, r.sym_residual, r.response.nonaffinity.xi, fl.ti.K(),
              fl.ti.C44 / fl.ti.K());
}

TEST(PackingModuli, RejectsWhatItCannotDo) {
  PackingModuliOptions opt;
  opt.method = ModuliMethod::Probe;
  try {
    packing_moduli(kShipped, opt);
    ADD_FAILURE() << "probe method accepted for a LAMMPS dump";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("DEM engine"), std::string::npos);
  }
  opt.method = moduli_method_from_name("linear");
  opt.sliding = true;
  EXPECT_THROW(packing_moduli(kShipped, opt), InputError);
  EXPECT_THROW(moduli_method_from_name("static"), ConfigError);
}

TEST(PackingModuli, PackingWithoutContactsIsAnInputError) {
  const std::string path = polyelastic::test::temp_path("packing_moduli_", "no_contacts.dump");
  {
    std::ofstream f(path);
    f << "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 5\n0 5\n0 5\n"
         "ITEM: ATOMS id type x y z radius\n1 1 1 1 1 0.5\n2 1 3 3 3 0.5\n";
  }
  try {
    packing_moduli(path, {});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no contact"), std::string::npos) << e.what();
    EXPECT_EQ(e.file(), path);
  }
  std::remove(path.c_str());
}

// Issue 4 acceptance, "Eq. 6 residual below 1 % at the isotropic state", made
// a statement about what the physics gives (bench/RESULTS.md, docs/moduli.md).
// At an isotropic state (C22 - C23 - 2 C44) / C44 vanishes only in the mean:
// one packing's value is finite-size noise, zero-mean, of rms 7 % at N = 216
// and 2.3 % at N = 1000 with sticking contacts (measured over 22 and 7
// packings, three axes each; ~N^-0.7), so no single packing of a few hundred
// or a thousand spheres is below 1 % by necessity. Here: all seven shipped
// N = 1000 packings (not a selection), every contact sticking, the residual
// about x, y and z. Asserted: the mean of the 21 values is below 1 % and
// within 3 standard errors of zero (no bias), and their spread is that of
// the noise measured at this size (rms between 1 % and 4 %).
TEST(PackingModuli, Eq6ResidualAtTheIsotropicStateIsZeroMeanNoise) {
  PackingModuliOptions opt;
  opt.contacts.alpha_t = 0.8;
  std::vector<double> r;
  for (int k = 1; k <= 7; ++k) {
    const std::string f = std::string(POLYELASTIC_SOURCE_DIR) + "/data/packings/isotropic-N1000-" +
                          std::to_string(k) + ".dump";
    const auto m = packing_moduli(f, opt);
    ASSERT_EQ(m.n_particles, 1000);
    EXPECT_LT(std::abs(m.micro.ac), 0.03) << f;
    const auto ax = sym_residual_axes(m.voigt);
    EXPECT_DOUBLE_EQ(ax[2], m.sym_residual);
    std::printf("N=1000 packing %d: Eq. 6 residual about x %+.4f y %+.4f z %+.4f\n", k, ax[0], ax[1],
                ax[2]);
    r.insert(r.end(), ax.begin(), ax.end());
  }
  double mean = 0, m2 = 0;
  for (double x : r) mean += x;
  mean /= r.size();
  for (double x : r) m2 += x * x;
  const double rms = std::sqrt(m2 / r.size());
  const double sd = std::sqrt((m2 - r.size() * mean * mean) / (r.size() - 1));
  const double se = sd / std::sqrt(double(r.size()));
  std::printf("21 values: mean %+.4f, s.e. %.4f, sd %.4f, rms %.4f\n", mean, se, sd, rms);
  EXPECT_LT(std::abs(mean), 0.01);
  EXPECT_LT(std::abs(mean), 3 * se);
  EXPECT_GT(rms, 0.01);
  EXPECT_LT(rms, 0.04);
}

// Issue 4 acceptance, the same statement for one packing: the noise above falls
// with N (rms 7 % at N = 216, 2.3 % at 1000, 1.1 % at 8000), so a single
// packing is below 1 % about every axis once it is large enough. The shipped
// packing is the first static N = 27 000 packing the protocol made at the
// default p/E* = 1e-4 (seed 1, by decompression from 1e-3; data/packings/
// README.md). Asserted first that the file is that state: 27 000 spheres,
// isotropic, at its pressure, forces balanced on every non-rattler (mean
// |F_i| over mean |f_c| below the protocol's 1e-3; positions are exact) --
// then that all three residuals, every contact sticking (k_t = 0.8 k_n), are
// below 1 %.
TEST(PackingModuli, Eq6ResidualOfOneStaticPackingOf27000SpheresIsBelowOnePercentAboutEveryAxis) {
  const std::string f = std::string(POLYELASTIC_SOURCE_DIR) + "/data/packings/" + kLargePacking;
  PackingModuliOptions opt;
  opt.contacts.alpha_t = 0.8;
  const ContactNetwork net = io::sphere_network(io::read_lammps_dump(f), opt.contacts);
  ASSERT_EQ(net.n_particles(), 27000);
  const auto m = network_moduli(net, net.n_particles(), f, opt);
  EXPECT_NEAR(m.p_over_estar / kLargePackingPressure, 1, 0.01);
  EXPECT_LT(std::abs(m.micro.ac), 0.01);
  // Force balance of the file itself (exact positions; overlaps ~1e-4 d).
  const auto forces = polyelastic::test::net_forces(net);
  double unbalanced = 0;
  int n = 0;
  for (int i = 0; i < net.n_particles(); ++i) {
    if (m.micro.rattler[i]) continue;
    unbalanced += forces.total[i].norm();
    ++n;
  }
  const double ratio = (unbalanced / n) / forces.mean_contact_force;
  EXPECT_LT(ratio, 1e-3);
  const auto ax = sym_residual_axes(m.voigt);
  std::printf("N=27000: p/E* %.5g, Phi %.5f, Z' %.4f, a_c %+.5f, unbalanced %.2e; "
              "Eq. 6 residual about x %+.4f y %+.4f z %+.4f\n",
              m.p_over_estar, m.micro.phi, m.micro.z_nonrattler, m.micro.ac, ratio, ax[0], ax[1],
              ax[2]);
  for (int a = 0; a < 3; ++a) EXPECT_LT(std::abs(ax[a]), 0.01) << "axis " << a;
}
