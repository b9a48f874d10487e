// Writes the shipped synthetic example trajectories:
//   make_synthetic_trajectories [OUT_DIR]   (default: data/examples of the source tree)
// Four files synthetic-dodecahedra-mu{0.1,0.2,0.4,0.8}.csv: Eq. 29 with the
// paper's Table 1 dodecahedra parameters (as printed), 1 % / 2 % Gaussian
// relative noise, 40 pre-peak rows and 15 post-peak rows per file whose moduli
// rise up to 8 % above the model (softening regime). Seed 2026. SYNTHETIC DATA.
#include <cstdio>
#include <string>

#include "polyelastic/model/trajectory.hpp"
#include "synthetic.hpp"

int main(int argc, char** argv) {
  using namespace polyelastic;
  const std::string dir = argc > 1 ? argv[1] : std::string(POLYELASTIC_SOURCE_DIR) + "/data/examples";
  const auto trajs = synthetic::make_campaign(synthetic::paper_dodecahedra(),
                                              synthetic::campaign_paths(40, 15, 0.08),
                                              synthetic::default_sigma_rel(), 2026);
  for (const auto& t : trajs) {
    const std::string path = dir + "/synthetic-dodecahedra-mu" + t.metadata.at("mu") + ".csv";
    try {
      write_trajectory(path, t);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "make_synthetic_trajectories: %s\n", e.what());
      return 1;
    }
    std::printf("wrote %s (%zu rows)\n", path.c_str(), t.rows.size());
  }
  return 0;
}
