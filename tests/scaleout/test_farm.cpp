// The farming layer without MPI: partition of runs over ranks, the serial
// group, failure handling. The 2-rank MPI run is the ctest farm_mpi_2ranks
// (farm_check.cpp under mpirun).
#include <gtest/gtest.h>

#include <set>

#include "polyelastic/common/error.hpp"
#include "polyelastic/farm/farm.hpp"

using namespace polyelastic;

TEST(Farm, RoundRobinTakesEveryRunOnce) {
  for (int size : {1, 2, 3, 7})
    for (int n : {0, 1, 5, 16, 17}) {
      std::multiset<int> all;
      std::size_t lo = 1u << 30, hi = 0;
      for (int r = 0; r < size; ++r) {
        const std::vector<int> mine = farm::runs_of_rank(n, r, size);
        for (std::size_t k = 0; k < mine.size(); ++k) {
          EXPECT_EQ(mine[k], r + static_cast<int>(k) * size);
          all.insert(mine[k]);
        }
        lo = std::min(lo, mine.size());
        hi = std::max(hi, mine.size());
      }
      ASSERT_EQ(all.size(), static_cast<std::size_t>(n));
      for (int k = 0; k < n; ++k) EXPECT_EQ(all.count(k), 1u);
      EXPECT_LE(hi - lo, 1u);
    }
  EXPECT_THROW(farm::runs_of_rank(4, 2, 2), ConfigError);
  EXPECT_THROW(farm::runs_of_rank(4, 0, 0), ConfigError);
  EXPECT_THROW(farm::runs_of_rank(-1, 0, 1), ConfigError);
}

TEST(Farm, SerialGroupRunsAllThenFinishes) {
  farm::SerialGroup g;
  std::vector<int> done;
  int finished = 0;
  const farm::FarmSummary s = farm::farm(g, 5, [&](int k) { done.push_back(k); }, [&] { ++finished; });
  EXPECT_EQ(done, (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(finished, 1);
  EXPECT_TRUE(s.finished);
  EXPECT_FALSE(s.any_failed);
}

TEST(Farm, AFailedRunStopsTheFitButNotTheOtherRuns) {
  farm::SerialGroup g;
  std::vector<int> done;
  bool finished = false;
  const farm::FarmSummary s = farm::farm(
      g, 4,
      [&](int k) {
        if (k == 1) throw NumericalError("run 1 blew up");
        done.push_back(k);
      },
      [&] { finished = true; });
  EXPECT_EQ(done, (std::vector<int>{0, 2, 3}));
  EXPECT_FALSE(finished);
  EXPECT_TRUE(s.any_failed);
  ASSERT_EQ(s.failed, (std::vector<int>{1}));
  EXPECT_EQ(s.messages[0], "run 1 blew up");
}
