// OpenMP in the linear response: two threads give the same moduli as one
// (bit for bit: each thread solves whole right-hand sides with the same
// arithmetic), and both agree with the direct LDLT solve.
#include <gtest/gtest.h>

#include "polyelastic/io/lammps_dump.hpp"
#include "polyelastic/probe/linear_response.hpp"

using namespace polyelastic;

namespace {

ContactNetwork shipped_network(double alpha_t) {
  const io::SpherePacking p =
      io::read_lammps_dump(std::string(POLYELASTIC_SOURCE_DIR) + "/data/examples/jammed-spheres-N250.dump");
  io::SphereNetworkOptions o;
  o.alpha_t = alpha_t;
  o.frictional = alpha_t > 0;
  return io::sphere_network(p, o);
}

}  // namespace

TEST(Threads, ConjugateGradientTwoThreadsEqualsOne) {
  for (double alpha_t : {0.0, 0.8}) {
    const ContactNetwork net = shipped_network(alpha_t);
    probe::LinearResponseOptions o;
    o.solver = probe::LinearSolver::ConjugateGradient;
    o.threads = 1;
    const probe::LinearResponse one = probe::linear_response(net, o);
    o.threads = 2;
    const probe::LinearResponse two = probe::linear_response(net, o);
    EXPECT_EQ(one.voigt, two.voigt) << "alpha_t " << alpha_t;
    EXPECT_EQ(one.summary.iterations, two.summary.iterations);
    EXPECT_EQ(one.nonaffinity.xi, two.nonaffinity.xi);
    o.solver = probe::LinearSolver::SimplicialLDLT;
    o.threads = 1;
    const probe::LinearResponse direct = probe::linear_response(net, o);
    EXPECT_LT((two.voigt - direct.voigt).cwiseAbs().maxCoeff(), 1e-9 * direct.voigt.cwiseAbs().maxCoeff());
  }
  probe::LinearResponseOptions bad;
  bad.threads = 0;
  EXPECT_THROW(bad.validate(), ConfigError);
}
