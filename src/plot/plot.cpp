#include "polyelastic/plot/plot.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "polyelastic/common/csv.hpp"
#include "polyelastic/common/error.hpp"
#include "polyelastic/elasticity/emt.hpp"
#include "polyelastic/model/calibration.hpp"
#include "polyelastic/model/trajectory.hpp"

extern char** environ;

namespace polyelastic::plot {

namespace fs = std::filesystem;

namespace {

const char* kModuli[7] = {"C11", "C22", "C12", "C23", "C44", "C55", "K"};
const Modulus kModulusIds[6] = {Modulus::C11, Modulus::C22, Modulus::C12,
                                Modulus::C23, Modulus::C44, Modulus::C55};

std::string num(double v) {
  if (!std::isfinite(v)) return "NaN";
  char b[40];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

// A gnuplot single-quoted string ('' escapes a quote).
// Short form for legends.
std::string short_num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

std::string gp_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("''") : std::string(1, c);
  return q + "'";
}

struct Line {
  double a = 0, b = 0;  // y = a + b x
  bool ok = false;
};

Line least_squares(const std::vector<double>& x, const std::vector<double>& y) {
  Line l;
  const std::size_t n = x.size();
  if (n < 2) return l;
  double sx = 0, sy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sx += x[i];
    sy += y[i];
  }
  const double mx = sx / n, my = sy / n;
  double sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  if (!(sxx > 0)) return l;
  l.b = sxy / sxx;
  l.a = my - l.b * mx;
  l.ok = true;
  return l;
}

struct Curve {
  std::string title;
  Trajectory t;
};

std::vector<Curve> load(const PlotOptions& opt) {
  std::vector<Curve> c;
  for (const std::string& p : opt.trajectories) {
    Curve k;
    k.t = read_trajectory(p);
    // Trajectories store mu with 17 digits (lossless); a legend wants %g. The
    // seed tells apart runs of one friction.
    const auto mu = k.t.meta_number("mu");
    const auto shape = k.t.meta("shape");
    const auto seed = k.t.meta("seed");
    k.title = fs::path(p).filename().string();
    if (mu) {
      char b[32];
      std::snprintf(b, sizeof b, "%g", *mu);
      k.title = (shape ? *shape + " " : std::string()) + "μ = " + b;
      if (seed && *seed != "unknown") k.title += ", seed " + *seed;
    }
    c.push_back(std::move(k));
  }
  return c;
}

// Datablock $T<k>: eps_q q/p phi zc ac C11..C55 K phizc pred_C11..pred_C55 pred_K.
std::string trajectory_block(int k, const Curve& c, const Calibration* cal, bool log_strain) {
  std::string s = "$T" + std::to_string(k) + " << EOD\n";
  // The run's friction, for a friction-slope calibration (Eq. 29'); without
  // one (NaN) such a calibration predicts nothing.
  const double mu = c.t.friction();
  for (const TrajectoryRow& r : c.t.rows) {
    if (log_strain && !(r.eps_q > 0)) continue;
    const double vals[] = {r.eps_q, r.q_over_p, r.phi, r.zc, r.ac, r.C11, r.C22, r.C12,
                           r.C23, r.C44, r.C55, r.K, r.phi_zc()};
    for (double v : vals) s += num(v) + " ";
    for (int m = 0; m < 6; ++m)
      s += num(cal ? cal->params.modulus(kModulusIds[m], r.phi_zc(), r.ac, mu) : NAN) + " ";
    s += num(cal ? cal->params.bulk(r.phi_zc()) : NAN) + "\n";
  }
  return s + "EOD\n";
}

std::string header_common() {
  return "set encoding utf8\nset key top left box opaque font ',9'\nset grid\nset pointsize 0.8\n";
}

std::string strain_axis(const PlotOptions& opt) {
  std::string s = "set xlabel 'ε_q'\n";
  if (opt.log_strain) s += "set logscale x\nset format x '10^{%L}'\n";
  else s += "unset logscale x\nset format x '%g'\n";
  return s;
}

std::string curves(const std::vector<Curve>& cs, const std::string& using_expr, bool with_title = true,
                   const std::string& style = "linespoints") {
  std::string s;
  for (std::size_t k = 0; k < cs.size(); ++k) {
    if (k) s += ", ";
    s += "$T" + std::to_string(k) + " using " + using_expr + " with " + style + " lc " + std::to_string(k + 1) +
         " pt " + std::to_string(k % 12 + 1) +
         (with_title ? " title " + gp_quote(cs[k].title) + " noenhanced" : std::string(" notitle"));
  }
  return s;
}

std::string body_stress(const std::vector<Curve>& cs, const PlotOptions& opt) {
  std::string s = "set multiplot layout 1,2 title 'Stress ratio and solid fraction (paper Fig. 3)'\n";
  s += strain_axis(opt);
  s += "set ylabel 'q/p'\nplot " + curves(cs, "1:2") + "\n";
  s += "set ylabel 'Φ'\nplot " + curves(cs, "1:3") + "\n";
  return s + "unset multiplot\n";
}

std::string body_moduli(const std::vector<Curve>& cs, const PlotOptions& opt, bool have_cal) {
  std::string s = "set multiplot layout 2,4 title 'Elastic moduli over E* (paper Figs. 4-6)" +
                  std::string(have_cal ? "; lines: Eq. 29 with the calibration'" : "'") + "\n";
  s += strain_axis(opt);
  s += "set xtics rotate by 45 right font ',8'\n";
  for (int m = 0; m < 7; ++m) {
    if (m == 1) s += "unset key\n";  // one legend for the seven panels
    s += "set ylabel '" + std::string(kModuli[m]) + "/E*'\n";
    const std::string col = std::to_string(6 + m), pred = std::to_string(14 + m);
    s += "plot " + curves(cs, "1:" + col, m == 0, "points");
    if (have_cal) s += ", " + curves(cs, "1:" + pred, false, "lines");
    s += "\n";
  }
  return s + "unset multiplot\n";
}

std::string body_micro(const std::vector<Curve>& cs, const PlotOptions& opt, ZcCount count) {
  std::string s = "set multiplot layout 1,2 title 'Constraint number and fabric anisotropy (paper Fig. 7)'\n";
  s += strain_axis(opt);
  s += std::string("set ylabel '") + (count == ZcCount::AllParticles ? "Z_c (all particles)" : "Z_c") + "'\nplot " +
       curves(cs, "1:4") + "\n";
  s += "set ylabel 'a_c'\nplot " + curves(cs, "1:5") + "\n";
  return s + "unset multiplot\n";
}

std::string body_bulk(const std::vector<Curve>& cs, const PlotOptions& opt, const Calibration* cal) {
  std::vector<double> x, y;
  double lo = INFINITY, hi = -INFINITY;
  for (const Curve& c : cs)
    for (const TrajectoryRow& r : c.t.rows) {
      x.push_back(r.phi_zc());
      y.push_back(r.K);
      lo = std::min(lo, r.phi_zc());
      hi = std::max(hi, r.phi_zc());
    }
  Line fit;
  std::string fit_title;
  if (cal) {
    fit.a = cal->params.n;
    fit.b = cal->params.m;
    fit.ok = true;
    fit_title = "calibration (Eq. 27): " + short_num(cal->params.n) + " + " + short_num(cal->params.m) + " ΦZ_c";
  } else {
    fit = least_squares(x, y);
    fit_title = "least squares: " + short_num(fit.a) + " + " + short_num(fit.b) + " ΦZ_c";
  }
  const double m_emt = emt_m(opt.mean_l2, kSphereVolumeOverD3);
  const double pad = 0.05 * std::max(1e-9, hi - lo);
  std::string s = "set title 'Bulk modulus vs ΦZ_c (paper Fig. 9)'\nunset logscale x\nset format x '%g'\n";
  s += "set xlabel 'ΦZ_c'\nset ylabel 'K/E*'\n";
  if (std::isfinite(lo)) s += "set xrange [" + num(lo - pad) + ":" + num(hi + pad) + "]\n";
  s += "plot " + curves(cs, "13:12", true, "points");
  if (fit.ok) s += ", " + num(fit.a) + " + " + num(fit.b) + "*x with lines lw 1.5 lc rgb 'black' title " + gp_quote(fit_title);
  s += ", " + num(m_emt) + "*x with lines lw 3 dt 2 lc rgb 'gray40' title " +
       gp_quote("EMT (Eq. 26): " + short_num(m_emt) + " ΦZ_c, <l^2>/d^2 = " + short_num(opt.mean_l2));
  return s + "\n";
}

std::string body_fabric(const std::vector<Curve>& cs, const Calibration* cal) {
  // One block per modulus over all trajectories: a_c, C_ij/K.
  std::string blocks;
  // Frictions of the calibration's lines: one (any) without a friction
  // slope, else each friction of the trajectories (dash types 1, 2, ...).
  std::vector<double> slope_frictions;
  const bool slope = cal && cal->params.friction_dependent();
  if (cal && !slope) slope_frictions.push_back(0.0);
  if (slope)
    for (const Curve& c : cs)
      if (const double mu = c.t.friction();
          std::isfinite(mu) && std::find(slope_frictions.begin(), slope_frictions.end(), mu) == slope_frictions.end())
        slope_frictions.push_back(mu);
  std::string mus;
  for (double mu : slope_frictions) mus += (mus.empty() ? "" : ", ") + short_num(mu);
  std::string s = "set title 'C_{ij}/K vs a_c (paper Fig. 10); lines: " +
                  std::string(!cal     ? "least squares per modulus"
                              : !slope ? "r_{ij} + s_{ij} a_c of the calibration"
                                       : "r_{ij} + (s_{ij} + t_{ij} μ) a_c of the calibration, μ = " + mus) +
                  "'\nunset logscale x\nset format x '%g'\nset xlabel 'a_c'\nset ylabel 'C_{ij}/K'\n";
  s += "set key outside right\nplot ";
  for (int m = 0; m < 6; ++m) {
    std::vector<double> x, y;
    blocks += "$F" + std::to_string(m) + " << EOD\n";
    for (const Curve& c : cs)
      for (const TrajectoryRow& r : c.t.rows) {
        const double v = r.moduli()[m] / r.K;
        blocks += num(r.ac) + " " + num(v) + "\n";
        x.push_back(r.ac);
        y.push_back(v);
      }
    blocks += "EOD\n";
    // The calibration's line r + s a_c (Eq. 28); with a friction slope
    // (Eq. 29') one line r + (s + t mu) a_c per friction of the trajectories.
    std::vector<Line> lines;
    if (cal) {
      for (double mu : slope_frictions) {
        Line l;
        l.a = cal->params.r.get(kModulusIds[m]);
        l.b = cal->params.anisotropy_slope(kModulusIds[m], mu);
        l.ok = true;
        lines.push_back(l);
      }
    } else {
      lines.push_back(least_squares(x, y));
    }
    if (m) s += ", ";
    s += "$F" + std::to_string(m) + " using 1:2 with points lc " + std::to_string(m + 1) + " pt " +
         std::to_string(m + 1) + " title '" + std::string(kModuli[m]).insert(1, "_{") + "}'";
    for (std::size_t q = 0; q < lines.size(); ++q)
      if (lines[q].ok)
        s += ", " + num(lines[q].a) + " + " + num(lines[q].b) + "*x with lines lc " + std::to_string(m + 1) +
             " dt " + std::to_string(q + 1) + " notitle";
  }
  return blocks + s + "\n";
}

std::string body_validation(const PlotOptions& opt) {
  const CsvTable t = read_csv(opt.validation);
  std::string blocks;
  for (int m = 0; m < 7; ++m) {
    blocks += "$M" + std::to_string(m) + " << EOD\n";
    const std::string pred = std::string("pred_") + kModuli[m], rel = std::string("relerr_") + kModuli[m];
    for (std::size_t r = 0; r < t.rows.size(); ++r) {
      const auto p = t.optional_number(r, pred), e = t.optional_number(r, rel);
      if (!p || !e || *e == -1) continue;
      blocks += num(*p / (1 + *e)) + " " + num(*p) + "\n";  // relerr = (pred - meas) / meas
    }
    blocks += "EOD\n";
  }
  for (const char* q : {"zc", "ac"}) {
    blocks += std::string("$I") + q + " << EOD\n";
    for (std::size_t r = 0; r < t.rows.size(); ++r) {
      const auto truth = t.optional_number(r, q);
      const auto est = t.optional_number(r, std::string(q) + "_est");
      const auto sig = t.optional_number(r, std::string(q) + "_sigma");
      if (!truth || !est) continue;
      const auto pre = t.optional_number(r, "pre_peak");
      blocks += num(*truth) + " " + num(*est) + " " + num(sig ? *sig : 0.0) + " " + num(pre ? *pre : 1) + "\n";
    }
    blocks += "EOD\n";
  }
  std::string s = "set multiplot layout 1,3 title " +
                  gp_quote("Validation: " + fs::path(opt.validation).filename().string()) + " noenhanced\n";
  s += "unset logscale x\nset format x '%g'\nset size ratio -1\n";
  s += "set xlabel 'measured C_{ij}/E*'\nset ylabel 'predicted (Eq. 29)'\nplot ";
  for (int m = 0; m < 7; ++m)
    s += "$M" + std::to_string(m) + " using 1:2 with points pt " + std::to_string(m + 1) + " title '" +
         (m < 6 ? std::string(kModuli[m]).insert(1, "_{") + "}" : std::string("K")) + "', ";
  s += "x with lines lc rgb 'black' title 'y = x'\n";
  s += "set size noratio\n";
  s += "set xlabel 'true Z_c'\nset ylabel 'inverted Z_c (± σ)'\n";
  s += "plot $Izc using 1:($4 > 0.5 ? $2 : NaN):3 with yerrorbars pt 7 title 'pre-peak', "
       "$Izc using 1:($4 > 0.5 ? NaN : $2):3 with yerrorbars pt 6 title 'post-peak', x with lines lc rgb 'black' title 'y = x'\n";
  s += "set xlabel 'true a_c'\nset ylabel 'inverted a_c (± σ)'\n";
  s += "plot $Iac using 1:($4 > 0.5 ? $2 : NaN):3 with yerrorbars pt 7 title 'pre-peak', "
       "$Iac using 1:($4 > 0.5 ? NaN : $2):3 with yerrorbars pt 6 title 'post-peak', x with lines lc rgb 'black' title 'y = x'\n";
  s += "unset multiplot\n";
  return blocks + s;
}

bool executable(const std::string& p) { return !p.empty() && ::access(p.c_str(), X_OK) == 0 && !fs::is_directory(p); }

}  // namespace

const char* name(Figure f) {
  switch (f) {
    case Figure::Stress: return "stress";
    case Figure::Moduli: return "moduli";
    case Figure::Micro: return "micro";
    case Figure::Bulk: return "bulk";
    case Figure::Fabric: return "fabric";
    case Figure::Validation: return "validation";
  }
  return "?";
}

std::vector<Figure> figures_from_name(const std::string& n, bool have_validation) {
  for (Figure f : {Figure::Stress, Figure::Moduli, Figure::Micro, Figure::Bulk, Figure::Fabric, Figure::Validation})
    if (n == name(f)) return {f};
  if (n == "all") {
    std::vector<Figure> v = {Figure::Stress, Figure::Moduli, Figure::Micro, Figure::Bulk, Figure::Fabric};
    if (have_validation) v.push_back(Figure::Validation);
    return v;
  }
  throw ConfigError("plot: unknown figure '" + n + "' (stress, moduli, micro, bulk, fabric, validation, all)");
}

void PlotOptions::validate() const {
  if (out_prefix.empty()) throw ConfigError("plot: --out PREFIX is required");
  if (!png && !svg) throw ConfigError("plot: no output format (--format png,svg)");
  if (!(mean_l2 > 0) || !std::isfinite(mean_l2)) throw ConfigError("plot: --mean-l2 must be positive");
  if (width < 100 || height < 100 || width > 10000 || height > 10000)
    throw ConfigError("plot: --size must be between 100 and 10000 pixels");
}

std::string find_gnuplot(const std::string& hint) {
  if (!hint.empty()) return executable(hint) ? hint : "";
  const char* path = std::getenv("PATH");
  std::istringstream in(path ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(in, dir, ':')) {
    const std::string p = (dir.empty() ? std::string(".") : dir) + "/gnuplot";
    if (executable(p)) return p;
  }
  return "";
}

std::string figure_script(Figure f, const PlotOptions& opt, const std::string& image_base) {
  opt.validate();
  std::string data, body;
  Calibration cal;
  const bool have_cal = !opt.calibration.empty();
  if (have_cal) cal = read_calibration(opt.calibration);
  if (f == Figure::Validation) {
    if (opt.validation.empty()) throw ConfigError("plot validation: --validation FILE (validate --out) is required");
    body = body_validation(opt);
  } else {
    if (opt.trajectories.empty()) throw ConfigError(std::string("plot ") + name(f) + ": --trajectory FILE... is required");
    std::vector<Curve> cs = load(opt);
    // Eq. 29's lines are evaluated at the rows' Phi Z_c: in the count the
    // calibration was fitted in, or they would be shifted by the rattlers
    // (docs/calibrate.md, "Which particles Z_c counts").
    if (have_cal)
      for (Curve& c : cs) c.t = with_zc_count(std::move(c.t), cal.zc_count.value_or(ZcCount::NonRattlers));
    for (std::size_t k = 0; k < cs.size(); ++k)
      data += trajectory_block(static_cast<int>(k), cs[k], have_cal ? &cal : nullptr, opt.log_strain);
    switch (f) {
      case Figure::Stress: body = body_stress(cs, opt); break;
      case Figure::Moduli: body = body_moduli(cs, opt, have_cal); break;
      case Figure::Micro:
        body = body_micro(cs, opt, have_cal ? cal.zc_count.value_or(ZcCount::NonRattlers) : ZcCount::NonRattlers);
        break;
      case Figure::Bulk: body = body_bulk(cs, opt, have_cal ? &cal : nullptr); break;
      case Figure::Fabric: body = body_fabric(cs, have_cal ? &cal : nullptr); break;
      case Figure::Validation: break;
    }
  }
  std::string s = "# polyelastic plot " + std::string(name(f)) + " (gnuplot script; data inline)\n";
  s += data + header_common();
  const std::string size = std::to_string(opt.width) + "," + std::to_string(opt.height);
  if (opt.png) {
    s += "set terminal pngcairo size " + size + " enhanced font 'sans,11'\n";
    s += "set output " + gp_quote(image_base + ".png.part") + "\n" + body + "unset output\n";
  }
  if (opt.svg) {
    // `reset` restores the plot settings and keeps the datablocks.
    s += "reset\n" + header_common();
    s += "set terminal svg size " + size + " enhanced font 'sans,11' background rgb 'white'\n";
    s += "set output " + gp_quote(image_base + ".svg.part") + "\n" + body + "unset output\n";
  }
  return s;
}

PlotSummary make_plots(const std::vector<Figure>& figures, const PlotOptions& opt) {
  opt.validate();
  PlotSummary sum;
  sum.gnuplot = find_gnuplot(opt.gnuplot);
  if (sum.gnuplot.empty())
    throw ConfigError(opt.gnuplot.empty()
                          ? "plot: gnuplot not found on PATH; install it (Debian: apt-get install gnuplot-nox) "
                            "or give --gnuplot PATH. Nothing else in polyelastic needs it."
                          : "plot: --gnuplot " + opt.gnuplot + " is not an executable file");
  const fs::path dir = fs::path(opt.out_prefix).parent_path();
  if (!dir.empty()) fs::create_directories(dir);
  for (Figure f : figures) {
    const std::string base = opt.out_prefix + "-" + name(f);
    const std::string script = base + ".gp";
    write_file_atomic(script, figure_script(f, opt, base));
    sum.scripts.push_back(script);
    const std::string log = base + ".gnuplot.log";
    // gnuplot's own messages go to a log beside the script, quoted on failure.
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    std::vector<std::string> args = {sum.gnuplot, script};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, sum.gnuplot.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw Error("plot: cannot start " + sum.gnuplot + ": " + std::strerror(rc));
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    std::string msg;
    {
      std::FILE* in = std::fopen(log.c_str(), "r");
      if (in) {
        char b[4096];
        const std::size_t n = std::fread(b, 1, sizeof b - 1, in);
        b[n] = 0;
        msg = b;
        std::fclose(in);
      }
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
      throw Error("plot " + std::string(name(f)) + ": gnuplot failed (" +
                  (WIFEXITED(status) ? "exit " + std::to_string(WEXITSTATUS(status)) : std::string("signal")) +
                  ") on " + script + ":\n" + msg);
    std::error_code ec;
    fs::remove(log, ec);
    for (const char* ext : {".png", ".svg"}) {
      if ((std::string(ext) == ".png" && !opt.png) || (std::string(ext) == ".svg" && !opt.svg)) continue;
      const std::string part = base + ext + ".part", final_name = base + ext;
      if (!fs::exists(part)) throw Error("plot " + std::string(name(f)) + ": gnuplot wrote no " + final_name);
      fs::rename(part, final_name);
      sum.images.push_back(final_name);
    }
  }
  return sum;
}

}  // namespace polyelastic::plot
