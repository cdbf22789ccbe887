// granula::io — the undo journal of granula.h5 (undo_journal.hpp): the journal file, its
// roll-back, the one-rank POSIX file driver that feeds it and the MPI-IO wrappers that feed
// it on several ranks.
//
// A journal file: a 32-byte header ("GRNLUND1", the committed end of the data file as a
// little-endian u64, 16 bytes reserved), then records (offset u64, length u64, the bytes the
// data file held there). A record is complete before the write it guards starts; a record cut
// short by a kill guards a write that never happened, and is ignored.
#include "undo_journal.hpp"

#include <fcntl.h>
#include <mpi.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <vector>

#include "granula/core/error.hpp"

namespace granula::io::detail {
namespace {

namespace fs = std::filesystem;

constexpr char kMagic[8] = {'G', 'R', 'N', 'L', 'U', 'N', 'D', '1'};
constexpr std::uint64_t kHeader = 32;
constexpr std::size_t kChunk = std::size_t(1) << 30;  // (one pread/pwrite at most)

bool pwrite_all(int fd, const void* buf, std::uint64_t n, std::uint64_t off) {
  const char* p = static_cast<const char*>(buf);
  while (n > 0) {
    const ssize_t w = ::pwrite(fd, p, std::min<std::uint64_t>(n, kChunk), static_cast<off_t>(off));
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += w;
    n -= static_cast<std::uint64_t>(w);
    off += static_cast<std::uint64_t>(w);
  }
  return true;
}

/// Reads n bytes at off; bytes past the end of the file read as zeros. false on an error.
bool pread_all(int fd, void* buf, std::uint64_t n, std::uint64_t off) {
  char* p = static_cast<char*>(buf);
  while (n > 0) {
    const ssize_t r = ::pread(fd, p, std::min<std::uint64_t>(n, kChunk), static_cast<off_t>(off));
    if (r < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    if (r == 0) {
      std::memset(p, 0, n);
      return true;
    }
    p += r;
    n -= static_cast<std::uint64_t>(r);
    off += static_cast<std::uint64_t>(r);
  }
  return true;
}

void put_u64(unsigned char* p, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}
std::uint64_t get_u64(const unsigned char* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

std::string sys_error(const std::string& what) { return what + ": " + std::strerror(errno); }

/// The journals of data: its directory's files named data's name + ".undo." + anything.
std::vector<fs::path> journals_of(const std::string& data) {
  const fs::path d = fs::path(data).parent_path().empty() ? fs::path(".") : fs::path(data).parent_path();
  const std::string prefix = fs::path(data).filename().string() + ".undo.";
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(d, ec), end; !ec && it != end; it.increment(ec))
    if (it->path().filename().string().rfind(prefix, 0) == 0) out.push_back(it->path());
  if (ec) throw RunError("HDF5 output '" + data + "': cannot list its directory: " + ec.message());
  // Rank 0's journal last: it holds the metadata's oldest bytes (rank 0 alone writes HDF5's
  // metadata, H5Writer::open_file), which win over another rank's copy of the same bytes.
  const auto rank_of = [&](const fs::path& p) { return std::atol(p.filename().string().c_str() + prefix.size()); };
  std::sort(out.begin(), out.end(), [&](const fs::path& a, const fs::path& b) { return rank_of(a) > rank_of(b); });
  return out;
}

}  // namespace

std::string journal_path(const std::string& data, int rank) { return data + ".undo." + std::to_string(rank); }

// ---- the journal -------------------------------------------------------------------------

UndoJournal::~UndoJournal() {
  unwatch_mpi();
  if (jfd_ >= 0) ::close(jfd_);
  if (dfd_ >= 0) ::close(dfd_);
}

void UndoJournal::open(const std::string& data, const std::string& journal, bool fresh) {
  jpath_ = journal;
  data_ = data;
  dfd_ = ::open(data.c_str(), O_RDONLY | O_CLOEXEC);
  const int err = errno;
  committed_ = 0;
  if (dfd_ >= 0) {
    struct stat st {};
    if (!fresh && ::fstat(dfd_, &st) == 0) committed_ = static_cast<std::uint64_t>(st.st_size);
  } else if (err != ENOENT) {
    errno = err;
    throw RunError(sys_error("HDF5 output '" + data + "': cannot open it for its undo journal"));
  }
  // The journal file itself is created at the first write it must guard (most ranks of a large
  // run never write below the flushed end: they write no metadata).
  active_ = true;
  jfd_ = -1;
  jend_ = kHeader;
  commits_ = 0;
  saved_since_commit_ = 0;
  if (const char* k = std::getenv("GRANULA_TEST_KILL_IN_FLUSH")) {
    char* rest = nullptr;
    kill_at_commit_ = std::strtol(k, &rest, 10);
    kill_at_save_ = (rest && *rest == ':') ? std::strtol(rest + 1, nullptr, 10) : 2;
  }
}

bool UndoJournal::create_file() noexcept {
  jfd_ = ::open(jpath_.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (jfd_ < 0) return false;
  unsigned char h[kHeader] = {};
  std::memcpy(h, kMagic, sizeof kMagic);
  put_u64(h + 8, committed_);
  jend_ = kHeader;
  return pwrite_all(jfd_, h, kHeader, 0);
}

std::uint64_t UndoJournal::data_size() const {
  struct stat st {};
  if (dfd_ >= 0 && ::fstat(dfd_, &st) == 0) return static_cast<std::uint64_t>(st.st_size);
  if (::stat(data_.c_str(), &st) == 0) return static_cast<std::uint64_t>(st.st_size);
  return 0;
}

void UndoJournal::commit(std::uint64_t end) {
  if (!active_) return;
  if (dfd_ < 0) dfd_ = ::open(data_.c_str(), O_RDONLY | O_CLOEXEC);
  if (dfd_ < 0) throw RunError(sys_error("HDF5 output '" + data_ + "': cannot open it for its undo journal"));
  // First the records go (the file on disk is the flushed one: nothing to undo), then the new
  // end is written in one 8-byte write.
  if (jfd_ >= 0) {
    unsigned char e[8];
    put_u64(e, end);
    if (::ftruncate(jfd_, static_cast<off_t>(kHeader)) != 0 || !pwrite_all(jfd_, e, 8, 8))
      throw RunError(sys_error("HDF5 output '" + data_ + "': cannot empty its undo journal '" + jpath_ + "'"));
  }
  if (kill_at_save_ == 0 && commits_ == kill_at_commit_)  // (GRANULA_TEST_KILL_IN_FLUSH=C:0: a count)
    std::fprintf(stderr, "GRANULA_TEST_KILL_IN_FLUSH: %ld journaled writes\n", saved_since_commit_);
  committed_ = end;
  jend_ = kHeader;
  ++commits_;
  saved_since_commit_ = 0;
}

void UndoJournal::finish() {
  if (!active_) return;
  active_ = false;
  if (jfd_ >= 0) ::close(jfd_);
  jfd_ = -1;
  if (dfd_ >= 0) ::close(dfd_);
  dfd_ = -1;
  std::error_code ec;
  fs::remove(jpath_, ec);  // (a journal left behind holds no records: undo_journals ignores it)
}

bool UndoJournal::save(std::uint64_t off, std::uint64_t len) noexcept {
  if (!active_ || off >= committed_ || len == 0) return true;
  len = std::min(len, committed_ - off);
  if (dfd_ < 0) {
    errno = EBADF;
    return false;
  }
  if (jfd_ < 0 && !create_file()) return false;
  try {
    std::vector<unsigned char> rec(16 + len);
    put_u64(rec.data(), off);
    put_u64(rec.data() + 8, len);
    if (!pread_all(dfd_, rec.data() + 16, len, off) || !pwrite_all(jfd_, rec.data(), rec.size(), jend_)) return false;
    jend_ += rec.size();
  } catch (...) {  // (std::bad_alloc)
    errno = ENOMEM;
    return false;
  }
  if (++saved_since_commit_ == kill_at_save_ && commits_ == kill_at_commit_) ::raise(SIGKILL);
  return true;
}

bool UndoJournal::before_write(std::uint64_t off, std::uint64_t len) noexcept { return save(off, len); }

bool UndoJournal::before_truncate(std::uint64_t size) noexcept {
  const std::uint64_t now = data_size();
  return size >= now || save(size, now - size);
}

// ---- the roll-back -----------------------------------------------------------------------

std::string undo_journals(const std::string& data) {
  struct Record {
    std::uint64_t off;
    std::vector<unsigned char> bytes;
  };
  std::vector<fs::path> paths = journals_of(data);
  std::vector<std::vector<Record>> all;
  std::uint64_t end = 0;
  std::size_t records = 0, bytes = 0, used = 0;
  for (const fs::path& p : paths) {
    const int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw RunError(sys_error("undo journal '" + p.string() + "': cannot open"));
    struct stat st {};
    ::fstat(fd, &st);
    const std::uint64_t size = static_cast<std::uint64_t>(st.st_size);
    std::vector<Record> recs;
    unsigned char h[kHeader];
    if (size >= kHeader) {  // (shorter: killed while it was created; it guards nothing)
      if (!pread_all(fd, h, kHeader, 0) || std::memcmp(h, kMagic, sizeof kMagic) != 0) {
        ::close(fd);
        throw RunError("undo journal '" + p.string() + "' is not one (its first bytes are not GRNLUND1); " +
                       "remove it if it is not granula's");
      }
      std::uint64_t at = kHeader;
      unsigned char rh[16];
      while (at + 16 <= size && pread_all(fd, rh, 16, at)) {
        const std::uint64_t off = get_u64(rh), len = get_u64(rh + 8);
        if (len > size - at - 16) break;  // (cut short: its write never started)
        Record r{off, std::vector<unsigned char>(len)};
        if (!pread_all(fd, r.bytes.data(), len, at + 16)) {
          ::close(fd);
          throw RunError(sys_error("undo journal '" + p.string() + "': cannot read"));
        }
        at += 16 + len;
        bytes += len;
        recs.push_back(std::move(r));
      }
      if (!recs.empty()) end = std::max(end, get_u64(h + 8));
    }
    ::close(fd);
    records += recs.size();
    if (!recs.empty()) ++used;
    all.push_back(std::move(recs));
  }
  if (records > 0) {
    const int fd = ::open(data.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) throw RunError(sys_error("HDF5 output '" + data + "': cannot open it to roll it back"));
    bool ok = true;
    for (auto& recs : all)
      for (auto r = recs.rbegin(); ok && r != recs.rend(); ++r)
        ok = pwrite_all(fd, r->bytes.data(), r->bytes.size(), r->off);
    ok = ok && ::ftruncate(fd, static_cast<off_t>(end)) == 0 && ::fsync(fd) == 0;
    const int err = errno;
    ::close(fd);
    errno = err;
    if (!ok) throw RunError(sys_error("HDF5 output '" + data + "': rolling it back failed (the journals are kept)"));
  }
  for (const fs::path& p : paths) {
    std::error_code ec;
    if (!fs::remove(p, ec) && ec) throw RunError("undo journal '" + p.string() + "': cannot remove: " + ec.message());
  }
  if (records == 0) return {};
  return data +
         " rolled back to its last completed flush (the run was killed during a flush): " + std::to_string(bytes) +
         " bytes in " + std::to_string(records) + " places from " + std::to_string(used) +
         (used == 1 ? " undo journal" : " undo journals") + ", cut to " + std::to_string(end) + " bytes";
}

void remove_journals(const std::string& data) {
  for (const fs::path& p : journals_of(data)) {
    std::error_code ec;
    if (!fs::remove(p, ec) && ec) throw RunError("undo journal '" + p.string() + "': cannot remove: " + ec.message());
  }
}

// ---- one rank: a POSIX file driver -------------------------------------------------------
//
// What HDF5's sec2 driver does (pread, pwrite, ftruncate to the end of allocation, flock),
// with the journal called before every write and cut.

namespace {

struct DriverInfo {
  UndoJournal* journal;
};

struct DriverFile {
  H5FD_t pub;  // (first: HDF5 sees this)
  int fd = -1;
  haddr_t eoa = 0;
  haddr_t eof = 0;
  dev_t dev = 0;
  ino_t ino = 0;
  UndoJournal* journal = nullptr;
};

constexpr haddr_t kMaxAddr = (haddr_t(1) << 62) - 1;

herr_t fail(H5E_major_t maj, H5E_minor_t min, const std::string& msg) {
  H5Epush2(H5E_DEFAULT, __FILE__, "granula undo driver", __LINE__, H5E_ERR_CLS, maj, min, "%s", msg.c_str());
  return -1;
}

void* fapl_get(H5FD_t* file) { return new DriverInfo{reinterpret_cast<DriverFile*>(file)->journal}; }
void* fapl_copy(const void* info) { return new DriverInfo(*static_cast<const DriverInfo*>(info)); }
herr_t fapl_free(void* info) {
  delete static_cast<DriverInfo*>(info);
  return 0;
}

H5FD_t* drv_open(const char* name, unsigned flags, hid_t fapl, haddr_t maxaddr) {
  if (!name || !*name || maxaddr == 0 || maxaddr == HADDR_UNDEF || maxaddr > kMaxAddr) {
    fail(H5E_ARGS, H5E_BADVALUE, "bad file name or address space");
    return nullptr;
  }
  int o = (flags & H5F_ACC_RDWR) ? O_RDWR : O_RDONLY;
  if (flags & H5F_ACC_TRUNC) o |= O_TRUNC;
  if (flags & H5F_ACC_CREAT) o |= O_CREAT;
  if (flags & H5F_ACC_EXCL) o |= O_EXCL;
  const int fd = ::open(name, o | O_CLOEXEC, 0666);
  if (fd < 0) {
    fail(H5E_FILE, H5E_CANTOPENFILE, sys_error(std::string("unable to open file '") + name + "'"));
    return nullptr;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    fail(H5E_FILE, H5E_BADFILE, sys_error("fstat"));
    ::close(fd);
    return nullptr;
  }
  auto* f = new DriverFile();
  f->fd = fd;
  f->eof = static_cast<haddr_t>(st.st_size);
  f->dev = st.st_dev;
  f->ino = st.st_ino;
  if (const auto* info = static_cast<const DriverInfo*>(H5Pget_driver_info(fapl))) f->journal = info->journal;
  return &f->pub;
}

herr_t drv_close(H5FD_t* file) {
  auto* f = reinterpret_cast<DriverFile*>(file);
  const int rc = ::close(f->fd);
  delete f;
  return rc == 0 ? 0 : fail(H5E_IO, H5E_CANTCLOSEFILE, sys_error("close"));
}

int drv_cmp(const H5FD_t* a, const H5FD_t* b) {
  const auto* x = reinterpret_cast<const DriverFile*>(a);
  const auto* y = reinterpret_cast<const DriverFile*>(b);
  if (x->dev != y->dev) return x->dev < y->dev ? -1 : 1;
  if (x->ino != y->ino) return x->ino < y->ino ? -1 : 1;
  return 0;
}

herr_t drv_query(const H5FD_t*, unsigned long* flags) {
  if (flags)
    *flags = H5FD_FEAT_AGGREGATE_METADATA | H5FD_FEAT_ACCUMULATE_METADATA | H5FD_FEAT_DATA_SIEVE |
             H5FD_FEAT_AGGREGATE_SMALLDATA | H5FD_FEAT_POSIX_COMPAT_HANDLE | H5FD_FEAT_DEFAULT_VFD_COMPATIBLE;
  return 0;
}

haddr_t drv_get_eoa(const H5FD_t* file, H5FD_mem_t) { return reinterpret_cast<const DriverFile*>(file)->eoa; }
herr_t drv_set_eoa(H5FD_t* file, H5FD_mem_t, haddr_t addr) {
  reinterpret_cast<DriverFile*>(file)->eoa = addr;
  return 0;
}
haddr_t drv_get_eof(const H5FD_t* file, H5FD_mem_t) { return reinterpret_cast<const DriverFile*>(file)->eof; }
herr_t drv_get_handle(H5FD_t* file, hid_t, void** handle) {
  *handle = &reinterpret_cast<DriverFile*>(file)->fd;
  return 0;
}

herr_t drv_read(H5FD_t* file, H5FD_mem_t, hid_t, haddr_t addr, size_t size, void* buf) {
  auto* f = reinterpret_cast<DriverFile*>(file);
  if (addr == HADDR_UNDEF || addr + size > f->eoa) return fail(H5E_ARGS, H5E_OVERFLOW, "addr overflow");
  if (!pread_all(f->fd, buf, size, addr)) return fail(H5E_IO, H5E_READERROR, sys_error("pread"));
  return 0;
}

herr_t drv_write(H5FD_t* file, H5FD_mem_t, hid_t, haddr_t addr, size_t size, const void* buf) {
  auto* f = reinterpret_cast<DriverFile*>(file);
  if (addr == HADDR_UNDEF || addr + size > f->eoa) return fail(H5E_ARGS, H5E_OVERFLOW, "addr overflow");
  if (f->journal && !f->journal->before_write(addr, size))
    return fail(H5E_IO, H5E_WRITEERROR, sys_error("the undo journal could not be written"));
  if (!pwrite_all(f->fd, buf, size, addr)) return fail(H5E_IO, H5E_WRITEERROR, sys_error("pwrite"));
  f->eof = std::max<haddr_t>(f->eof, addr + size);
  return 0;
}

herr_t drv_truncate(H5FD_t* file, hid_t, hbool_t) {
  auto* f = reinterpret_cast<DriverFile*>(file);
  if (f->eoa == f->eof) return 0;
  if (f->journal && f->eoa < f->eof && !f->journal->before_truncate(f->eoa))
    return fail(H5E_IO, H5E_WRITEERROR, sys_error("the undo journal could not be written"));
  if (::ftruncate(f->fd, static_cast<off_t>(f->eoa)) != 0) return fail(H5E_IO, H5E_SEEKERROR, sys_error("ftruncate"));
  f->eof = f->eoa;
  return 0;
}

herr_t drv_lock(H5FD_t* file, hbool_t rw) {
  if (::flock(reinterpret_cast<DriverFile*>(file)->fd, (rw ? LOCK_EX : LOCK_SH) | LOCK_NB) != 0 && errno != ENOSYS)
    return fail(H5E_VFL, H5E_CANTLOCKFILE, sys_error("unable to lock the file"));
  return 0;
}
herr_t drv_unlock(H5FD_t* file) {
  if (::flock(reinterpret_cast<DriverFile*>(file)->fd, LOCK_UN) != 0 && errno != ENOSYS)
    return fail(H5E_VFL, H5E_CANTUNLOCKFILE, sys_error("unable to unlock the file"));
  return 0;
}

hid_t driver_id() {
  static const H5FD_class_t cls = {
      "granula_undo", kMaxAddr,  H5F_CLOSE_WEAK, nullptr, nullptr,      nullptr,     nullptr,     sizeof(DriverInfo),
      fapl_get,       fapl_copy, fapl_free,      0,       nullptr,      nullptr,     drv_open,    drv_close,
      drv_cmp,        drv_query, nullptr,        nullptr, nullptr,      drv_get_eoa, drv_set_eoa, drv_get_eof,
      drv_get_handle, drv_read,  drv_write,      nullptr, drv_truncate, drv_lock,    drv_unlock,  H5FD_FLMAP_DICHOTOMY};
  static const hid_t id = H5FDregister(&cls);
  return id;
}

}  // namespace

herr_t UndoJournal::set_driver(hid_t fapl) {
  const hid_t id = driver_id();
  if (id < 0) return -1;
  const DriverInfo info{this};
  return H5Pset_driver(fapl, id, &info);
}

// ---- several ranks: MPI-IO, through MPI's profiling interface ----------------------------

namespace {

struct Watch {
  std::string path;
  UndoJournal* journal = nullptr;
  MPI_File fh = MPI_FILE_NULL;
  bool open = false;
};
std::vector<Watch>& watches() {
  static std::vector<Watch> w;
  return w;
}

UndoJournal* journal_of(MPI_File fh) {
  for (const Watch& w : watches())
    if (w.open && w.fh == fh) return w.journal;
  return nullptr;
}

void free_derived(MPI_Datatype t) {
  int ni = 0, na = 0, nd = 0, comb = 0;
  if (PMPI_Type_get_envelope(t, &ni, &na, &nd, &comb) == MPI_SUCCESS && comb != MPI_COMBINER_NAMED) PMPI_Type_free(&t);
}

/// The bytes of the file that a write of count dt at offset (through fh's view) can touch:
/// exact through a contiguous view, else the span of the file type's tiles that it reaches.
bool span(MPI_File fh, MPI_Offset offset, int count, MPI_Datatype dt, std::uint64_t& lo, std::uint64_t& len) {
  int dsize = 0;
  PMPI_Type_size(dt, &dsize);
  const std::uint64_t bytes = static_cast<std::uint64_t>(count) * static_cast<std::uint64_t>(std::max(dsize, 0));
  len = 0;
  if (bytes == 0) return true;
  MPI_Offset disp = 0;
  MPI_Datatype etype = MPI_DATATYPE_NULL, ftype = MPI_DATATYPE_NULL;
  char rep[MPI_MAX_DATAREP_STRING];
  if (PMPI_File_get_view(fh, &disp, &etype, &ftype, rep) != MPI_SUCCESS) return false;
  int esize = 1;
  PMPI_Type_size(etype, &esize);
  bool ok = true;
  const std::uint64_t start = static_cast<std::uint64_t>(offset) * static_cast<std::uint64_t>(esize);
  if (ftype == etype) {
    lo = static_cast<std::uint64_t>(disp) + start;
    len = bytes;
  } else {
    MPI_Count tlb = 0, textent = 0, lb = 0, extent = 0, fsize = 0;
    ok = PMPI_Type_get_true_extent_x(ftype, &tlb, &textent) == MPI_SUCCESS &&
         PMPI_Type_get_extent_x(ftype, &lb, &extent) == MPI_SUCCESS && PMPI_Type_size_x(ftype, &fsize) == MPI_SUCCESS &&
         fsize > 0;
    if (ok) {
      const std::uint64_t first = start / static_cast<std::uint64_t>(fsize);
      const std::uint64_t last = (start + bytes - 1) / static_cast<std::uint64_t>(fsize);
      const std::int64_t a = disp + static_cast<std::int64_t>(first) * extent + tlb;
      const std::int64_t b = disp + static_cast<std::int64_t>(last) * extent + tlb + textent;
      lo = static_cast<std::uint64_t>(std::max<std::int64_t>(a, 0));
      len = b > a ? static_cast<std::uint64_t>(b) - lo : 0;
    }
  }
  free_derived(etype);
  free_derived(ftype);
  return ok;
}

int guard_write(MPI_File fh, MPI_Offset offset, int count, MPI_Datatype dt) {
  UndoJournal* j = journal_of(fh);
  if (!j) return MPI_SUCCESS;
  std::uint64_t lo = 0, len = 0;
  if (!span(fh, offset, count, dt, lo, len) || !j->before_write(lo, len)) return MPI_ERR_IO;
  return MPI_SUCCESS;
}

}  // namespace

void UndoJournal::watch_mpi_open(const std::string& data) {
  for (Watch& w : watches())
    if (w.journal == this) {
      w.path = data;
      w.open = false;
      return;
    }
  watches().push_back(Watch{data, this, MPI_FILE_NULL, false});
}

void UndoJournal::unwatch_mpi() {
  auto& w = watches();
  w.erase(std::remove_if(w.begin(), w.end(), [&](const Watch& x) { return x.journal == this; }), w.end());
}

}  // namespace granula::io::detail

// The wrappers: every MPI-IO call of the process comes here first; only the handle of a
// watched file is journaled, every other call goes straight on to the MPI library (PMPI_*).
extern "C" {

int MPI_File_open(MPI_Comm comm, const char* filename, int amode, MPI_Info info, MPI_File* fh) {
  const int rc = PMPI_File_open(comm, filename, amode, info, fh);
  if (rc == MPI_SUCCESS && filename)
    for (auto& w : granula::io::detail::watches())
      if (!w.open && w.path == filename) {
        w.fh = *fh;
        w.open = true;
        break;
      }
  return rc;
}

int MPI_File_close(MPI_File* fh) {
  if (fh)
    for (auto& w : granula::io::detail::watches())
      if (w.open && w.fh == *fh) w.open = false;
  return PMPI_File_close(fh);
}

int MPI_File_write_at(MPI_File fh, MPI_Offset offset, const void* buf, int count, MPI_Datatype dt, MPI_Status* st) {
  if (const int rc = granula::io::detail::guard_write(fh, offset, count, dt); rc != MPI_SUCCESS) return rc;
  return PMPI_File_write_at(fh, offset, buf, count, dt, st);
}

int MPI_File_write_at_all(MPI_File fh, MPI_Offset offset, const void* buf, int count, MPI_Datatype dt, MPI_Status* st) {
  // (collective: a rank whose journal failed still joins the write, and reports the error after)
  const int rc = granula::io::detail::guard_write(fh, offset, count, dt);
  const int wrc = PMPI_File_write_at_all(fh, offset, buf, count, dt, st);
  return rc != MPI_SUCCESS ? rc : wrc;
}

int MPI_File_set_size(MPI_File fh, MPI_Offset size) {
  if (auto* j = granula::io::detail::journal_of(fh);
      j && j->keeps_truncations() && !j->before_truncate(static_cast<std::uint64_t>(size)))
    return MPI_ERR_IO;
  return PMPI_File_set_size(fh, size);
}

}  // extern "C"
