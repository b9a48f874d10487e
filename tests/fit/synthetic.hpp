#pragma once
// Synthetic trajectories for the fit tests and the shipped example
// (data/examples/synthetic-*.csv): Eq. 29 evaluated along made-up but
// realistic triaxial paths (Phi Z_c from ~7.3 down to ~4.4, a_c from 0 up to
// ~0.4, as for the paper's dodecahedra), with independent Gaussian relative
// noise on each of C11..C55. NOT DEM data: the kinematics and microstructure
// columns are illustrative, only the moduli follow the model exactly.
#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "polyelastic/model/model.hpp"
#include "polyelastic/model/trajectory.hpp"

namespace polyelastic::synthetic {

/// Portable normal deviates: mt19937_64 is specified bit for bit by the
/// standard, std::normal_distribution is not, so Box-Muller is done here.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}
  double uniform();  ///< in (0, 1)
  double gauss();    ///< N(0, 1)

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0;
};

/// Paper Table 1, "Simulation (dodecahedra)", as printed (its own gauge).
ModelParameters paper_dodecahedra();
/// The dodecahedra row made to satisfy every relation the constrained fit
/// imposes: Eq. 6 (r44, s44 from r22 - r23, s22 - s23), sum_w s = 0 (s11
/// adjusted) and the gauge sum_w r = 1.
ModelParameters consistent_dodecahedra();

/// One triaxial path: pre-peak rows from the isotropic state (a_c = 0) to the
/// q/p peak (strictly rising q/p), then post-peak rows (strictly falling q/p).
struct PathSpec {
  double mu = 0.1;          ///< friction: the 'mu' metadata, and Eq. 29's mu when p has a friction slope t
  double phi_zc0 = 7.3;     ///< Phi Z_c at the isotropic start
  double phi_zc_peak = 5.6;  ///< at the peak
  double ac_peak = 0.22;    ///< a_c at the peak
  double eps_peak = 0.05;   ///< eps_q at the peak
  int n_pre = 40;           ///< rows up to and including the peak
  int n_post = 15;          ///< rows after the peak
  /// Relative excess of every modulus over Eq. 29 at the last post-peak row
  /// (growing linearly from the peak): the softening regime where the paper's
  /// data lie above the model (Sect. 6.2). Pre-peak rows follow Eq. 29 exactly.
  double post_peak_excess = 0.0;
};

/// The four frictions of the campaign (mu = 0.1, 0.2, 0.4, 0.8), with peak
/// states in the paper's range for dodecahedra.
std::vector<PathSpec> campaign_paths(int n_pre, int n_post, double post_peak_excess);

/// Relative noise used throughout the tests: 1 % on C11 C22 C44 C55 and 2 %
/// on the small moduli C12 C23 (different on purpose, so that per-modulus
/// variance estimation is exercised).
std::array<double, 6> default_sigma_rel();

Trajectory make_trajectory(const ModelParameters& p, const PathSpec& path,
                           const std::array<double, 6>& sigma_rel, Rng& rng,
                           const std::string& shape = "dodecahedron", double alpha_t = 0.8,
                           std::uint64_t seed_label = 0);

std::vector<Trajectory> make_campaign(const ModelParameters& p, const std::vector<PathSpec>& paths,
                                      const std::array<double, 6>& sigma_rel, std::uint64_t seed);

}  // namespace polyelastic::synthetic
