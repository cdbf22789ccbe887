// The output directory of a run: its lock and --overwrite (out_dir.hpp).
#include "out_dir.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <ostream>
#include <string>

#include "granula/core/error.hpp"
#include "granula/io/h5_writer.hpp"
#include "granula/sim/runner.hpp"

namespace granula::sim::detail {
namespace {

/// --overwrite: the files an earlier run (and `granula render`) wrote into dir, removed, so
/// that none of them outlives the run that replaces it (a stale checkpoint, counter log or
/// movie would pass for the new run's). Other files are left.
void remove_earlier_outputs(const fs::path& dir, std::string& err) {
  std::error_code ec;
  for (const char* name :
       {"granula.h5", "granula.xdmf", "granula.xdmf.tmp", "counters.csv", "counters.png", "granula.mp4",
        "checkpoint.h5", "checkpoint.h5.tmp", "checkpoint.prev.h5", "series.csv", "series.csv.tmp", "walls.csv",
        "walls.csv.tmp", "contacts.xdmf", "contacts.xdmf.tmp", "meshes.xdmf", "meshes.xdmf.tmp"}) {
    const fs::path p = dir / name;
    if (fs::is_regular_file(p, ec) && !fs::remove(p, ec) && err.empty()) err = p.string() + ": " + ec.message();
  }
  std::vector<fs::path> journals;  // granula.h5's undo journals (granula.h5.undo.RANK)
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->path().filename().string().rfind("granula.h5.undo.", 0) == 0) journals.push_back(it->path());
  for (const auto& p : journals)
    if (!fs::remove(p, ec) && err.empty()) err = p.string() + ": " + ec.message();
  const fs::path frames = dir / "frames";
  if (!fs::is_directory(frames, ec)) return;
  std::vector<fs::path> old;
  for (fs::directory_iterator it(frames, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string n = it->path().filename().string();
    if (n.rfind("frame_", 0) == 0 && it->path().extension() == ".png") old.push_back(it->path());
  }
  if (ec && err.empty()) err = frames.string() + ": " + ec.message();
  for (const auto& p : old)
    if (!fs::remove(p, ec) && err.empty()) err = p.string() + ": " + ec.message();
}

std::string in_use(const std::string& dir, const std::string& holder) {
  return "output directory " + dir + " is in use by " + holder + " (it holds " + (fs::path(dir) / kLockName).string() +
         "); wait for that run to end";
}

/// Broadcasts rank 0's status and message; throws on every rank where status is not 0
/// (1: InputError, 2: RunError).
void agree(MPI_Comm comm, int status, std::string msg) {
  MPI_Bcast(&status, 1, MPI_INT, 0, comm);
  if (status == 0) return;
  unsigned long long n = msg.size();
  MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, comm);
  msg.resize(n);
  if (n) MPI_Bcast(msg.data(), static_cast<int>(n), MPI_CHAR, 0, comm);
  if (status == 1) throw InputError(msg);
  throw RunError(msg);
}

/// A directory holds files: any entry but the lock file.
bool busy(const std::string& d) {
  if (!fs::exists(d)) return false;
  for (const auto& e : fs::directory_iterator(d))
    if (e.path().filename() != kLockName) return true;
  return false;
}

}  // namespace

/// The output directory of a new run, created and locked (rank 0 holds `lock`); with
/// --overwrite the earlier outputs are removed only once the lock is held.
std::string pick_out_dir(const RunOptions& o, int rank, MPI_Comm comm, DirLock& lock) {
  std::string dir = o.out_dir;
  int status = 0;  // 0 ok, 1 refused (InputError), 2 failed (RunError)
  std::string msg;
  if (rank == 0) {
    try {  // (rank 0 alone: whatever goes wrong must reach the broadcast, or the others would wait)
      // Without --out and --overwrite a busy or locked granula-out is passed over for
      // granula-out-2, ...; otherwise the directory is the one asked for.
      const bool next_if_taken = !o.out_given && !o.overwrite;
      for (int k = 2;; ++k) {
        std::string holder;
        std::error_code fe;
        if (fs::exists(dir, fe) && !fs::is_directory(dir, fe)) {  // (a file of that name)
          if (next_if_taken) {
            dir = o.out_dir + "-" + std::to_string(k);
            continue;
          }
          status = 1;
          msg = "--out: '" + dir + "' is a file, not a directory; choose another --out";
          break;
        }
        const bool was_busy = busy(dir);
        if (was_busy && !o.overwrite) {
          if (next_if_taken) {
            dir = o.out_dir + "-" + std::to_string(k);
            continue;
          }
          status = 1;
          msg = DirLock::held_elsewhere(dir, holder)
                    ? "--out: " + in_use(dir, holder) + " or choose another --out"
                    : "--out: the output directory '" + o.out_dir +
                          "' already holds files; choose another --out or pass --overwrite";
          break;
        }
        std::error_code ec;
        fs::create_directories(dir, ec);
        if (ec) {
          status = 2;
          msg = "cannot create output directory '" + dir + "': " + ec.message();
          break;
        }
        if (!fs::is_directory(dir, ec)) {
          status = 2;
          msg = "output path '" + dir + "' is not a directory";
          break;
        }
        std::string err;
        const DirLock::Outcome got = lock.acquire(dir, holder, err);
        if (got == DirLock::kInUse && next_if_taken) {
          dir = o.out_dir + "-" + std::to_string(k);
          continue;
        }
        if (got == DirLock::kInUse) {
          status = 1;
          msg = "--out: " + in_use(dir, holder) + " or choose another --out";
        } else if (got == DirLock::kFailed) {
          status = 2;
          msg = "--out: " + err;
        } else if (was_busy) {
          remove_earlier_outputs(dir, err);
          if (!err.empty()) {
            status = 2;
            msg = "--out: cannot prepare the output directory: " + err;
          }
        }
        break;
      }
    } catch (const std::exception& e) {
      msg = "--out: cannot prepare the output directory: '" + dir + "': " + e.what();
      status = 2;
    }
  }
  agree(comm, status, msg);
  int len = static_cast<int>(dir.size());
  MPI_Bcast(&len, 1, MPI_INT, 0, comm);
  dir.resize(len);
  MPI_Bcast(dir.data(), len, MPI_CHAR, 0, comm);
  return dir;
}

/// A restart's directory (the checkpoint's), locked before its files are touched.
void lock_restart_dir(const std::string& dir, int rank, MPI_Comm comm, DirLock& lock) {
  int status = 0;
  std::string msg;
  if (rank == 0) {
    std::string holder, err;
    const DirLock::Outcome got = lock.acquire(dir, holder, err);
    if (got == DirLock::kInUse) {
      status = 1;
      msg = "--restart: " + in_use(dir, holder);
    } else if (got == DirLock::kFailed) {
      status = 2;
      msg = "--restart: " + err;
    }
  }
  agree(comm, status, msg);
}

}  // namespace granula::sim::detail

namespace granula::sim {

void recover_dir(const std::string& dir, std::ostream& out) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(dir)) throw InputError("recover: '" + dir + "' is not a directory");
  if (!fs::exists(fs::path(dir) / "granula.h5") && !fs::exists(fs::path(dir) / "granula.h5.undo.0"))
    throw InputError("recover: '" + dir + "' holds no granula.h5 (not the output directory of a run)");
  detail::DirLock lock;
  std::string holder, err;
  const detail::DirLock::Outcome got = lock.acquire(dir, holder, err);
  if (got == detail::DirLock::kInUse) throw InputError("recover: " + detail::in_use(dir, holder));
  if (got == detail::DirLock::kFailed) throw RunError("recover: " + err);
  const std::string done = io::recover_h5(dir);
  out << (done.empty() ? (fs::path(dir) / "granula.h5").string() +
                             ": nothing to roll back (no undo journal with saved bytes; the file is that of its "
                             "run's last flush or close)"
                       : done)
      << "\n";
}

}  // namespace granula::sim
