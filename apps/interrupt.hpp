#pragma once
// SIGINT / SIGTERM for the long commands (calibrate, simulate isotropic): the
// first signal asks the command to stop at its next checkpoint and write that
// state; a signal that comes more than kKillAfterSeconds later kills at once.
// Signals closer together count as one. A Ctrl-C reaches every process of the
// terminal's group, so under `timeout`, `mpirun` or `srun` polyelastic gets it
// from the terminal and again from the wrapper, which forwards it; before, the
// second copy killed the run without writing anything (found on a dodecahedra
// compaction under `timeout`, about 70 minutes lost).
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <csignal>

namespace polyelastic::app {

inline constexpr long long kKillAfterSeconds = 2;

struct InterruptState {
  std::atomic<bool> stop{false};
  std::atomic<long long> first_ns{0};  ///< CLOCK_MONOTONIC of the first signal, 0 = none yet
  const char* message = nullptr;       ///< written to stderr on the first signal (static storage)
  std::size_t message_size = 0;
};
static_assert(std::atomic<long long>::is_always_lock_free, "the signal handler needs a lock-free clock");

inline InterruptState& interrupt_state() {
  static InterruptState s;
  return s;
}

inline long long monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);  // async-signal-safe (POSIX)
  return static_cast<long long>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

extern "C" inline void polyelastic_on_interrupt(int sig) {
  InterruptState& s = interrupt_state();
  const long long now = monotonic_ns();
  long long first = 0;
  if (s.first_ns.compare_exchange_strong(first, now)) {
    s.stop.store(true);
    if (s.message) {
      const ssize_t w = ::write(2, s.message, s.message_size);
      (void)w;
    }
    return;
  }
  if (now - first > kKillAfterSeconds * 1000000000LL) {
    std::signal(sig, SIG_DFL);
    std::raise(sig);
  }
}

/// Installs the handler for SIGINT and SIGTERM and clears the state;
/// `message` (a string literal) is written once, at the first signal.
template <std::size_t N>
inline void install_interrupt_handler(const char (&message)[N]) {
  InterruptState& s = interrupt_state();
  s.stop.store(false);
  s.first_ns.store(0);
  s.message = message;
  s.message_size = N - 1;
  std::signal(SIGINT, polyelastic_on_interrupt);
  std::signal(SIGTERM, polyelastic_on_interrupt);
}

inline void remove_interrupt_handler() {
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
}

}  // namespace polyelastic::app
