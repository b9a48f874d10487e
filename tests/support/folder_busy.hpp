#pragma once
// Checks that a run refuses an output folder another process holds
// (common/folder_lock.hpp): `run(dir)` must throw FolderBusyError naming the
// holder while the test holds the folder's lock.
#include <unistd.h>

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "polyelastic/common/error.hpp"
#include "polyelastic/common/folder_lock.hpp"
#include "support/temp_path.hpp"

namespace polyelastic::test {

template <class Run>
void expect_folder_busy(const std::string& name, Run run) {
  const std::string dir = polyelastic::test::temp_path(name + "_locked_", "dir");
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  {
    FolderLock other(folder_lock_path(dir), "other run");
    try {
      run(dir);
      ADD_FAILURE() << name << " ran on a locked folder";
    } catch (const FolderBusyError& e) {
      EXPECT_NE(std::string(e.what()).find("another polyelastic process is working on this folder (other run, pid"),
                std::string::npos)
          << e.what();
    }
  }
  std::filesystem::remove_all(dir);
}

}  // namespace polyelastic::test
