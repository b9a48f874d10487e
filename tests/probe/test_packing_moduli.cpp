#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "polyelastic/common/error.hpp"
#include "polyelastic/probe/packing_moduli.hpp"

using namespace polyelastic;
using namespace polyelastic::probe;

namespace {
const std::string kShipped =
    std::string(POLYELASTIC_SOURCE_DIR) + "/data/examples/jammed-spheres-N250.dump";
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
  const std::string path = testing::TempDir() + "/no_contacts.dump";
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
