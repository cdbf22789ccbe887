// granula::parallel — counters of this process's MPI traffic, by the kind of cost each has on
// a network: the collective reductions and barriers (allreduce, broadcast, allgather, scan,
// the sparse exchanges' nonblocking barrier: about 2 log2(P) latencies each, whatever their
// few bytes) and the point-to-point messages (the ghost refresh's, the sparse exchanges' of
// migration and ghost building: a latency each and their bytes over the bandwidth); and the
// sparse exchanges themselves (MpiDomain::exchange_bytes: a barrier and their messages).
// Every call granula makes is counted where it is made; the collectives inside HDF5's
// parallel I/O (frames, checkpoints) are not. The run summary's "comm per step" line and
// bench/scaling_model.py read them: counts, not times.
#pragma once
#include <cstddef>

namespace granula::parallel {

struct CommCounts {
  long long reductions = 0;        ///< allreduce, bcast, allgather(v), exscan calls
  long long reduction_bytes = 0;   ///< the bytes this rank contributed to them
  long long exchanges = 0;         ///< sparse exchanges (their barrier and messages counted above and below)
  long long exchange_bytes = 0;    ///< the bytes this rank sent in them to other ranks
  long long messages = 0;          ///< point-to-point sends
  long long message_bytes = 0;     ///< their bytes

  CommCounts operator-(const CommCounts& o) const {
    return {reductions - o.reductions, reduction_bytes - o.reduction_bytes,
            exchanges - o.exchanges,   exchange_bytes - o.exchange_bytes,
            messages - o.messages,     message_bytes - o.message_bytes};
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
inline void count_exchange(std::size_t bytes) {
  ++comm_counts().exchanges;
  comm_counts().exchange_bytes += static_cast<long long>(bytes);
}
inline void count_message(std::size_t bytes) {
  ++comm_counts().messages;
  comm_counts().message_bytes += static_cast<long long>(bytes);
}

}  // namespace granula::parallel
