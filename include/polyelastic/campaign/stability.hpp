#pragma once
// DEM side of the numerical stability suite (issue 6; docs/stability.md has
// the inverse/fit side): packings and short triaxial runs at the extremes of
// the campaign's parameters - p/E* from 1e-7 (stiff) to 1e-2 (soft), alpha_t
// = 0, 0.8, 1, friction 0 and 1, near-monodisperse and wide polydisperse
// spheres. Expected of every case: a result or a clear, specific error; no
// NaN in any number; the time step and the servos stable (the engine's
// overlap bound never tripped, the packing static at the end of the
// compaction, the lateral stress held at the instances).
#include <string>
#include <vector>

namespace polyelastic {

struct StabilityCase {
  std::string label;
  int particles = 250;
  double pressure = 1e-4;        ///< p / E*
  double alpha_t = 0.8;
  double mu = 0.3;               ///< friction of the triaxial run (and of the compaction if compaction_mu)
  bool frictional_compaction = false;  ///< compact at mu instead of frictionless
  double polydispersity = 0.0;   ///< radius spread w
  int instances = 4;
  double max_strain = 0.02;
  double inertial_number = 1e-2;
  long max_compaction_steps = 4000000;
};

namespace dem { struct IsotropicOptions; }
/// Time step (in tau) for a packing: the engine's default unless the smallest
/// particles (polydispersity) need less: 0.8 of their stability limit with
/// friction (the limit of the triaxial run, which takes the packing's step).
double stable_dt(const dem::IsotropicOptions& packing);

/// The one-factor-at-a-time design around a base case (p/E* 1e-4, alpha_t
/// 0.8, mu 0.3, w = 0): p/E* 1e-7 and 1e-2, alpha_t 0 and 1, mu 0 and 1
/// (compaction and shear at mu = 1), w = 0.02 and 0.8. `particles` per case.
std::vector<StabilityCase> stability_cases(int particles);

struct StabilityResult {
  StabilityCase c;
  std::string stage = "set-up";  ///< how far it got: set-up, compaction, triaxial, done
  std::string outcome;           ///< "result" or "error"
  std::string message;           ///< the error, or the status of the compaction / run
  double phi = 0, z = 0, p_over_estar = 0, ke_ratio = 0;  ///< after the compaction
  long compaction_steps = 0;
  int rows = 0;                  ///< triaxial rows measured
  double max_lateral_error = 0;  ///< max |sigma_2 / p - 1| over the rows, sigma_2 = p - q (servo-held)
  double last_q_over_p = 0, last_zc = 0, last_ac = 0, last_C11 = 0;
  bool all_finite = true;        ///< every reported number finite
  double wall_seconds = 0;
};

/// Runs one case in `work_dir` (created; its files are kept for inspection).
/// Never throws for the case itself: errors are results (outcome "error").
StabilityResult run_stability_case(const StabilityCase& c, const std::string& work_dir);

/// Runs the cases, `jobs` at a time (0 = hardware threads), case k in work_dir/case<k>.
std::vector<StabilityResult> run_stability_cases(const std::vector<StabilityCase>& cases,
                                                 const std::string& work_dir, int jobs);

/// Markdown table of the results, with the command that made them.
std::string stability_markdown(const std::vector<StabilityResult>& results, const std::string& command);

}  // namespace polyelastic
