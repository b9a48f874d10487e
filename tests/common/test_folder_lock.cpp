// FolderLock: one writer per output folder (common/folder_lock.hpp).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "polyelastic/common/error.hpp"
#include "polyelastic/common/folder_lock.hpp"
#include "support/temp_path.hpp"

using namespace polyelastic;

namespace {
std::string temp_dir(const std::string& name) {
  const std::string d = polyelastic::test::temp_path("folder_lock_" + name + "_", "dir");
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}
}  // namespace

TEST(FolderLock, SecondHolderIsRefusedWithTheFirstOnesNameAndGetsItAfterRelease) {
  const std::string path = folder_lock_path(temp_dir("same"));
  {
    FolderLock first(path, "calibrate");
    try {
      FolderLock second(path, "simulate triaxial");
      FAIL() << "a second lock on the same folder was granted";
    } catch (const FolderBusyError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(path + ": another polyelastic process is working on this folder (calibrate, pid " +
                       std::to_string(::getpid())),
                std::string::npos)
          << m;
      EXPECT_NE(m.find("run the command again"), std::string::npos) << m;
    }
  }
  EXPECT_NO_THROW(FolderLock again(path, "calibrate"));
  EXPECT_TRUE(std::filesystem::exists(path));  // the file stays; only the flock goes
}

// Across processes, and released by the kernel when the holder dies without
// running any destructor (as under SIGKILL): the lock is never stale.
TEST(FolderLock, HeldByAnotherProcessUntilItIsKilled) {
  const std::string path = folder_lock_path(temp_dir("fork"));
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(ready[0]);
    try {
      new FolderLock(path, "child");  // never destroyed
    } catch (...) {
      ::_exit(2);
    }
    const char c = 'x';
    if (::write(ready[1], &c, 1) != 1) ::_exit(3);
    ::pause();
    ::_exit(0);
  }
  ::close(ready[1]);
  char c = 0;
  ASSERT_EQ(::read(ready[0], &c, 1), 1);
  ::close(ready[0]);
  try {
    FolderLock mine(path, "parent");
    ADD_FAILURE() << "the lock of a live process was granted";
  } catch (const FolderBusyError& e) {
    EXPECT_NE(std::string(e.what()).find("(child, pid " + std::to_string(child) + " on "), std::string::npos)
        << e.what();
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFSIGNALED(status));
  EXPECT_NO_THROW(FolderLock mine(path, "parent"));
}

TEST(FolderLock, FolderThatDoesNotExistIsAnInputError) {
  EXPECT_THROW(FolderLock("/nonexistent-polyelastic-dir/polyelastic.lock", "x"), InputError);
}
