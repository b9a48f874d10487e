#pragma once
// Farming independent runs over processes (issue 7, "Scale-out"): a campaign
// of many runs (shapes x frictions x seeds) where every run writes its own
// files, then one fit over all of them. With MPI (`mpirun -np R ...` or Slurm's
// `srun -n R ...`) rank r takes runs r, r + R, r + 2R, ...; all ranks meet at
// a barrier; rank 0 alone does the final step (the fit). The same code runs
// without MPI as one rank that takes every run, so a single-process run and an
// R-rank run with the same seeds do the same runs and give the same result.
//
// MPI is optional at build time (CMake find_package(MPI)); built_with_mpi()
// says which. world_group() initialises MPI only when the process was started
// by an MPI launcher (Open MPI, PMI/PMIx or Slurm environment), so the plain
// executable never needs mpirun.
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace polyelastic::farm {

/// Runs of `rank` among `size` ranks for n_runs runs: rank, rank + size, ...
/// Every run is taken by exactly one rank; counts differ by at most one.
/// Throws ConfigError for size < 1, rank outside [0, size) or n_runs < 0.
std::vector<int> runs_of_rank(int n_runs, int rank, int size);

/// A group of cooperating processes.
class Group {
 public:
  virtual ~Group() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  /// Waits for every rank; returns true on every rank if any rank passed true.
  /// (MPI: a waiting rank sleeps between polls rather than spinning a core.)
  virtual bool barrier_any(bool flag) = 0;
  virtual std::string kind() const = 0;  ///< "serial" or "mpi"
  /// Ends every rank of the group with exit status `code` (MPI_Abort): for an
  /// error on one rank while the others may be waiting in a collective, where
  /// returning normally would leave them blocked. Apps only.
  [[noreturn]] virtual void abort(int code) = 0;
};

/// One process: rank 0 of 1.
class SerialGroup final : public Group {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  bool barrier_any(bool flag) override { return flag; }
  std::string kind() const override { return "serial"; }
  [[noreturn]] void abort(int code) override;
};

/// True when the library was built with MPI.
bool built_with_mpi();
/// True when the environment shows an MPI launcher (OMPI_COMM_WORLD_SIZE,
/// PMI_SIZE, PMIX_RANK, SLURM_NTASKS with SLURM_PROCID).
bool launched_by_mpi();

/// MPI_COMM_WORLD when built with MPI and launched by an MPI launcher (MPI is
/// initialised here and finalised when the group is destroyed), else a
/// SerialGroup. Throws ConfigError when launched by mpirun with R > 1 ranks
/// but built without MPI (every rank would do every run).
std::unique_ptr<Group> world_group(int* argc, char*** argv);

struct FarmSummary {
  int rank = 0, size = 1;
  std::vector<int> runs;         ///< this rank's runs, in the order they ran
  std::vector<int> failed;       ///< this rank's runs that threw
  std::vector<std::string> messages;  ///< what they threw
  bool any_failed = false;       ///< a run failed on some rank
  bool finished = false;         ///< this rank ran `finish` (rank 0, nothing failed)
};

/// Runs run(k) for each of this rank's runs (a run that throws is recorded
/// and the others go on), then meets the other ranks at a barrier; rank 0
/// then calls finish() unless a run failed on any rank. Exceptions from
/// finish() propagate (rank 0 only; the others have already left the barrier).
FarmSummary farm(Group& group, int n_runs, const std::function<void(int)>& run,
                 const std::function<void()>& finish);

}  // namespace polyelastic::farm
