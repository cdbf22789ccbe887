// Internal to the io module: the undo journal that keeps granula.h5 recoverable across a kill
// during a flush (h5_writer.cpp).
//
// HDF5 rewrites its metadata in place when it flushes (the /frames group's B-tree, heaps,
// the superblock). A process killed in the middle of a flush leaves a file whose metadata is
// half old and half new, which HDF5 cannot open: before this journal, 2 of 30 runs of the
// kill test lost every frame of granula.h5, and their restart failed. Like SQLite's rollback
// journal, every write below the end of the file at its last completed flush first saves the
// bytes it overwrites to DIR/granula.h5.undo.RANK; a completed flush empties the journal.
// After a kill, undo_journals() writes the saved bytes back (newest first) and cuts the file
// to that end: granula.h5 is again the file of the last completed flush, byte for byte.
//
// The writes are caught below HDF5: on one rank by a POSIX file driver of ours (HDF5's sec2
// driver does the same reads and writes, without the journal), on several ranks by wrapping
// MPI_File_write_at, MPI_File_write_at_all and MPI_File_set_size (MPI's profiling
// interface, PMPI) for the one MPI file handle that HDF5 opened for granula.h5.
#pragma once
#include <hdf5.h>

#include <cstdint>
#include <string>

namespace granula::io::detail {

class UndoJournal {
 public:
  UndoJournal() = default;
  UndoJournal(const UndoJournal&) = delete;
  UndoJournal& operator=(const UndoJournal&) = delete;
  ~UndoJournal();

  /// Starts journaling the data file `data` into `journal` (created or emptied): the data
  /// file's size now is its committed end (0 when fresh: a file about to be created or
  /// truncated, which has nothing to keep). Throws RunError.
  void open(const std::string& data, const std::string& journal, bool fresh);
  bool is_open() const { return active_; }
  /// The end of the data file on disk now (this process's view).
  std::uint64_t data_size() const;
  /// A flush completed (on every rank): the journal is emptied and `end` (the largest
  /// data_size() of the ranks) is the new committed end. Throws RunError.
  void commit(std::uint64_t end);
  /// The data file was closed whole: the journal file is removed.
  void finish();

  /// Before [off, off + len) of the data file is written: its part below the committed end
  /// saved. false (errno set) if the journal could not be written: the write must not happen.
  bool before_write(std::uint64_t off, std::uint64_t len) noexcept;
  /// Before the data file is cut to `size`: the part cut below the committed end saved.
  bool before_truncate(std::uint64_t size) noexcept;
  /// Several ranks: every rank cuts the file to the same size together (MPI_File_set_size),
  /// so one journal keeps the cut bytes: rank 0's (the others' set false).
  void keep_truncations(bool on) { keep_truncations_ = on; }
  bool keeps_truncations() const { return keep_truncations_; }

  /// What HDF5 must open the data file with on one rank: our POSIX driver, journaling here.
  herr_t set_driver(hid_t fapl);
  /// Several ranks: HDF5's next MPI_File_open of `data` (the path as given to HDF5) is
  /// journaled here until its MPI_File_close.
  void watch_mpi_open(const std::string& data);
  void unwatch_mpi();

 private:
  bool save(std::uint64_t off, std::uint64_t len) noexcept;
  bool create_file() noexcept;  ///< the journal file, with its header (at its first record)
  bool active_ = false;         // journaling (open() .. finish())
  bool keep_truncations_ = true;
  int jfd_ = -1;  // the journal file (-1 until its first record)
  int dfd_ = -1;  // the data file, read for the bytes about to be overwritten
  std::string jpath_;
  std::string data_;
  std::uint64_t committed_ = 0;
  std::uint64_t jend_ = 0;  // the end of the journal's records
  long commits_ = 0;
  long saved_since_commit_ = 0;
  long kill_at_commit_ = -1;  // GRANULA_TEST_KILL_IN_FLUSH=C[:S] (tests): killed (SIGKILL) when
  long kill_at_save_ = 2;     // the S-th write after the C-th commit is journaled (mid-flush);
                              // S = 0: that flush's count of journaled writes printed instead
};

/// The journal of rank `rank` for data file `data`: data + ".undo." + rank.
std::string journal_path(const std::string& data, int rank);

/// Rolls `data` back to its last completed flush with every journal data + ".undo.*" that
/// holds saved bytes, then removes the journals. Returns what was done ("" when no journal
/// held any). Throws RunError when a journal is unreadable or the data file cannot be written.
std::string undo_journals(const std::string& data);

/// Removes every journal of `data` (a new file replaces it). Throws RunError.
void remove_journals(const std::string& data);

}  // namespace granula::io::detail
