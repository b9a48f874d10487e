// `polyelastic emt`: the effective-medium-theory parameters of Table 1.
#include <cstdio>

#include "commands.hpp"
#include "polyelastic/elasticity/emt.hpp"

namespace polyelastic::app {

void add_emt(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "emt", "Print the EMT row of Table 1 (r_ij, s_ij of Eqs. 20-22 and m of Eq. 26) for a stiffness ratio");
  auto alpha_t = std::make_shared<double>(0.8);
  cmd->add_option("--alpha-t", *alpha_t, "Stiffness ratio k_t/k_n")->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->callback([alpha_t]() {
    const TIModuli r = emt_r(*alpha_t), s = emt_s(*alpha_t);
    std::printf("EMT (Table 1, alpha_t = %g)\n", *alpha_t);
    std::printf("%-6s %8s %8s\n", "", "r", "s");
    for (std::size_t i = 0; i < kNumTIModuli; ++i) {
      const auto id = static_cast<Modulus>(i);
      std::printf("%-6s %8.3f %8.3f\n", name(id), r.get(id), s.get(id));
    }
    std::printf("%-6s %8s %8s\n", "K", "n", "m");
    std::printf("%-6s %8.3f %8.3f   (m = 1/(3 pi) for touching spheres, Eq. 26)\n", "", 0.0,
                emt_m_spheres());
  });
}

}  // namespace polyelastic::app
