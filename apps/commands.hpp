#pragma once
// Each subcommand of the `polyelastic` executable registers itself here. A
// command's file only parses its options, calls one library function and
// prints; library exceptions reach main(), which turns them into exit codes.
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "polyelastic/fit/fit.hpp"
#include "polyelastic/model/trajectory.hpp"

namespace polyelastic::app {

void add_emt(CLI::App& app);       // cmd_emt.cpp: Table 1 EMT row, Eqs. 20-22
void add_fit(CLI::App& app);       // cmd_fit.cpp: trajectories -> calibration
void add_invert(CLI::App& app);    // cmd_invert.cpp: measured C_ij -> (Z_c, a_c)
void add_moduli(CLI::App& app);    // cmd_moduli.cpp: packing -> 6x6 stiffness
void add_simulate(CLI::App& app);  // cmd_simulate.cpp: isotropic / triaxial DEM
void add_validate(CLI::App& app);  // cmd_validate.cpp: calibration x trajectories
void add_calibrate(CLI::App& app); // cmd_calibrate.cpp: DEM campaign -> calibration
void add_report(CLI::App& app);    // cmd_report.cpp: error against run time of campaigns
void add_export_vtk(CLI::App& app); // cmd_export_vtk.cpp: packing -> VTK XML (ParaView)
void add_convert(CLI::App& app);   // cmd_convert.cpp: snapshot <-> LAMMPS dump / data
void add_plot(CLI::App& app);      // cmd_plot.cpp: figures with gnuplot (PNG, SVG)

/// --peak-tolerance of fit, calibrate and validate (FitOptions::peak_tolerance).
inline constexpr const char* kPeakToleranceHelp =
    "Pre-peak rows: the peak of q/p is the last row within this relative distance of the largest q/p, "
    "in [0, 0.5) (0 = the largest itself). On a noisy plateau of q/p (dense frictional packings) the "
    "largest value can be the 2nd or 3rd row; a tolerance of the noise, e.g. 0.02, puts the peak at "
    "the end of the plateau";

/// --uniform-model-error of fit and calibrate (FitOptions::model_error_ac = false).
inline constexpr const char* kUniformModelErrorHelp =
    "One model-error covariance for every state. Default: its variance grows with the anisotropy as "
    "(1 + beta a_c^2), beta >= 0 estimated by maximum likelihood and printed with its likelihood-ratio "
    "test (docs/calibrate.md, 'Growth with the anisotropy')";

/// --scalar-growth of fit and calibrate (FitOptions::model_error_common = false).
inline constexpr const char* kScalarGrowthHelp =
    "One growth law (1 + beta a_c^2) for the whole model-error covariance, as before 2026-12-15. Default: its "
    "common mode (the part that sets Z_c) has its own law (1 + beta_c a_c^2)(K_ref/K)^(2 gamma), K = n + m Phi "
    "Z_c, gamma in [0, 1], by maximum likelihood with its likelihood-ratio test against this one, kept when the "
    "ratio exceeds 4 (docs/calibrate.md, 'Growth as K falls')";

/// --s-K of fit and calibrate (FitOptions::s_K_zero).
inline constexpr const char* kSKHelp =
    "s_K = sum_w s, the dependence of K on a_c of the joint fit: free = estimated and printed with its "
    "error, a test of Eq. 27; zero = imposed (K = E*(n + m Phi Z_c) at every state, Eq. 27, as in the "
    "paper's model and its two-stage fit). With zero, C12 has no parameter of its own and takes the "
    "misfit (docs/calibrate.md, 's_K and the weighting of the joint fit'). --constraints and the "
    "two-stage fit have s_K = 0 whatever this says";

/// --weights of fit and calibrate (FitOptions::weights).
inline constexpr const char* kWeightsHelp =
    "Weights of the joint fit: independent = 1/(sigma_j C_model) per modulus; correlated = the 6 x 6 "
    "covariance of the rows' relative residuals, estimated iteratively (feasible GLS, seemingly unrelated "
    "regressions): the misfit of Eq. 29 is correlated across the moduli of a state, and K = sum_w C is "
    "then weighted by its own precision (docs/calibrate.md, 's_K and the weighting of the joint fit')";

/// Registers --s-K and --weights, the joint fit's two modelling choices, on
/// fit and calibrate alike (one list of names, one help text). The weights'
/// names are those of to_string(FitWeights), which fit_weights_from_string
/// reads back.
inline void add_joint_fit_choices(CLI::App* cmd, std::string* s_K, std::string* weights) {
  cmd->add_option("--s-K", *s_K, kSKHelp)->check(CLI::IsMember({"zero", "free"}))->capture_default_str();
  cmd->add_option("--weights", *weights, kWeightsHelp)
      ->check(CLI::IsMember({std::string(to_string(FitWeights::Independent)),
                             std::string(to_string(FitWeights::Correlated))}))
      ->capture_default_str();
}

/// --friction-slope of fit and calibrate (FitOptions::friction_slope).
inline constexpr const char* kFrictionSlopeHelp =
    "Fit a friction slope of the anisotropic part, C_ij = E*(n + m Phi Z_c)(r_ij + (s_ij + t_ij mu) a_c) "
    "(Eq. 29', not in the paper, whose parameters are friction-independent): six more parameters t_ij from "
    "the trajectories' friction mu (joint fit; rows of >= 2 frictions, >= 3 with --model-error lofo). The "
    "calibration then needs the friction of every state it predicts or inverts (invert --friction or a mu "
    "column; validate reads each trajectory's mu). docs/calibrate.md, 'A friction slope of the anisotropy'";

/// --zc-count of fit and calibrate (FitOptions::zc_count): its accepted names
/// are those of to_string(ZcCount), so that the CLI and the calibration key agree.
inline std::vector<std::string> zc_count_names() {
  return {to_string(ZcCount::NonRattlers), to_string(ZcCount::AllParticles)};
}
inline constexpr const char* kZcCountHelp =
    "Which particles Phi Z_c counts: non-rattlers (default; the trajectories' zc, the paper's count: its "
    "isotropic sphere Z_c and Table 1's n, m come out in it) or all (their zc_all, rattlers and their contacts "
    "included: then Phi Z_c / (2 V_p) is exactly the contact density n_c of Eq. 24, and K is linear in it with "
    "less scatter; trajectories written before 2026-12-14 have no zc_all). Recorded in the calibration; "
    "validate and invert results are then in that count (docs/calibrate.md, 'Which particles Z_c counts')";

/// The pre-peak rule in words, for the row-selection headings of fit and calibrate.
inline const char* pre_peak_rule(double peak_tolerance) {
  return peak_tolerance > 0
             ? "pre-peak: rows up to and including the last row within --peak-tolerance of the maximum of q/p in each file"
             : "pre-peak: rows up to and including the maximum of q/p in each file";
}

}  // namespace polyelastic::app
