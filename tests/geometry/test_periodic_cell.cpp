#include <gtest/gtest.h>

#include "polyelastic/geometry/periodic_cell.hpp"

using namespace polyelastic;

TEST(PeriodicCell, WrapAndMinimumImageCubic) {
  const auto c = PeriodicCell::cubic(10.0);
  EXPECT_DOUBLE_EQ(c.volume(), 1000.0);
  const Eigen::Vector3d w = c.wrap({-1.0, 12.0, 5.0});
  EXPECT_NEAR(w[0], 9.0, 1e-12);
  EXPECT_NEAR(w[1], 2.0, 1e-12);
  const Eigen::Vector3d d = c.minimum_image({9.0, -6.0, 4.0});
  EXPECT_NEAR(d[0], -1.0, 1e-12);
  EXPECT_NEAR(d[1], 4.0, 1e-12);
  EXPECT_NEAR(d[2], 4.0, 1e-12);
}

TEST(PeriodicCell, SheardCellMinimumImageIsShortestWithinHalfWidth) {
  Eigen::Matrix3d h;
  h << 10, 3, 0, 0, 10, 0, 0, 0, 12;
  const PeriodicCell c(h);
  EXPECT_NEAR(c.min_width(), 10.0 * 10.0 * 12 / (Eigen::Vector3d(3, 10, 0).cross(Eigen::Vector3d(0, 0, 12)).norm() ), 1e-9);
  // Every short vector, shifted by lattice vectors, comes back unchanged.
  const Eigen::Vector3d dx(1.5, -2.0, 3.0);
  ASSERT_LT(dx.norm(), c.min_width() / 2);
  for (int i = -2; i <= 2; ++i)
    for (int j = -2; j <= 2; ++j) {
      const Eigen::Vector3d shifted = dx + i * h.col(0) + j * h.col(1) - h.col(2);
      EXPECT_LT((c.minimum_image(shifted) - dx).norm(), 1e-12);
    }
}

TEST(PeriodicCell, DeformIsAffine) {
  auto c = PeriodicCell::cubic(2.0);
  const Eigen::Vector3d x(0.5, 1.0, 1.5);
  const Eigen::Vector3d s = c.to_fractional(x);
  Eigen::Matrix3d L = Eigen::Matrix3d::Zero();
  L(2, 2) = -0.01;
  c.deform(L, 1.0);
  EXPECT_NEAR(c.h()(2, 2), 1.98, 1e-15);
  EXPECT_NEAR(c.to_cartesian(s)[2], 1.5 * 0.99, 1e-15);
  EXPECT_THROW(PeriodicCell(Eigen::Matrix3d::Zero()), ConfigError);
  EXPECT_THROW(PeriodicCell::cubic(-1), ConfigError);
}
