#pragma once
// Runs the built `polyelastic` executable (POLYELASTIC_EXE, set by the test's
// CMake target) with a command line and captures its exit status, stdout and
// stderr. ctest runs tests in parallel processes, so the capture files carry
// the process id and a counter.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace polyelastic::test {

struct ExeResult {
  int status = -1;  // exit code, -1 if the process did not exit normally
  std::string out;  // stdout
  std::string err;  // stderr
};

inline std::string slurp_file(const std::string& path) {
  std::ifstream f(path);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// `args` follows the executable name on a shell command line (quote paths
// with spaces yourself).
inline ExeResult run_exe(const std::string& args) {
  static int counter = 0;
  const std::string base = ::testing::TempDir() + "polyelastic_exe_" + std::to_string(::getpid()) + "_" +
                           std::to_string(counter++);
  const std::string o = base + ".out", e = base + ".err";
  const std::string cmd = "'" + std::string(POLYELASTIC_EXE) + "' " + args + " > '" + o + "' 2> '" + e + "'";
  const int w = std::system(cmd.c_str());
  ExeResult r;
  r.status = (w != -1 && WIFEXITED(w)) ? WEXITSTATUS(w) : -1;
  r.out = slurp_file(o);
  r.err = slurp_file(e);
  std::remove(o.c_str());
  std::remove(e.c_str());
  return r;
}

}  // namespace polyelastic::test
