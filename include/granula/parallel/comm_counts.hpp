// granula::parallel — counters of this process's MPI traffic, by the kind of cost each has on
// a network: the collective reductions (allreduce, broadcast, allgather, scan: about
// 2 log2(P) latencies each, whatever their few bytes), the all-to-alls (every rank with every
// other: P latencies) and the point-to-point messages of the ghost refresh (a latency each and
// their bytes over the bandwidth). Every call granula makes is counted where it is made; the
// collectives inside HDF5's parallel I/O (frames, checkpoints) are not. The run summary's
// "comm:" line and bench/scaling_model.py read them: counts, not times.
#pragma once
#include <cstddef>

namespace granula::parallel {

struct CommCounts {
  long long reductions = 0;        ///< allreduce, bcast, allgather(v), exscan calls
  long long reduction_bytes = 0;   ///< the bytes this rank contributed to them
  long long all_to_alls = 0;       ///< alltoall(v) calls
  long long all_to_all_bytes = 0;  ///< the bytes this rank sent in them to other ranks
  long long messages = 0;          ///< point-to-point sends
  long long message_bytes = 0;     ///< their bytes

  CommCounts operator-(const CommCounts& o) const {
    return {reductions - o.reductions,   reduction_bytes - o.reduction_bytes,
            all_to_alls - o.all_to_alls, all_to_all_bytes - o.all_to_all_bytes,
            messages - o.messages,       message_bytes - o.message_bytes};
  }
};

/// This process's counters (one per rank).
inline CommCounts& comm_counts() {
  static CommCounts c;
  return c;
}
inline void count_reduction(std::size_t bytes) {
  ++comm_counts().reductions;
  comm_counts().reduction_bytes += static_cast<long long>(bytes);
}
inline void count_all_to_all(std::size_t bytes) {
  ++comm_counts().all_to_alls;
  comm_counts().all_to_all_bytes += static_cast<long long>(bytes);
}
inline void count_message(std::size_t bytes) {
  ++comm_counts().messages;
  comm_counts().message_bytes += static_cast<long long>(bytes);
}

}  // namespace granula::parallel
