#include "polyelastic/inverse/run.hpp"

#include "polyelastic/common/error.hpp"
#include "polyelastic/inverse/measurements.hpp"
#include "polyelastic/model/calibration.hpp"

namespace polyelastic {

InvertRun run_invert(const InvertRequest& req) {
  const bool from_file = !req.measurements_path.empty();
  if (from_file == req.single.has_value())
    throw ConfigError("give either a measurements file or one measurement on the command line, not both");
  req.options.validate();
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

  InvertRun run{Inverter(cal, req.options), InversionContext{req.calibration_path, source}, {}};
  run.results = run.inverter.invert(ms);
  for (std::size_t i = 0; i < ms.size(); ++i) {
    const auto& r = run.results[i];
    if (r.status == InverseStatus::kFailed) {
      std::string where = from_file ? source + ":" + std::to_string(ms[i].line) : source;
      throw NumericalError(where + ": '" + r.id + "': inversion failed: " + r.message);
    }
  }
  return run;
}

}  // namespace polyelastic
