#pragma once
// One writer per output folder. A campaign, a compaction or a triaxial run
// resumes from what it finds on disk; two processes working on the same folder
// (the same command started twice, a batch job requeued while the first copy
// still runs) interleave their rows and checkpoints and leave files that no
// longer belong to one run (seen on a sphere campaign: rows appended twice,
// then "has 17 rows but the snapshot is the state of instance 16").
//
// FolderLock holds an advisory flock(2) on a file in the folder for its
// lifetime. The kernel drops it when the process ends by any means (SIGKILL
// included), so a lock is never stale; the file itself stays (removing it would
// race with a process that has just opened it). Advisory: only polyelastic
// processes honour it, and on a network file system it holds only where
// flock is supported there (NFS v4, Lustre with -o flock; otherwise it may
// lock per machine only).
#include <string>

namespace polyelastic {

/// The lock file of an output folder: DIR/polyelastic.lock.
inline std::string folder_lock_path(const std::string& dir) { return dir + "/polyelastic.lock"; }

class FolderLock {
 public:
  /// Takes the lock on `path` (created if missing) without waiting, and
  /// writes this process's id, host, start time and `what` into it. Throws
  /// FolderBusyError naming the holder (as it wrote itself into the file) when
  /// another process holds it, InputError when the file cannot be opened.
  FolderLock(const std::string& path, const std::string& what);
  ~FolderLock();
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace polyelastic
