#include "polyelastic/dem/strain_probe.hpp"

#include <chrono>
#include <cmath>

#include "polyelastic/common/error.hpp"

namespace polyelastic::dem {

void StrainProbeOptions::validate() const {
  if (!(strain > 0) || strain > 1e-5)
    throw ConfigError("probe strain increment must be in (0, 1e-5] (linear regime, paper Sect. 4)");
  if (ramp_steps < 1) throw ConfigError("probe ramp_steps must be >= 1");
  if (!(drag >= 0) || !std::isfinite(drag)) throw ConfigError("probe drag must be >= 0");
  if (!(relax_time > 0) || !std::isfinite(relax_time)) throw ConfigError("probe relax_time must be positive");
}

namespace {

Eigen::Matrix<double, 6, 1> voigt_stress(const Eigen::Matrix3d& s) {
  Eigen::Matrix<double, 6, 1> v;
  v << s(0, 0), s(1, 1), s(2, 2), s(1, 2), s(2, 0), s(0, 1);
  return v;
}

// Symmetric velocity gradient whose integral over `steps` steps of dt is the
// Voigt unit strain k times delta (engineering shear: off-diagonal delta / 2).
Eigen::Matrix3d strain_rate(int k, double delta, double duration) {
  static const int a[6] = {0, 1, 2, 1, 2, 0}, b[6] = {0, 1, 2, 2, 0, 1};
  Eigen::Matrix3d L = Eigen::Matrix3d::Zero();
  if (k < 3) {
    L(k, k) = delta / duration;
  } else {
    L(a[k], b[k]) = L(b[k], a[k]) = 0.5 * delta / duration;
  }
  return L;
}

}  // namespace

StrainProbeResult strain_probe_moduli(const Scene& scene, const EngineOptions& eo_in,
                                      const StrainProbeOptions& opt) {
  opt.validate();
  const auto t0 = std::chrono::steady_clock::now();
  EngineOptions eo = eo_in;
  eo.drag = opt.drag;
  StrainProbeResult res;
  Scene start = scene;
  start.velocity_gradient.setZero();
  auto run = [&](int k) {
    Engine e(start, eo);
    const double tau = e.time_unit(), dt = e.dt();
    const std::int64_t relax = std::llround(opt.relax_time * tau / dt);
    // The reference runs the ramp steps unstrained, so that all seven runs
    // have the same number of steps.
    if (k >= 0) e.set_velocity_gradient(strain_rate(k, opt.strain, opt.ramp_steps * dt));
    e.run(opt.ramp_steps);
    e.set_velocity_gradient(Eigen::Matrix3d::Zero());
    e.run(relax);
    if (e.failed()) throw NumericalError("strain probe run failed: " + e.failure());
    const double el = e.elastic_energy();
    res.max_ke_ratio = std::max(res.max_ke_ratio, el > 0 ? e.kinetic_energy() / el : 0.0);
    res.steps += opt.ramp_steps + relax;
    return std::make_pair(voigt_stress(e.stress()), e.estar());
  };
  const auto [s0, estar] = run(-1);
  for (int k = 0; k < 6; ++k) {
    const auto sk = run(k).first;
    // Compressive-positive stress against tension-positive strain: minus sign.
    res.voigt.col(k) = -(sk - s0) / (opt.strain * estar);
  }
  res.voigt = 0.5 * (res.voigt + res.voigt.transpose()).eval();
  res.ti = ti_entries(res.voigt);
  res.sym_residual = res.ti.sym_residual();
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace polyelastic::dem
