#include "polyelastic/inverse/run.hpp"

#include <cmath>

#include "polyelastic/common/error.hpp"
#include "polyelastic/inverse/measurements.hpp"
#include "polyelastic/model/calibration.hpp"

namespace polyelastic {

InvertRun run_invert(const InvertRequest& req) {
  const bool from_file = !req.measurements_path.empty();
  if (from_file == req.single.has_value())
    throw ConfigError("give either a measurements file or one measurement on the command line, not both");

  // Units: every stress-like option is given in req.unit and converted to Pa.
  LabUnits units;
  InverseOptions opt = req.options;
  if (!req.unit.empty()) {
    units.pascal_per_unit = pascal_per_unit(req.unit);
    const double f = units.pascal_per_unit;
    if (req.options.estar != 1.0) opt.estar *= f;  // 1 = not given
    opt.sigma_abs *= f;
    opt.hertz.E *= f;
    opt.hertz.sigma_E *= f;
  }
  if (req.kn || req.d) {
    if (!(req.kn && req.d)) throw ConfigError("linear contacts: give both k_n (N/m) and d (m) for E* = k_n/d");
    if (!(*req.kn > 0 && *req.d > 0)) throw ConfigError("k_n and d must be positive");
    if (req.options.estar != 1.0) throw ConfigError("give E* either directly (estar) or as k_n/d, not both");
    if (opt.hertz.enabled) throw ConfigError("k_n/d is the E* of linear contacts: not with Hertz contacts");
    if (!units.physical()) throw ConfigError("E* = k_n/d is in Pa: give the unit of the moduli (--unit)");
    opt.estar = *req.kn / *req.d;  // N/m / m = Pa
  }
  if (opt.hertz.enabled && !units.physical())
    throw ConfigError("Hertz contacts need physical units: give the unit of the moduli, p and E (--unit)");
  if (units.physical() && !opt.hertz.enabled && req.options.estar == 1.0 && !req.kn)
    throw ConfigError("moduli in " + req.unit + " need E* to be normalized: give --estar, --kn and --d, or --hertz");
  opt.validate();

  const Calibration cal = read_calibration(req.calibration_path);
  if (req.alpha_t) check_alpha_t(cal, req.calibration_path, *req.alpha_t);

  std::vector<Measurement> ms;
  std::string source;
  if (from_file) {
    ms = read_measurements(req.measurements_path);
    source = req.measurements_path;
  } else {
    source = "command line";
    validate_measurement(*req.single, source);
    ms.push_back(*req.single);
  }
  const bool default_p = req.default_pressure == req.default_pressure;
  if (default_p && !(req.default_pressure > 0)) throw ConfigError("the confining pressure p must be positive");
  const bool default_mu = req.default_friction == req.default_friction;
  if (default_mu && !(std::isfinite(req.default_friction) && req.default_friction >= 0))
    throw ConfigError("the interparticle friction mu must be a finite number >= 0");
  for (auto& m : ms) {
    if (default_mu && !(m.friction == m.friction)) m.friction = req.default_friction;
    if (cal.params.friction_dependent() && !(m.friction == m.friction))
      throw InputError(source, m.line,
                       "'" + m.id + "': the calibration " + req.calibration_path +
                           " has a friction slope (t_ij, Eq. 29': s_ij + t_ij mu): give the interparticle "
                           "friction of the state (column mu, or --friction)");
    if (default_p && !(m.pressure == m.pressure)) {
      m.pressure = req.default_pressure;
      m.sigma_pressure = req.default_sigma_pressure;
    }
    if (opt.hertz.enabled && !(m.pressure == m.pressure))
      throw InputError(source, m.line,
                       "'" + m.id + "': Hertz contacts need the confining pressure p (column p or --p)");
    m = resolve_lab_quantities(m, units, source);
  }

  InvertRun run{Inverter(cal, opt), InversionContext{req.calibration_path, source}, ms, {}, {}};
  run.results = run.inverter.invert(ms);
  for (std::size_t i = 0; i < ms.size(); ++i) {
    const auto& r = run.results[i];
    if (r.status == InverseStatus::kFailed) {
      std::string where = from_file ? source + ":" + std::to_string(ms[i].line) : source;
      throw NumericalError(where + ": '" + r.id + "': inversion failed: " + r.message);
    }
  }
  run.trends = summarize_trends(run.measurements, run.results);
  return run;
}

}  // namespace polyelastic
