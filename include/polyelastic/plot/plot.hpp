#pragma once
// Figures of the paper from the project's files, rendered by gnuplot
// (Debian's gnuplot-nox; `polyelastic plot`). Each figure is a self-contained
// gnuplot script (data inline as datablocks) written beside the images, so a
// user can restyle it; gnuplot is run once per figure and the images are
// renamed into place only when it succeeded (nothing partial is left).
//
// Figures (paper numbering):
//   stress      Fig. 3   q/p and Phi vs eps_q, one curve per trajectory
//   moduli      Figs. 4-6 C11 C22 C12 C23 C44 C55 K (over E*) vs eps_q; with a
//                        calibration, the Eq. 29 prediction at each row's (Phi Z_c, a_c)
//   micro       Fig. 7   Z_c and a_c vs eps_q
//   bulk        Fig. 9   K/E* vs Phi Z_c, the fitted line n + m Phi Z_c (Eq. 27; from the
//                        calibration, else a least-squares line of the points) and EMT
//                        m = <l^2> d / (18 V_p) Phi Z_c (Eqs. 25-26)
//   fabric      Fig. 10  C_ij / K vs a_c with the lines r_ij + s_ij a_c (Eq. 28; calibration,
//                        else least squares per modulus)
//   validation  from `validate --out`: predicted vs measured moduli (y = x line), and
//                        inverted vs true Z_c and a_c with their standard errors as error bars
#include <string>
#include <vector>

namespace polyelastic::plot {

enum class Figure { Stress, Moduli, Micro, Bulk, Fabric, Validation };
const char* name(Figure f);
/// "stress" | "moduli" | "micro" | "bulk" | "fabric" | "validation"; "all" gives
/// every trajectory figure (and validation when a validation CSV is given).
/// Throws ConfigError otherwise.
std::vector<Figure> figures_from_name(const std::string& name, bool have_validation);

struct PlotOptions {
  std::vector<std::string> trajectories;  ///< trajectory CSVs (stress, moduli, micro, bulk, fabric)
  std::string calibration;                ///< calibration JSON (optional)
  std::string validation;                 ///< validate --out CSV (validation figure)
  std::string out_prefix;                 ///< PREFIX-<figure>.{png,svg,gp}
  bool png = true, svg = true;
  bool log_strain = false;                ///< log axis for eps_q (rows with eps_q <= 0 left out)
  double mean_l2 = 1.0;                   ///< <l^2>/d^2 of the EMT line of Fig. 9
  std::string gnuplot;                    ///< executable; "" = `gnuplot` on PATH
  int width = 1200, height = 800;         ///< image size in pixels (SVG: points)
  void validate() const;                  ///< throws ConfigError
};

struct PlotSummary {
  std::string gnuplot;                    ///< the executable that ran
  std::vector<std::string> images;        ///< files written
  std::vector<std::string> scripts;
};

/// Path of the gnuplot executable: `hint` if it is executable, else the first
/// `gnuplot` on PATH; "" if there is none.
std::string find_gnuplot(const std::string& hint = "");

/// The gnuplot script of one figure; `image_base` is where the images go
/// (without extension). Reads the input files (InputError names file and line).
std::string figure_script(Figure f, const PlotOptions& opt, const std::string& image_base);

/// Writes and runs the scripts. Throws ConfigError when gnuplot is missing
/// ("install Debian's gnuplot-nox"), Error when gnuplot fails (its exit code).
PlotSummary make_plots(const std::vector<Figure>& figures, const PlotOptions& opt);

}  // namespace polyelastic::plot
