#pragma once
// The tri-periodic simulation cell as a small value type.
//
// h is a general 3x3 matrix whose columns are the cell vectors; a point x has
// fractional coordinates s = h^-1 x, and the primary image has s in [0, 1)^3.
//
// Limits (stated, not hidden):
//  - minimum_image() rounds fractional components. It returns the true shortest
//    image for every separation shorter than half the smallest perpendicular
//    width of the cell (min_width()/2): such a vector has all |s_k| < 1/2. Longer
//    separations, or strongly sheared cells, may get a non-shortest image, so
//    interaction cut-offs must stay below min_width()/2 (checked by the engine).
//  - deform() integrates dh/dt = L h with explicit Euler over one step; the
//    engine keeps the step strain small (<< 1), where that is exact to O(dt^2).
#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>

#include "polyelastic/common/error.hpp"

namespace polyelastic {

class PeriodicCell {
 public:
  PeriodicCell() : PeriodicCell(Eigen::Matrix3d::Identity()) {}
  explicit PeriodicCell(const Eigen::Matrix3d& h) { set_h(h); }
  static PeriodicCell cubic(double length) {
    if (!(length > 0)) throw ConfigError("cell length must be positive");
    return PeriodicCell(length * Eigen::Matrix3d::Identity());
  }

  const Eigen::Matrix3d& h() const { return h_; }
  const Eigen::Matrix3d& h_inv() const { return h_inv_; }
  double volume() const { return volume_; }

  /// Replaces the cell matrix; throws ConfigError if it is singular or
  /// left-handed (det h <= 0) or not finite.
  void set_h(const Eigen::Matrix3d& h) {
    if (!h.allFinite()) throw ConfigError("cell matrix is not finite");
    const double det = h.determinant();
    if (!(det > 0)) throw ConfigError("cell matrix must have a positive determinant");
    h_ = h;
    h_inv_ = h.inverse();
    volume_ = det;
  }

  Eigen::Vector3d to_fractional(const Eigen::Vector3d& x) const { return h_inv_ * x; }
  Eigen::Vector3d to_cartesian(const Eigen::Vector3d& s) const { return h_ * s; }

  /// Position mapped into the primary image (fractional coordinates in [0, 1)).
  Eigen::Vector3d wrap(const Eigen::Vector3d& x) const {
    Eigen::Vector3d s = to_fractional(x);
    for (int k = 0; k < 3; ++k) {
      s[k] -= std::floor(s[k]);
      if (s[k] >= 1.0) s[k] = 0.0;  // -tiny wraps to 1.0 after floor in rounding
    }
    return to_cartesian(s);
  }

  /// Minimum-image separation (see the limits above).
  Eigen::Vector3d minimum_image(const Eigen::Vector3d& dx) const {
    Eigen::Vector3d s = h_inv_ * dx;
    for (int k = 0; k < 3; ++k) s[k] -= std::nearbyint(s[k]);
    return h_ * s;
  }

  /// Perpendicular width of the cell across face k (distance between the two
  /// planes spanned by the other two cell vectors): V / |a_i x a_j|.
  double width(int k) const {
    const Eigen::Vector3d a = h_.col((k + 1) % 3), b = h_.col((k + 2) % 3);
    return volume_ / a.cross(b).norm();
  }
  double min_width() const { return std::fmin(width(0), std::fmin(width(1), width(2))); }

  /// Deforms the cell by the velocity gradient L over a time dt: h <- (I + L dt) h.
  /// Affine: fractional coordinates are unchanged, Cartesian positions follow.
  void deform(const Eigen::Matrix3d& velocity_gradient, double dt) {
    set_h((Eigen::Matrix3d::Identity() + dt * velocity_gradient) * h_);
  }

 private:
  Eigen::Matrix3d h_;
  Eigen::Matrix3d h_inv_;
  double volume_ = 1.0;
};

}  // namespace polyelastic
