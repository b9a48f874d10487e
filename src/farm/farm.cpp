#include "polyelastic/farm/farm.hpp"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <exception>
#include <thread>

#include "polyelastic/common/error.hpp"

#ifdef POLYELASTIC_HAVE_MPI
#include <mpi.h>
#endif

namespace polyelastic::farm {

namespace {

bool env(const char* k) { return std::getenv(k) != nullptr; }

int env_int(const char* k, int def) {
  const char* v = std::getenv(k);
  return v ? std::atoi(v) : def;
}

#ifdef POLYELASTIC_HAVE_MPI
class MpiGroup final : public Group {
 public:
  MpiGroup(int* argc, char*** argv) {
    int inited = 0;
    MPI_Initialized(&inited);
    if (!inited) {
      // Worker threads of a rank (calibrate --jobs) never call MPI: only the
      // main thread does, which FUNNELED allows.
      int provided = 0;
      MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
      owner_ = true;
    }
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  ~MpiGroup() override {
    int fin = 0;
    MPI_Finalized(&fin);
    if (owner_ && !fin) MPI_Finalize();
  }
  MpiGroup(const MpiGroup&) = delete;
  MpiGroup& operator=(const MpiGroup&) = delete;
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  bool barrier_any(bool flag) override {
    // One collective is both the barrier and the "did anything fail" vote.
    // Non-blocking and polled with sleeps: a blocking MPI_Allreduce spins at
    // 100 % of a core for as long as the slowest rank runs (a whole campaign
    // run, on cores the other ranks need when oversubscribed).
    int mine = flag ? 1 : 0, any = 0;
    MPI_Request req;
    MPI_Iallreduce(&mine, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD, &req);
    int done = 0;
    for (int wait_ms = 1;; wait_ms = std::min(2 * wait_ms, 50)) {
      MPI_Test(&req, &done, MPI_STATUS_IGNORE);
      if (done) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(wait_ms));
    }
    return any != 0;
  }
  std::string kind() const override { return "mpi"; }
  [[noreturn]] void abort(int code) override {
    MPI_Abort(MPI_COMM_WORLD, code);
    std::_Exit(code);  // MPI_Abort does not return; this keeps [[noreturn]] honest
  }

 private:
  int rank_ = 0, size_ = 1;
  bool owner_ = false;
};
#endif

}  // namespace

void SerialGroup::abort(int code) { std::_Exit(code); }

std::vector<int> runs_of_rank(int n_runs, int rank, int size) {
  if (size < 1) throw ConfigError("farm: the number of ranks must be >= 1");
  if (rank < 0 || rank >= size) throw ConfigError("farm: rank outside [0, size)");
  if (n_runs < 0) throw ConfigError("farm: negative number of runs");
  std::vector<int> r;
  for (int k = rank; k < n_runs; k += size) r.push_back(k);
  return r;
}

bool built_with_mpi() {
#ifdef POLYELASTIC_HAVE_MPI
  return true;
#else
  return false;
#endif
}

bool launched_by_mpi() {
  return env("OMPI_COMM_WORLD_SIZE") || env("PMI_SIZE") || env("PMIX_RANK") ||
         (env("SLURM_NTASKS") && env("SLURM_PROCID") && env_int("SLURM_NTASKS", 1) > 1);
}

std::unique_ptr<Group> world_group(int* argc, char*** argv) {
#ifdef POLYELASTIC_HAVE_MPI
  if (launched_by_mpi()) return std::make_unique<MpiGroup>(argc, argv);
#else
  (void)argc;
  (void)argv;
  const int ranks = std::max(env_int("OMPI_COMM_WORLD_SIZE", 1), env_int("PMI_SIZE", 1));
  if (ranks > 1)
    throw ConfigError("started by an MPI launcher with " + std::to_string(ranks) +
                      " ranks, but polyelastic was built without MPI: every rank would do every run. "
                      "Install libopenmpi-dev and rebuild, or run one process.");
#endif
  return std::make_unique<SerialGroup>();
}

FarmSummary farm(Group& group, int n_runs, const std::function<void(int)>& run,
                 const std::function<void()>& finish) {
  FarmSummary s;
  s.rank = group.rank();
  s.size = group.size();
  s.runs = runs_of_rank(n_runs, s.rank, s.size);
  for (int k : s.runs) {
    try {
      run(k);
    } catch (const std::exception& e) {
      s.failed.push_back(k);
      s.messages.push_back(e.what());
    }
  }
  s.any_failed = group.barrier_any(!s.failed.empty());
  if (s.rank == 0 && !s.any_failed && finish) {
    finish();
    s.finished = true;
  }
  return s;
}

}  // namespace polyelastic::farm
