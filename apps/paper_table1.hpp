#pragma once
// Paper Table 1, the "Simulation" rows, AS PRINTED - for display next to a fit
// only (reference, never used in any computation). Order: n m r11 r22 r12 r23
// r44 r55 s11 s22 s12 s23 s44 s55 (parameter_names()). Shared by the commands
// that print a calibration next to the paper (fit, calibrate), with the one
// parameter table both print.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <string>

#include "polyelastic/fit/fit.hpp"
#include "polyelastic/model/calibration.hpp"
#include "polyelastic/model/model.hpp"

namespace polyelastic::app {

struct Table1Row {
  const char* label;
  double v[kNumEq29Parameters];  ///< the paper's Eq. 29 has no friction slope (t = 0)
};

inline constexpr Table1Row kTable1[] = {
    {"dodecahedra", {-0.378, 0.145, 2.617, 2.542, 0.225, 0.213, 1.132, 1.234, 4.151, -3.258, 0.387, 0.100, -1.694, 0.500}},
    {"icosahedra", {-0.400, 0.150, 2.547, 2.563, 0.223, 0.215, 1.154, 1.172, 4.565, -3.482, 0.500, 0.200, -2.176, 0.932}},
    {"spheres", {-0.265, 0.160, 2.490, 2.490, 0.240, 0.250, 1.065, 1.087, 3.105, -2.812, 0.255, 0.080, -2.000, 0.120}},
};

/// The Table 1 row of a shape name ("sphere", "dodecahedron", ...), or nullptr.
inline const Table1Row* table1_for(std::string shape) {
  std::transform(shape.begin(), shape.end(), shape.begin(), [](unsigned char c) { return std::tolower(c); });
  if (shape.rfind("dodecahed", 0) == 0) return &kTable1[0];
  if (shape.rfind("icosahed", 0) == 0) return &kTable1[1];
  if (shape.rfind("sphere", 0) == 0) return &kTable1[2];
  return nullptr;
}

/// The growth of the model error with the state (FitOptions::model_error_ac,
/// model_error_common), for fit and calibrate; nothing when no model error was
/// estimated or the growth was off.
inline void print_model_error_growth(const FitSummary& s, const char* indent) {
  if (!s.model_error) return;
  const ModelErrorCovariance& me = *s.model_error;
  std::printf("%smodel error grows with the anisotropy: variance x (1 + beta a_c^2), beta = %.4g", indent,
              s.model_error_scalar_beta);
  if (std::isfinite(s.model_error_ac_beta_se)) std::printf(" +- %.2g", s.model_error_ac_beta_se);
  std::printf(" (likelihood ratio against none %.3g, p = %.2g)%s\n", s.model_error_ac_lr, s.model_error_ac_p,
              s.model_error_common_used ? "; used for:" : "");
  if (!s.model_error_common) return;
  if (!s.model_error_common_used) {
    std::printf("%s  its common mode's own law (1 + beta_c a_c^2)(K_ref/K)^(2 gamma) is not kept: likelihood ratio "
                "against the one law %.3g, not above 4 (Akaike: 2 per added parameter)\n",
                indent, s.model_error_common_lr);
    return;
  }
  std::printf("%s  the shape of the misfit: variance x (1 + %.4g a_c^2); its common mode (the part that sets Z_c): "
              "variance x (1 + %.4g a_c^2)(K_ref/K)^(2 x %.3g), K_ref %.4g, K = n + m Phi Z_c (likelihood ratio "
              "against the one law %.3g, p = %.2g; --scalar-growth keeps the one law)\n",
              indent, me.ac_beta, me.beta_common(), me.k_gamma, me.k_ref, s.model_error_common_lr,
              s.model_error_common_p);
}

/// A Table 1 row as printed, scaled to the gauge of our fits (sum_w r = 1).
inline ParameterVector table1_gauged(const Table1Row& t) {
  ParameterVector v = ParameterVector::Zero();  // t = 0: the paper's Eq. 29
  for (int k = 0; k < kNumEq29Parameters; ++k) v[k] = t.v[k];
  return canonical_gauge(ModelParameters::from_vector(v)).to_vector();
}

/// The parameter table of fit and calibrate: value, sigma, the spread between
/// packings when known, and the Table 1 row as printed and in this gauge.
inline void print_parameter_table(const Calibration& cal, const FitSummary& fit) {
  const Table1Row* t1 = table1_for(cal.shape);
  const ParameterVector p = cal.params.to_vector();
  const bool jk = fit.packing_se.has_value();
  const ParameterVector t1g = t1 ? table1_gauged(*t1) : ParameterVector::Zero();
  if (t1) {
    std::printf("\nParameters of Eq. 29 (gauge sum_w r = 1, Eq. 23 weights: K = E*(n + m Phi Z_c) at a_c = 0)\n"
                "next to paper Table 1, 'Simulation (%s)', for comparison only:\n",
                t1->label);
    std::printf("  %-6s %10s %9s%s | %9s %14s %10s\n", "", "this fit", "sigma", jk ? "  se packings" : "",
                "Table 1", "Table 1 gauged", jk ? "diff/unc" : "diff/sigma");
  } else {
    std::printf("\nParameters of Eq. 29 (no paper Table 1 row for shape '%s'):\n", cal.shape.c_str());
    if (jk) std::printf("  %-6s %10s %9s  se packings\n", "", "this fit", "sigma");
  }
  // The friction slope t (Eq. 29') is listed only when the fit has one.
  const bool slope = has_friction_slope(cal);
  const int np = slope ? kNumModelParameters : kNumEq29Parameters;
  for (int k = 0; k < np; ++k) {
    const double s = cal.covariance ? std::sqrt(std::max(0.0, (*cal.covariance)(k, k))) : NAN;
    std::printf("  %-6s %10.4f %9.4f", parameter_names()[k].c_str(), p[k], s);
    if (jk) std::printf("  %11.4f", (*fit.packing_se)[k]);
    // With the spread between packings known, the difference is counted in
    // the larger of the two uncertainties.
    const double u = jk ? std::max(s, (*fit.packing_se)[k]) : s;
    if (t1 && k < kNumEq29Parameters)
      std::printf(" | %9.3f %14.4f %10.1f", t1->v[k], t1g[k], u > 0 ? (p[k] - t1g[k]) / u : NAN);
    else if (t1)
      std::printf(" | %9s %14s %10s", "-", "-", "-");  // Table 1 has no friction slope
    std::printf("\n");
  }
  if (slope)
    std::printf("  t_*: the friction slope of Eq. 29' (s_ij + t_ij mu, --friction-slope; not in the paper).\n");
  if (t1)
    std::printf("  'Table 1 gauged': the printed row scaled to this gauge ((n, m) x c, (r, s) / c, c = its "
                "sum_w r); Eq. 29's predictions are the same.\n");
  if (fit.packing_se)
    std::printf("  se packings: leave-one-packing-out jackknife over %d packings. sigma treats the rows as\n"
                "  independent; the rows of one packing share its deviation from Eq. 29, so se packings is the\n"
                "  uncertainty to quote between packings (rough with 2-3 packings; docs/calibrate.md).\n"
                "  diff/unc: the difference from Table 1 over the larger of sigma and se packings.\n",
                fit.n_packings);
  else if (!fit.packing_note.empty())
    std::printf("  between packings: %s (docs/calibrate.md, \"Spread between packings\").\n",
                fit.packing_note.c_str());
}

/// n and m of the paper's own procedure (two-stage fit: Eq. 27, then Eq. 28)
/// next to Table 1: the like-for-like comparison, which the joint fit's n, m
/// are not (CalibrateSummary::paper_procedure). Nothing without a Table 1 row.
inline void print_paper_procedure(const Calibration& joint, FitWeights joint_weights,
                                  const std::optional<Calibration>& two, const FitSummary& fit,
                                  const std::string& note) {
  const Table1Row* t1 = table1_for(joint.shape);
  if (!t1) return;
  if (!two) {
    std::printf("  the paper's two-stage fit (Eq. 27, then Eq. 28) could not be made: %s\n", note.c_str());
    return;
  }
  const ParameterVector g = table1_gauged(*t1);
  const ParameterVector p = two->params.to_vector();
  std::printf("\nn and m as the paper obtains them (two-stage fit of the same rows: K against Phi Z_c, Eq. 27,\n"
              "Fig. 9; then C_ij/K against a_c, Eq. 28; `fit --method two-stage`). Table 1's n, m are these.\n");
  const bool correlated = joint_weights == FitWeights::Correlated;
  if (joint.fit.s_K_zero)
    std::printf("The joint fit has the same model (s_K = 0) but %s, so its n, m differ from these\n"
                "by the weighting only:\n",
                correlated ? "weights each state by its moduli's correlated misfit" : "weights each modulus by its noise");
  else if (correlated)
    std::printf("The joint fit weights each state by its moduli's correlated misfit, and its a_c terms\n"
                "(s_K = sum_w s = %+.2f here, left free) take up part of K's variation:\n",
                joint.params.s.K());
  else
    std::printf("The joint fit weights each modulus by its own noise, which fits K (= sum_w C) loosely, and its\n"
                "a_c terms (s_K = sum_w s = %+.2f here, left free) take up part of K's variation:\n",
                joint.params.s.K());
  std::printf("  %-6s %10s %9s%s | %9s %14s %10s\n", "", "two-stage", "sigma", fit.packing_se ? "  se packings" : "",
              "Table 1", "Table 1 gauged", fit.packing_se ? "diff/unc" : "diff/sigma");
  for (int k = 0; k < 2; ++k) {
    const double s = two->covariance ? std::sqrt(std::max(0.0, (*two->covariance)(k, k))) : NAN;
    const double se = fit.packing_se ? (*fit.packing_se)[k] : NAN;
    const double u = fit.packing_se ? std::max(s, se) : s;
    std::printf("  %-6s %10.4f %9.4f", parameter_names()[k].c_str(), p[k], s);
    if (fit.packing_se) std::printf("  %11.4f", se);
    std::printf(" | %9.3f %14.4f %10.1f\n", t1->v[k], g[k], u > 0 ? (p[k] - g[k]) / u : NAN);
  }
}

}  // namespace polyelastic::app
