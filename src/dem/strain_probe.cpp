#include "polyelastic/dem/strain_probe.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "polyelastic/common/error.hpp"

namespace polyelastic::dem {

const char* name(ProbeScheme s) {
  return s == ProbeScheme::AxialPaper ? "paper" : "components";
}

ProbeScheme probe_scheme_from_name(const std::string& n) {
  if (n == "components") return ProbeScheme::PerComponent;
  if (n == "paper") return ProbeScheme::AxialPaper;
  throw ConfigError("unknown probe scheme '" + n + "' (expected components or paper)");
}

void StrainProbeOptions::validate() const {
  if (!(strain > 0) || strain > 1e-5)
    throw ConfigError("probe strain increment must be in (0, 1e-5] (linear regime, paper Sect. 4)");
  if (ramp_steps < 1) throw ConfigError("probe ramp_steps must be >= 1");
  if (!(drag >= 0) || !std::isfinite(drag)) throw ConfigError("probe drag must be >= 0");
  if (!(relax_time > 0) || !std::isfinite(relax_time)) throw ConfigError("probe relax_time must be positive");
  if (!(servo_modulus > 0) || !std::isfinite(servo_modulus) || !(servo_time > 0) ||
      !std::isfinite(servo_time))
    throw ConfigError("probe servo modulus and time must be positive");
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

// Small-strain increment of the cell h against the reference cell h_ref,
// Voigt with engineering shears: sym(h h_ref^-1) - I.
probe::Voigt6Vector cell_strain_increment(const Eigen::Matrix3d& h, const Eigen::Matrix3d& h_ref) {
  const Eigen::Matrix3d F = h * h_ref.inverse();
  const Eigen::Matrix3d e = 0.5 * (F + F.transpose()) - Eigen::Matrix3d::Identity();
  probe::Voigt6Vector v;
  v << e(0, 0), e(1, 1), e(2, 2), 2 * e(1, 2), 2 * e(2, 0), 2 * e(0, 1);
  return v;
}

// The paper's scheme (Eqs. 4-5): two stress-controlled probes, each against a
// reference run with the same servo and no imposed strain.
StrainProbeResult axial_probes(const Scene& start, const EngineOptions& eo,
                               const StrainProbeOptions& opt) {
  StrainProbeResult res;
  res.scheme = ProbeScheme::AxialPaper;
  const std::int64_t chunk = 10;
  struct Out {
    probe::Voigt6Vector stress;
    Eigen::Matrix3d h;
    double estar;
  };
  auto run = [&](int axis, int shear, bool imposed) {
    Engine e(start, eo);
    const double tau = e.time_unit(), dt = e.dt(), estar = e.estar();
    const Eigen::Vector3d target = e.stress().diagonal();
    const double gain = 1.0 / (opt.servo_modulus * estar * opt.servo_time * tau);
    const double rate_max = std::max(10 * opt.strain, 1e-6) / tau;
    const double ramp = opt.ramp_steps * dt;
    Eigen::Matrix3d L_imposed = Eigen::Matrix3d::Zero();
    if (imposed) {
      static const int a[6] = {0, 1, 2, 1, 2, 0}, b[6] = {0, 1, 2, 2, 0, 1};
      L_imposed(axis, axis) = -opt.strain / ramp;  // compression, as in the paper
      L_imposed(a[shear], b[shear]) = L_imposed(b[shear], a[shear]) = 0.5 * opt.strain / ramp;
    }
    const std::int64_t relax = std::llround(opt.relax_time * tau / dt);
    const std::int64_t total = opt.ramp_steps + relax;
    for (std::int64_t s = 0; s < total;) {
      const std::int64_t n = std::min(chunk, s < opt.ramp_steps ? opt.ramp_steps - s : total - s);
      Eigen::Matrix3d L = s < opt.ramp_steps ? L_imposed : Eigen::Matrix3d::Zero();
      const Eigen::Matrix3d sig = e.stress();
      for (int k = 0; k < 3; ++k)
        if (k != axis) L(k, k) = std::clamp(gain * (sig(k, k) - target[k]), -rate_max, rate_max);
      e.set_velocity_gradient(L);
      e.run(n);
      if (e.failed()) throw NumericalError("strain probe run failed: " + e.failure());
      s += n;
    }
    const double el = e.elastic_energy();
    res.max_ke_ratio = std::max(res.max_ke_ratio, el > 0 ? e.kinetic_energy() / el : 0.0);
    res.steps += total;
    return Out{voigt_stress(e.stress()), e.cell().h(), estar};
  };
  probe::AxialProbe* dst[2] = {&res.axial_z, &res.axial_x};
  const int axes[2] = {kZZ, kXX}, shears[2] = {kZX, kXY};
  for (int k = 0; k < 2; ++k) {
    const Out ref = run(axes[k], shears[k], false);
    const Out prb = run(axes[k], shears[k], true);
    dst[k]->axis = axes[k];
    dst[k]->shear = shears[k];
    dst[k]->strain = cell_strain_increment(prb.h, ref.h);
    // Compressive-positive engine stress -> tension-positive increment, over E*.
    dst[k]->stress = -(prb.stress - ref.stress) / ref.estar;
    double held = 0;
    for (int j = 0; j < 3; ++j)
      if (j != axes[k]) held = std::max(held, std::abs(dst[k]->stress[j]));
    res.max_held_stress =
        std::max(res.max_held_stress, held / std::max(std::abs(dst[k]->stress[axes[k]]), 1e-300));
  }
  const probe::AxialProbeFit fit = probe::ti_from_axial_probes(res.axial_z, res.axial_x);
  res.ti = fit.ti;
  res.lsq_residual = fit.rms_residual;
  res.voigt = to_voigt(res.ti);
  res.sym_residual = res.ti.sym_residual();
  return res;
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
  if (opt.scheme == ProbeScheme::AxialPaper) {
    res = axial_probes(start, eo, opt);
    res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return res;
  }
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
