// `polyelastic plot FIGURE ...`: the paper's figures from trajectories,
// calibrations and validation tables, rendered by gnuplot.
#include <cstdio>
#include <memory>
#include <sstream>

#include "commands.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/plot/plot.hpp"

namespace polyelastic::app {

void add_plot(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "plot",
      "Figures as PNG and SVG, drawn by gnuplot (Debian: gnuplot-nox; without it this command fails,\n"
      "nothing else needs it). Each figure also leaves PREFIX-FIGURE.gp, a self-contained gnuplot script.\n"
      "FIGURE: stress (Fig. 3: q/p, Phi vs eps_q), moduli (Figs. 4-6: C_ij/E*, K/E* vs eps_q; Eq. 29 lines\n"
      "with --calibration), micro (Fig. 7: Z_c, a_c vs eps_q), bulk (Fig. 9: K/E* vs Phi Z_c, fitted line and\n"
      "EMT), fabric (Fig. 10: C_ij/K vs a_c with r_ij + s_ij a_c; a line per friction, r_ij + (s_ij + t_ij mu) a_c, for a friction-slope calibration), validation (validate --out CSV: predicted\n"
      "vs measured, inverted vs true Z_c and a_c with error bars), all (every figure the inputs allow).");
  auto fig = std::make_shared<std::string>("all");
  auto opt = std::make_shared<plot::PlotOptions>();
  auto formats = std::make_shared<std::string>("png,svg");
  auto size = std::make_shared<std::string>("1200x800");
  cmd->add_option("FIGURE", *fig, "stress | moduli | micro | bulk | fabric | validation | all")->capture_default_str();
  cmd->add_option("--trajectory,-t", opt->trajectories, "Trajectory CSV(s) (docs/formats.md), one curve each")
      ->check(CLI::ExistingFile);
  cmd->add_option("--calibration,-c", opt->calibration, "Calibration JSON: model lines of Figs. 4-6, 9, 10; the rows' Z_c is then read in the calibration's count (zc_all for a --zc-count all calibration)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--validation", opt->validation, "CSV written by 'polyelastic validate --out'")
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", opt->out_prefix, "Output prefix: PREFIX-FIGURE.png/.svg/.gp (folders created)")->required();
  cmd->add_option("--format", *formats, "Comma-separated: png, svg")->capture_default_str();
  cmd->add_option("--size", *size, "Image size WIDTHxHEIGHT in pixels (SVG: points)")->capture_default_str();
  cmd->add_flag("--log-strain", opt->log_strain, "Logarithmic eps_q axis (rows at eps_q = 0 are left out)");
  cmd->add_option("--mean-l2", opt->mean_l2,
                  "<l^2>/d^2 of the EMT line of Fig. 9 (Eq. 26: m = <l^2> d / (18 V_p), V_p = pi d^3/6)")
      ->capture_default_str();
  cmd->add_option("--gnuplot", opt->gnuplot, "gnuplot executable (default: gnuplot on PATH)");
  cmd->callback([=]() {
    opt->png = opt->svg = false;
    std::stringstream fs(*formats);
    std::string f;
    while (std::getline(fs, f, ',')) {
      if (f == "png") opt->png = true;
      else if (f == "svg") opt->svg = true;
      else throw ConfigError("--format: unknown format '" + f + "' (png, svg)");
    }
    int w = 0, h = 0;
    char x = 0;
    std::istringstream ss(*size);
    if (!(ss >> w >> x >> h) || x != 'x') throw ConfigError("--size: expected WIDTHxHEIGHT, got '" + *size + "'");
    opt->width = w;
    opt->height = h;
    std::vector<plot::Figure> figs = plot::figures_from_name(*fig, !opt->validation.empty());
    if (*fig == "all" && opt->trajectories.empty()) {
      figs.clear();
      if (!opt->validation.empty()) figs.push_back(plot::Figure::Validation);
      if (figs.empty()) throw ConfigError("plot all: give --trajectory FILE... and/or --validation FILE");
    }
    const plot::PlotSummary s = plot::make_plots(figs, *opt);
    std::printf("gnuplot       %s\n", s.gnuplot.c_str());
    for (const std::string& p : s.images) std::printf("wrote         %s\n", p.c_str());
    for (const std::string& p : s.scripts) std::printf("script        %s\n", p.c_str());
  });
}

}  // namespace polyelastic::app
