#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "polyelastic/dem/neighbor_list.hpp"

using namespace polyelastic;
using namespace polyelastic::dem;

namespace {

struct Config {
  PeriodicCell cell;
  std::vector<double> x, r;
};

Config random_config(const Eigen::Matrix3d& h, int n, std::uint64_t seed) {
  Config c{PeriodicCell(h), {}, {}};
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1), ur(0.3, 0.7);
  for (int i = 0; i < n; ++i) {
    // Some particles outside the primary cell: the list must wrap them.
    const Eigen::Vector3d s(3 * u(rng) - 1, u(rng), u(rng));
    const Eigen::Vector3d x = h * s;
    for (int k = 0; k < 3; ++k) c.x.push_back(x[k]);
    c.r.push_back(ur(rng));
  }
  return c;
}

std::vector<std::array<int, 2>> list_pairs(const NeighborList& nl) {
  std::vector<std::array<int, 2>> out;
  for (int i = 0; i < nl.n_particles(); ++i)
    for (int k = nl.start()[i]; k < nl.start()[i + 1]; ++k) out.push_back({i, nl.neighbor()[k]});
  return out;
}

}  // namespace

TEST(NeighborList, EqualsBruteForceInSheardAndDeformedCells) {
  std::vector<Eigen::Matrix3d> cells;
  Eigen::Matrix3d h;
  h << 12, 0, 0, 0, 12, 0, 0, 0, 12;
  cells.push_back(h);
  h << 12, 4, -2, 0, 10, 3, 0, 0, 14;  // strongly sheared, non-orthogonal
  cells.push_back(h);
  h << 11, 0, 0, 2.5, 13, 0, -1.5, 2, 12;  // lower-triangular shear
  cells.push_back(h);
  h << 7, 1, 0, 0, 7, 0, 0, 0, 30;  // fewer than 3 bins along two axes
  cells.push_back(h);
  for (std::size_t c = 0; c < cells.size(); ++c) {
    Config cfg = random_config(cells[c], 1500, 7 + c);
    const int n = static_cast<int>(cfg.r.size());
    wrap_positions(cfg.cell, cfg.x.data(), n);
    NeighborList nl;
    ASSERT_TRUE(nl.build(cfg.cell, cfg.x.data(), cfg.r.data(), n, 0.2)) << nl.error();
    const auto brute = brute_force_pairs(cfg.cell, cfg.x.data(), cfg.r.data(), n, 0.2);
    EXPECT_EQ(list_pairs(nl), brute) << "cell " << c;
    EXPECT_GT(brute.size(), 100u);
    // Rows found on 2 and 3 threads: the same list, pair for pair, with the
    // same images (threads fill consecutive row ranges).
    for (int threads : {2, 3}) {
      NeighborList nt;
      ASSERT_TRUE(nt.build(cfg.cell, cfg.x.data(), cfg.r.data(), n, 0.2, threads)) << nt.error();
      ASSERT_EQ(nt.n_pairs(), nl.n_pairs()) << "cell " << c << ", " << threads << " threads";
      EXPECT_TRUE(std::equal(nl.start(), nl.start() + n + 1, nt.start())) << "cell " << c;
      EXPECT_TRUE(std::equal(nl.neighbor(), nl.neighbor() + nl.n_pairs(), nt.neighbor())) << "cell " << c;
      EXPECT_TRUE(std::equal(nl.image(), nl.image() + nl.n_pairs(), nt.image())) << "cell " << c;
    }
    // The stored image gives the minimum-image branch vector.
    std::array<V3, 27> shift;
    NeighborList::shift_table(cfg.cell, shift);
    for (int i = 0; i < n; ++i)
      for (int k = nl.start()[i]; k < nl.start()[i + 1]; ++k) {
        const int j = nl.neighbor()[k];
        const V3 l = V3::load(&cfg.x[3 * j]) - V3::load(&cfg.x[3 * i]) + shift[nl.image()[k]];
        const Eigen::Vector3d mi = cfg.cell.minimum_image(
            Eigen::Vector3d(cfg.x[3 * j] - cfg.x[3 * i], cfg.x[3 * j + 1] - cfg.x[3 * i + 1],
                            cfg.x[3 * j + 2] - cfg.x[3 * i + 2]));
        EXPECT_NEAR(l.x, mi[0], 1e-12);
        EXPECT_NEAR(l.y, mi[1], 1e-12);
        EXPECT_NEAR(l.z, mi[2], 1e-12);
      }
  }
}

TEST(NeighborList, RebuildCriterionCoversAffineDeformation) {
  Eigen::Matrix3d h = 12 * Eigen::Matrix3d::Identity();
  Config cfg = random_config(h, 500, 3);
  const int n = static_cast<int>(cfg.r.size());
  wrap_positions(cfg.cell, cfg.x.data(), n);
  NeighborList nl;
  ASSERT_TRUE(nl.build(cfg.cell, cfg.x.data(), cfg.r.data(), n, 0.2));
  EXPECT_FALSE(nl.needs_rebuild(cfg.cell, cfg.x.data()));
  // A small affine shear (positions follow the cell) within the budget ...
  Eigen::Matrix3d L = Eigen::Matrix3d::Zero();
  L(0, 1) = 1.0;
  PeriodicCell c2 = cfg.cell;
  c2.deform(L, 0.01);  // ||F - I|| r_c = 0.01 * 1.6 < 0.2
  const Eigen::Matrix3d F = c2.h() * cfg.cell.h_inv();
  std::vector<double> y(cfg.x.size());
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d yi = F * Eigen::Vector3d(cfg.x[3 * i], cfg.x[3 * i + 1], cfg.x[3 * i + 2]);
    for (int k = 0; k < 3; ++k) y[3 * i + k] = yi[k];
  }
  EXPECT_FALSE(nl.needs_rebuild(c2, y.data()));
  // ... but a large one triggers a rebuild, though no particle moved relative to the flow.
  c2.deform(L, 0.2);
  EXPECT_TRUE(nl.needs_rebuild(c2, y.data()));
  // And a single particle displaced by more than skin/2 does too.
  y = cfg.x;
  y[0] += 0.11;
  EXPECT_TRUE(nl.needs_rebuild(cfg.cell, y.data()));
}

TEST(NeighborList, RefusesCutoffAboveHalfTheCellWidth) {
  Eigen::Matrix3d h = 2.0 * Eigen::Matrix3d::Identity();
  std::vector<double> x = {0.1, 0.1, 0.1, 1.0, 1.0, 1.0}, r = {0.5, 0.5};
  NeighborList nl;
  EXPECT_FALSE(nl.build(PeriodicCell(h), x.data(), r.data(), 2, 0.1));
  EXPECT_NE(std::string(nl.error()).find("half"), std::string::npos);
}
