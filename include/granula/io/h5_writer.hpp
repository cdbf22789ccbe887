// granula::io — collective parallel HDF5 output of frames, with an XDMF sidecar for ParaView.
// Every rank writes its own particles into the same datasets (offsets from MPI_Exscan,
// hyperslabs, collective transfers); ranks with no particles still take part. Every dataset
// of a frame (and /counters) carries its checksum, the attribute "sum64" (io::sum64 in
// h5_reader.hpp, which io::H5In verifies on every read): one pass over the rank's own rows and
// one reduction, where HDF5's Fletcher32 filter made a frame 4-8x slower to write
// (bench/notes/checksums.md). Depends on: core (and MPI, HDF5).
#pragma once
#include <mpi.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "granula/core/types.hpp"

namespace granula::io {

/// One per-particle field of a frame: n_local x components doubles, row-major (particle-major).
struct FieldRef {
  std::string name;    ///< dataset name, e.g. "position"
  int components = 1;  ///< 1 (scalar), 2 or 3
  const double* data = nullptr;
};

/// One per-particle integer field (n_local values).
struct IntFieldRef {
  std::string name;
  const std::int64_t* data = nullptr;
  int components = 1;  ///< > 1: rows of that many (a connectivity; the periodic image counters)
  /// filled: no data, every one of this rank's rows is `fill` (one component), written from a
  /// small buffer (e.g. the owning rank: no 8 bytes a grain made for the frame).
  bool filled = false;
  std::int64_t fill = 0;
};

/// Per-item datasets of another kind of item in a frame, with its own count, written as the
/// sub-group /frames/NNNNNN/<name> (e.g. "bodies": the rigid clumps).
struct FrameGroup {
  std::string name;
  std::size_t n_local = 0;
  std::vector<IntFieldRef> int_fields;
  std::vector<FieldRef> fields;
};

struct Frame {
  double time = 0;
  long long step = 0;
  /// Written only because the run ended off the output grid (--until, --steps): a restart
  /// from the checkpoint at this step drops it, so the continued series has the frames of an
  /// uninterrupted run (attribute "off_grid" = 1).
  bool off_grid = false;
  std::size_t n_local = 0;              ///< particles of this rank
  std::vector<IntFieldRef> int_fields;  ///< must include "id" first
  /// Storage for integer fields made only for this frame (e.g. the owning rank); a moved
  /// Frame keeps the buffers, so int_fields may point into them.
  std::vector<std::vector<std::int64_t>> int_storage;
  std::vector<std::vector<double>> real_storage;  ///< the same for double fields
  std::vector<FieldRef> fields;  ///< "radius", "position", "velocity", "angular_velocity", ...
  /// Small arrays identical on every rank (written by rank 0 data, collectively):
  /// wall offsets, hole counters, energies...
  std::vector<std::pair<std::string, std::vector<double>>> globals;
  std::vector<FrameGroup> groups;  ///< sub-groups (none in most runs)
};

namespace detail {
class UndoJournal;
}

/// `granula recover DIR`: rolls DIR/granula.h5 back to its last completed flush with its undo
/// journals (DIR/granula.h5.undo.RANK, left by a run killed during a flush), which it then
/// removes. Returns what was done ("" when there was nothing to undo). Throws RunError. The
/// caller holds the directory's lock: never while a run writes there.
std::string recover_h5(const std::string& dir);

class H5Writer {
 public:
  /// Creates DIR (if needed) and (truncates) DIR/granula.h5 collectively on comm; stores the
  /// root attributes "dimension" and "granula_version", and the resolved case text as the
  /// fixed-length string dataset "/case" (an attribute would be limited to 64 KiB).
  /// Any failure throws RunError on every rank.
  /// case_file: where the case was read (the root attribute "case_file", absolute; "" for none),
  /// so that a reader resolves the case's relative paths (mesh files) as the run did.
  H5Writer(MPI_Comm comm, const std::string& dir, int dimension, const std::string& case_text,
           const std::string& case_file = {});
  /// Continues a run (restart): reopens DIR/granula.h5 collectively, keeps the frames whose
  /// step is <= keep_through_step (but not an off-grid end frame at that step), deletes the
  /// later ones and /counters (written again at the
  /// end), and appends new frames after the kept ones. Throws RunError on every rank.
  /// Undo journals left by a run killed during a flush: granula.h5 is first rolled back with
  /// them (as recover_h5).
  H5Writer(MPI_Comm comm, const std::string& dir, int dimension, long long keep_through_step);
  ~H5Writer();
  H5Writer(const H5Writer&) = delete;
  H5Writer& operator=(const H5Writer&) = delete;

  /// Collective: writes group /frames/NNNNNN with attributes time, step, count and one
  /// dataset per field (global size = sum of n_local; rank r writes rows [offset, offset+n)).
  /// Its cost does not grow with the frames already written: the file is flushed and the
  /// frame added to DIR/granula.xdmf only at the next flush(), except the file's first frame,
  /// a frame that brings HDF5's metadata cache to 4 MiB (some 1 200 frames; the cache evicts
  /// nothing between flushes, so the file on disk stays that of the last flush) and, with
  /// flush_every_frame(true), every frame.
  void write_frame(const Frame& f);
  /// Collective: a string attribute of the dataset /case (e.g. "resolved_output"), the same
  /// value on every rank; replaced if it exists.
  void set_case_attribute(const std::string& name, const std::string& value);
  /// Collective: writes a dataset at an absolute path (e.g. "/counters/time"), same on all ranks.
  void write_global(const std::string& path, const std::vector<double>& data, int columns = 1);
  /// Collective: flushes granula.h5 (H5Fflush) and then adds the frames written since the
  /// last flush to granula.xdmf (rank 0, in place: the time is that of the new frames), so
  /// that the XDMF on disk lists exactly the frames that granula.h5 holds as flushed.
  void flush();
  /// Flush after every frame ([output] flush = "frame"); by default (false) the run flushes
  /// at its checkpoints (sim::run_case, before each is written) and at the end.
  void flush_every_frame(bool on) { flush_every_frame_ = on; }
  /// Collective: flush(), then closes granula.h5.
  void close();
  int frames() const { return frames_; }
  bool serial() const { return size_ == 1; }  ///< one rank: POSIX driver, no MPI-IO

 private:
  /// Creates (truncates) or reopens h5_path_ on every rank into file_; throws RunError on
  /// every rank (freeing comm_) if any rank failed.
  void open_file(bool create);
  /// The bytes in HDF5's metadata cache of file_ (this rank).
  std::size_t metadata_bytes() const;
  /// Collective, after a completed flush: the undo journals emptied (the file on disk is
  /// whole); throws RunError on every rank if any failed.
  void commit_journal();
  /// Collective: this rank's undo journal started on h5_path_ (fresh: a new, empty file).
  void open_journal(bool fresh);
  /// Collective, before the file is open: step() on rank 0, its error thrown on every rank
  /// (comm_ freed: the constructor fails).
  void on_rank0(const std::function<void()>& step);

 public:
  double frame_time(int i) const { return info_.at(static_cast<std::size_t>(i)).time; }
  /// A global array of frame i (e.g. "hole_counts"); empty if the frame has none.
  std::vector<double> frame_global(int i, const std::string& name) const;
  const std::string& path() const { return h5_path_; }

 private:
  /// Rank 0: DIR/granula.xdmf rewritten whole, with every frame of info_ (written to
  /// granula.xdmf.tmp, then renamed over it).
  void write_xdmf();
  /// Rank 0: adds the frames since the last call to granula.xdmf in place (one write of the
  /// new frames and the closing tags over the old closing tags); write_xdmf() for the first.
  void append_xdmf();
  /// The <Grid> element of frame i ("" for a frame ParaView cannot show: no particles).
  std::string xdmf_grid(int i) const;
  MPI_Comm comm_;
  int rank_ = 0, size_ = 1;
  int dim_ = 3;
  long long file_ = -1;  // hid_t
  int frames_ = 0;
  std::string dir_, h5_path_, xdmf_path_;
  struct FrameInfo {
    double time;
    unsigned long long count;
    std::vector<std::pair<std::string, int>> fields;  // double fields: name, components
    std::vector<std::pair<std::string, int>> int_fields;  // int64 fields: name, components
  };
  std::vector<FrameInfo> info_;
  bool flush_every_frame_ = false;
  bool xdmf_failed_ = false;     ///< a write of granula.xdmf failed (rank 0): not tried again
  int xdmf_listed_ = 0;          ///< frames of info_ already in granula.xdmf (rank 0)
  long long xdmf_tail_at_ = -1;  ///< where granula.xdmf's closing tags start; -1: no file yet
  std::unique_ptr<detail::UndoJournal> journal_;  ///< granula.h5's undo journal (this rank)
};

}  // namespace granula::io
