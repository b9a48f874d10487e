#pragma once
// Temporary file and folder names of one test process, removed when it exits.
//
// ctest runs each test in its own process, two at a time, so the names carry the
// process id and concurrent tests never share a file. The id also makes every run's
// names new, so without the removal each CI run would leave its files in /tmp.
#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include <gtest/gtest.h>

namespace polyelastic::test {

class TempPaths {
 public:
  static TempPaths& instance() {
    static TempPaths t;
    return t;
  }
  void add(const std::string& path) { paths_.push_back(path); }
  TempPaths(const TempPaths&) = delete;
  TempPaths& operator=(const TempPaths&) = delete;
  ~TempPaths() {
    // A forked child that returns through exit() must not remove its parent's files.
    if (::getpid() != owner_) return;
    for (const auto& p : paths_) {
      std::error_code ec;  // best effort: a file a test removed itself is not an error
      std::filesystem::remove_all(p, ec);
    }
  }

 private:
  TempPaths() = default;
  pid_t owner_ = ::getpid();
  std::vector<std::string> paths_;
};

// TempDir()/<prefix><pid>_<name>, removed (file or folder) when the process exits.
inline std::string temp_path(const std::string& prefix, const std::string& name) {
  std::string dir = ::testing::TempDir();
  if (!dir.empty() && dir.back() != '/') dir += '/';
  const std::string path = dir + prefix + std::to_string(::getpid()) + "_" + name;
  TempPaths::instance().add(path);
  return path;
}

}  // namespace polyelastic::test
