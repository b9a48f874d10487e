// `polyelastic emt`: the effective-medium-theory parameters of Table 1.
#include <cmath>
#include <cstdio>
#include <memory>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "polyelastic/elasticity/emt.hpp"

namespace polyelastic::app {

namespace {

struct EmtOptions {
  double alpha_t = 0.8;
  double mean_l2 = 1.0;
  double vp = kSphereVolumeOverD3;
  bool json = false;
};

// Table 1 expression row, for the per-modulus table (same order as kModulusNames).
constexpr const char* kExprR[kNumTIModuli] = {"(9+6at)/5", "(9+6at)/5",  "(3-3at)/5",
                                              "(3-3at)/5", "(6+9at)/10", "(6+9at)/10"};
constexpr const char* kExprS[kNumTIModuli] = {"(72+12at)/35", "-(36+6at)/35", "(6-6at)/35",
                                              "-(12-12at)/35", "-(12+9at)/35", "(12+9at)/70"};
// Table 1 column labels r11 s11 r22 ... (index of C11 C22 C12 C23 C44 C55).
constexpr const char* kIdx[kNumTIModuli] = {"11", "22", "12", "23", "44", "55"};

void print_json(const EmtRow& row) {
  nlohmann::json j;
  j["source"] = "EMT, paper Eqs. 20-22 (r, s via Eq. 28) and Eq. 26 (m)";
  j["alpha_t"] = row.alpha_t;
  j["mean_l2_over_d2"] = row.mean_l2_over_d2;
  j["vp_over_d3"] = row.vp_over_d3;
  j["n"] = row.n;
  j["m"] = row.m;
  nlohmann::json r = nlohmann::json::object(), s = nlohmann::json::object();
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    r[name(id)] = row.r.get(id);
    s[name(id)] = row.s.get(id);
  }
  j["r"] = r;
  j["s"] = s;
  std::printf("%s\n", j.dump(2).c_str());
}

void print_table(const EmtRow& row) {
  std::printf("EMT parameters of Eq. 29 (Table 1 EMT rows), alpha_t = k_t/k_n = %g\n", row.alpha_t);
  std::printf("m from Eq. 26 with <l^2>/d^2 = %g, V_p/d^3 = %.6g\n\n", row.mean_l2_over_d2,
              row.vp_over_d3);
  // One row laid out like Table 1.
  std::printf("%-12s", "");
  for (std::size_t i = 0; i < kNumTIModuli; ++i)
    std::printf("     r%s     s%s", kIdx[i], kIdx[i]);
  std::printf("       n       m\n");
  std::printf("%-12s", "EMT (value)");
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    std::printf(" %7.3f %7.3f", row.r.get(id), row.s.get(id));
  }
  std::printf(" %7.3f %7.3f\n\n", row.n, row.m);

  // Per modulus, with more digits and the closed form it comes from.
  std::printf("%-5s %10s %10s   %-12s %s\n", "", "r", "s", "r (Table 1)", "s (Table 1)");
  for (std::size_t i = 0; i < kNumTIModuli; ++i) {
    const auto id = static_cast<Modulus>(i);
    std::printf("%-5s %10.6f %10.6f   %-12s %s\n", name(id), row.r.get(id), row.s.get(id),
                kExprR[i], kExprS[i]);
  }
  std::printf("%-5s %10.6f %10.6f   %-12s %-14s   (gauge: K = E* (n + m Phi Z_c))\n", "K", 1.0,
              0.0, "1", "0");
  std::printf("%-5s n = %.6f   m = %.6f = <l^2> d / (18 V_p)   (Eqs. 25-26)\n\n", "", row.n, row.m);
  if (row.alpha_t == 0.8)
    std::printf("Note: Table 1 prints s11 = 2.332; the closed form is 81.6/35 = 2.33143 (a rounding slip).\n");
  std::printf(
      "Note: Table 1 prints m = 0.105, Eq. 26 with the <l^2> of the paper's simulations; touching\n"
      "      spheres (<l^2> = d^2, the default) give 1/(3 pi) = 0.1061; --mean-l2 0.9896 gives 0.105.\n");
}

}  // namespace

void add_emt(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "emt",
      "Print the EMT rows of Table 1: r_ij, s_ij of Eqs. 20-22 (via Eq. 28), n = 0 and m of\n"
      "Eq. 26, for a stiffness ratio alpha_t. Output: the row laid out like Table 1 and a\n"
      "per-modulus table, or JSON with --json.");
  auto opt = std::make_shared<EmtOptions>();
  cmd->add_option("--alpha-t", opt->alpha_t, "Stiffness ratio k_t/k_n, in [0, 1] (dimensionless)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--mean-l2", opt->mean_l2,
                  "Mean squared branch-vector length <l^2>/d^2 for m of Eq. 26, > 0 (d = diameter "
                  "of the sphere of equal volume); 1 = touching spheres")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--vp", opt->vp,
                  "Mean particle volume V_p/d^3 for m of Eq. 26, > 0; pi/6 = 0.5236 when d is the "
                  "equal-volume diameter (any shape)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("--json", opt->json, "Print JSON (full precision) instead of the tables");
  cmd->callback([opt]() {
    const EmtRow row = emt_row(opt->alpha_t, opt->mean_l2, opt->vp);
    if (opt->json)
      print_json(row);
    else
      print_table(row);
  });
}

}  // namespace polyelastic::app
