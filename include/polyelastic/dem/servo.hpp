#pragma once
// Stress-controlled cell: a proportional servo that turns the mismatch between
// the measured and the target stress into a strain rate of the cell,
//     L_kk = clamp((sigma_kk - sigma*_kk) / (M T), -rate_max, rate_max)
// (compressive stress positive, L_kk > 0 expands), with M a stiffness scale
// (a lower estimate of the packing's modulus, in E*) and T the servo time.
// The pressure then relaxes to its target with the time constant ~ M T / (3 K),
// which must stay well above the time sound needs to cross the cell, so that
// the packing follows quasi-statically; rate_max bounds the inertial number.
//
// Each axis is either stress-controlled (target sigma_kk) or strain-controlled
// (imposed L_kk), so that triaxial compression holds sigma_xx = sigma_yy = p
// while imposing eps_z'. Isotropic control uses the mean pressure for all three
// axes and keeps the cell shape.
#include <array>

#include <Eigen/Core>

namespace polyelastic::dem {

struct ServoOptions {
  double modulus = 0.1;     ///< M, in E*
  double time = 100.0;      ///< T, in tau
  double max_rate = 1e-4;   ///< rate_max, per tau
  void validate() const;    ///< throws ConfigError
};

class StressServo {
 public:
  /// Isotropic: p = tr(sigma)/3 held at p_target (in E*).
  static StressServo isotropic(double p_target, const ServoOptions& opt);
  /// Triaxial: sigma_xx = sigma_yy = p_lateral held, L_zz = -eps_rate_z imposed
  /// (eps_rate_z > 0 compresses), rates per tau.
  static StressServo triaxial(double p_lateral, double eps_rate_z, const ServoOptions& opt);

  /// Velocity gradient (per tau) for the measured stress (in E*).
  Eigen::Matrix3d velocity_gradient(const Eigen::Matrix3d& stress) const;
  double target_pressure() const { return target_[0]; }

 private:
  ServoOptions opt_;
  bool isotropic_ = true;
  std::array<bool, 3> controlled_{{true, true, true}};
  std::array<double, 3> target_{{0, 0, 0}};
  std::array<double, 3> imposed_{{0, 0, 0}};
};

}  // namespace polyelastic::dem
