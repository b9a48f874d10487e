#include "polyelastic/common/folder_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>

#include "polyelastic/common/error.hpp"

namespace polyelastic {

namespace {
std::string holder_text(int fd) {
  std::string s;
  char buf[512];
  if (::lseek(fd, 0, SEEK_SET) < 0) return s;
  const ssize_t n = ::read(fd, buf, sizeof buf - 1);
  if (n > 0) s.assign(buf, static_cast<std::size_t>(n));
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}
}  // namespace

FolderLock::FolderLock(const std::string& path, const std::string& what) : path_(path) {
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw InputError(path, 0, std::string("cannot open the lock file: ") + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    const std::string holder = holder_text(fd_);
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK)
      throw FolderBusyError(path + ": another polyelastic process is working on this folder (" +
                        (holder.empty() ? std::string("it has not written its name yet") : holder) +
                        "); wait for it to end, or stop it (Ctrl-C, kill) and run the command again");
    throw InputError(path, 0, std::string("cannot lock: ") + std::strerror(err));
  }
  char host[256] = "?";
  ::gethostname(host, sizeof host - 1);
  char when[64] = "?";
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  if (::gmtime_r(&now, &tm)) std::strftime(when, sizeof when, "%Y-%m-%d %H:%M:%S UTC", &tm);
  const std::string text = what + ", pid " + std::to_string(::getpid()) + " on " + host + ", since " + when + "\n";
  // Best effort: the lock holds whether or not the note is written.
  if (::ftruncate(fd_, 0) == 0) {
    const ssize_t w = ::pwrite(fd_, text.data(), text.size(), 0);
    (void)w;
  }
}

FolderLock::~FolderLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the flock
}

}  // namespace polyelastic
