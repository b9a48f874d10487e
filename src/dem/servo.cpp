#include "polyelastic/dem/servo.hpp"

#include <algorithm>
#include <cmath>

#include "polyelastic/common/error.hpp"

namespace polyelastic::dem {

void ServoOptions::validate() const {
  if (!(modulus > 0) || !std::isfinite(modulus)) throw ConfigError("servo modulus must be positive");
  if (!(time > 0) || !std::isfinite(time)) throw ConfigError("servo time must be positive");
  if (!(max_rate > 0) || !std::isfinite(max_rate)) throw ConfigError("servo max_rate must be positive");
}

StressServo StressServo::isotropic(double p_target, const ServoOptions& opt) {
  opt.validate();
  if (!(p_target > 0) || !std::isfinite(p_target)) throw ConfigError("target pressure must be positive");
  StressServo s;
  s.opt_ = opt;
  s.isotropic_ = true;
  s.target_ = {p_target, p_target, p_target};
  return s;
}

StressServo StressServo::triaxial(double p_lateral, double eps_rate_z, const ServoOptions& opt) {
  opt.validate();
  if (!(p_lateral > 0) || !std::isfinite(p_lateral)) throw ConfigError("lateral pressure must be positive");
  if (!std::isfinite(eps_rate_z)) throw ConfigError("axial strain rate must be finite");
  StressServo s;
  s.opt_ = opt;
  s.isotropic_ = false;
  s.controlled_ = {true, true, false};
  s.target_ = {p_lateral, p_lateral, 0};
  s.imposed_ = {0, 0, -eps_rate_z};
  return s;
}

Eigen::Matrix3d StressServo::velocity_gradient(const Eigen::Matrix3d& stress) const {
  Eigen::Matrix3d L = Eigen::Matrix3d::Zero();
  const double gain = 1.0 / (opt_.modulus * opt_.time);
  auto rate = [&](double mismatch) {
    return std::clamp(gain * mismatch, -opt_.max_rate, opt_.max_rate);
  };
  if (isotropic_) {
    const double r = rate(stress.trace() / 3.0 - target_[0]);
    L.diagonal().setConstant(r);
    return L;
  }
  for (int k = 0; k < 3; ++k)
    L(k, k) = controlled_[k] ? rate(stress(k, k) - target_[k]) : imposed_[k];
  return L;
}

}  // namespace polyelastic::dem
