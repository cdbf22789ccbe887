// granula::sim — the output directory of a run (private to the sim module): it belongs to one
// run at a time (DirLock: flock(2) on DIR/.granula.lock, held by rank 0 for the run), and
// --overwrite removes an earlier run's outputs only once the lock is held. src/sim/runner.cpp
// is its one user.
#pragma once
#include <fcntl.h>
#include <mpi.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>

#include "granula/sim/runner.hpp"

namespace granula::sim::detail {

namespace fs = std::filesystem;

constexpr const char* kLockName = ".granula.lock";

/// DIR/.granula.lock: an output directory belongs to one run at a time. Rank 0 holds an
/// exclusive flock(2) on it from before anything in DIR is touched to the end of the run
/// (the kernel drops it when the process ends, however it ends: a killed run leaves no lock
/// that blocks), with its process id written into the file for the message of a run refused.
class DirLock {
 public:
  DirLock() = default;
  DirLock(const DirLock&) = delete;
  DirLock& operator=(const DirLock&) = delete;
  ~DirLock() {
    if (fd_ >= 0) ::close(fd_);
  }
  enum Outcome { kLocked, kInUse, kFailed };
  /// Locks dir/.granula.lock (created if missing). kInUse: another process holds it (holder:
  /// its process id as written in the file, or "another process"); kFailed: err says why.
  Outcome acquire(const fs::path& dir, std::string& holder, std::string& err) {
    const fs::path p = dir / kLockName;
    const int fd = ::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) {
      err = "cannot create the lock file '" + p.string() + "': " + std::strerror(errno);
      return kFailed;
    }
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int e = errno;
      if (e == EWOULDBLOCK) {
        holder = read_holder(fd);
        ::close(fd);
        return kInUse;
      }
      ::close(fd);
      err = "cannot lock '" + p.string() + "': " + std::strerror(e);
      return kFailed;
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
      err = "cannot write the lock file '" + p.string() + "': " + std::strerror(errno);
      ::close(fd);
      return kFailed;
    }
    fd_ = fd;
    return kLocked;
  }
  /// Whether another process holds dir's lock (the file is not created), and which.
  static bool held_elsewhere(const fs::path& dir, std::string& holder) {
    const int fd = ::open((dir / kLockName).c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return false;
    const bool held = ::flock(fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK;
    if (held) holder = read_holder(fd);
    ::close(fd);  // (releases the lock where this probe took it)
    return held;
  }

 private:
  static std::string read_holder(int fd) {
    char buf[32] = {};
    const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
    std::string s = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    const bool digits = !s.empty() && s.find_first_not_of("0123456789") == std::string::npos;
    return digits ? "process " + s : "another process";
  }
  int fd_ = -1;
};

/// The output directory of a new run, created and locked (rank 0 holds `lock`); with
/// --overwrite the earlier outputs are removed only once the lock is held. Every rank returns
/// the same directory, or throws the same error.
std::string pick_out_dir(const RunOptions& o, int rank, MPI_Comm comm, DirLock& lock);
/// A restart's directory (the checkpoint's), locked before its files are touched.
void lock_restart_dir(const std::string& dir, int rank, MPI_Comm comm, DirLock& lock);

}  // namespace granula::sim::detail
