#include "granula/parallel/mpi_domain.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <thread>
#include <type_traits>
#include <unordered_map>

namespace granula::parallel {
namespace {

constexpr int kGhostTag = 7101;

template <class Vec>
using value_of = typename std::decay_t<Vec>::value_type;

/// Raw copies of one value (doubles stay bit-exact; Eigen types are plain arrays of doubles).
template <class T>
void put(char*& p, const T& v) {
  std::memcpy(p, static_cast<const void*>(&v), sizeof(T));
  p += sizeof(T);
}
template <class T>
void get(const char*& p, T& v) {
  std::memcpy(static_cast<void*>(&v), p, sizeof(T));
  p += sizeof(T);
}

/// Bytes of one particle record: every migrating field of s, in the store's field order (the
/// optional ones as s keeps them: the same on every rank).
template <int D>
std::size_t record_bytes(particles::Store<D>& s) {
  std::size_t n = 0;
  s.for_each_migrating_field([&](auto& vec) { n += sizeof(value_of<decltype(vec)>); });
  return n;
}

/// Whole records of idx_of[r] for every rank r, grouped by rank; bytes_to[r] their size.
/// With shifts (periodic images): record k of rank r has its position moved by shift_of[r][k].
template <int D>
std::vector<char> pack_records(particles::Store<D>& s, const std::vector<std::vector<std::uint32_t>>& idx_of,
                               std::vector<int>& bytes_to,
                               const std::vector<std::vector<std::uint8_t>>* shift_of = nullptr,
                               const PeriodicBox<D>* box = nullptr) {
  const std::size_t rec = record_bytes(s);
  std::size_t total = 0;
  for (const auto& l : idx_of) total += l.size();
  std::vector<char> buf(total * rec);
  bytes_to.assign(idx_of.size(), 0);
  char* p = buf.data();
  for (std::size_t r = 0; r < idx_of.size(); ++r) {
    for (std::size_t k = 0; k < idx_of[r].size(); ++k) {
      const std::uint32_t i = idx_of[r][k];
      const int code = shift_of ? (*shift_of)[r][k] : PeriodicBox<D>::kNoShift;
      s.for_each_migrating_field([&](auto& vec) {
        if constexpr (std::is_same_v<std::decay_t<decltype(vec)>, AlignedVector<Vec<D>>>) {
          if (code != PeriodicBox<D>::kNoShift && static_cast<const void*>(&vec) == static_cast<const void*>(&s.x)) {
            put(p, box->shifted(vec[i], code));
            return;
          }
        }
        put(p, vec[i]);
      });
    }
    bytes_to[r] = static_cast<int>(idx_of[r].size() * rec);
  }
  return buf;
}

/// Appends the records of buf at the end of the store (as they come: source-rank order).
template <int D>
void append_records(particles::Store<D>& s, const std::vector<char>& buf) {
  const std::size_t n = buf.size() / record_bytes(s), old = s.size();
  s.for_each_migrating_field([&](auto& vec) { vec.resize(old + n); });
  const char* p = buf.data();
  for (std::size_t k = old; k < old + n; ++k) s.for_each_migrating_field([&](auto& vec) { get(p, vec[k]); });
}

constexpr int kExchangeTag = 7102;  // and 7103 (SparseExchange alternates)

/// Bytes of the x, v, w of one ghost.
template <int D>
constexpr std::size_t kStateBytes = 2 * sizeof(Vec<D>) + sizeof(Ang<D>);

}  // namespace

SparseExchange::SparseExchange(MPI_Comm comm, int tag) : comm_(comm), tag_(tag) {
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &size_);
}

std::vector<char> SparseExchange::operator()(const std::vector<char>& send, const std::vector<int>& send_bytes,
                                             std::vector<int>& recv_bytes) {
  const int P = size_;
  const int tag = tag_ + static_cast<int>(round_++ & 1u);
  std::vector<std::size_t> soff(static_cast<std::size_t>(P) + 1, 0);
  for (int r = 0; r < P; ++r) soff[r + 1] = soff[r] + static_cast<std::size_t>(send_bytes[r]);
  std::vector<MPI_Request> sends;
  count_exchange(send.size() - static_cast<std::size_t>(send_bytes[rank_]));
  for (int r = 0; r < P; ++r)
    if (r != rank_ && send_bytes[r] > 0) {
      sends.emplace_back();
      MPI_Issend(send.data() + soff[r], send_bytes[r], MPI_BYTE, r, tag, comm_, &sends.back());
      count_message(static_cast<std::size_t>(send_bytes[r]));
    }
  std::vector<std::vector<char>> got(static_cast<std::size_t>(P));
  recv_bytes.assign(P, 0);
  got[rank_].assign(send.begin() + static_cast<std::ptrdiff_t>(soff[rank_]),
                    send.begin() + static_cast<std::ptrdiff_t>(soff[rank_ + 1]));
  recv_bytes[rank_] = send_bytes[rank_];
  MPI_Request barrier = MPI_REQUEST_NULL;
  bool in_barrier = false;
  for (;;) {
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, tag, comm_, &flag, &st);
    if (flag) {
      int n = 0;
      MPI_Get_count(&st, MPI_BYTE, &n);
      auto& g = got[static_cast<std::size_t>(st.MPI_SOURCE)];
      g.resize(static_cast<std::size_t>(n));
      MPI_Recv(g.data(), n, MPI_BYTE, st.MPI_SOURCE, tag, comm_, MPI_STATUS_IGNORE);
      recv_bytes[st.MPI_SOURCE] = n;
      continue;
    }
    int done = 0;
    if (!in_barrier) {
      MPI_Testall(static_cast<int>(sends.size()), sends.data(), &done, MPI_STATUSES_IGNORE);
      if (done) {
        MPI_Ibarrier(comm_, &barrier);  // (this rank's messages are all received)
        in_barrier = true;
        count_reduction(0);
      }
    } else {
      MPI_Test(&barrier, &done, MPI_STATUS_IGNORE);
      if (done) break;  // (everyone's are: nothing more comes)
    }
    std::this_thread::yield();  // (oversubscribed ranks: let the others run)
  }
  std::vector<char> recv;
  std::size_t total = 0;
  for (const auto& g : got) total += g.size();
  recv.reserve(total);
  for (const auto& g : got) recv.insert(recv.end(), g.begin(), g.end());
  return recv;
}

template <int D>
MpiDomain<D>::MpiDomain(MPI_Comm comm) {
  MPI_Comm_dup(comm, &comm_);
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &size_);
  exchange_ = SparseExchange(comm_, kExchangeTag);
  send_count_.assign(size_, 0);
  recv_count_.assign(size_, 0);
  created_ = MPI_Wtime();
}

template <int D>
MpiDomain<D>::~MpiDomain() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (finalized) return;
  MPI_Comm_free(&comm_);
}

template <int D>
void MpiDomain<D>::migrate(Store& s, particles::ContactRecords* records) {
  const double t0 = MPI_Wtime();
  s.truncate_to_owned();
  std::vector<std::vector<std::uint32_t>> idx_of(size_);
  std::vector<char> keep(s.n_owned, 1);
  std::unordered_map<Id, int> leaving;  // (with records) grain id -> its new rank
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    const int dest = owner_rank(s.x[i]);
    if (dest == rank_) continue;
    idx_of[dest].push_back(static_cast<std::uint32_t>(i));
    keep[i] = 0;
    if (records) leaving.emplace(s.id[i], dest);
    ++stats_.migrated;
    if (far_move(rank_, dest)) ++stats_.far_migrated;
  }
  std::vector<int> bytes_to, bytes_from;
  const std::vector<char> out = pack_records(s, idx_of, bytes_to);
  s.compact_owned(keep);
  append_records(s, exchange_(out, bytes_to, bytes_from));
  s.n_owned = s.size();
  if (records) migrate_contact_records(*records, leaving);
  stats_.migrate_seconds += MPI_Wtime() - t0;
}

template <int D>
void MpiDomain<D>::migrate_contact_records(particles::ContactRecords& rec, const std::unordered_map<Id, int>& leaving) {
  // Each record goes with its owner grain: (owner, partner, state) packed per rank.
  const std::size_t w = static_cast<std::size_t>(rec.width);
  const std::size_t bytes = 2 * sizeof(Id) + w * sizeof(Real);
  std::vector<std::vector<std::size_t>> of(size_);
  std::vector<char> keep(rec.size(), 1);
  for (std::size_t r = 0; r < rec.size(); ++r) {
    const auto it = leaving.find(rec.owner[r]);
    if (it == leaving.end()) continue;
    of[it->second].push_back(r);
    keep[r] = 0;
  }
  std::vector<int> bytes_to(size_, 0);
  std::size_t total = 0;
  for (const auto& l : of) total += l.size();
  std::vector<char> out(total * bytes);
  char* p = out.data();
  for (int q = 0; q < size_; ++q) {
    for (const std::size_t r : of[q]) {
      put(p, rec.owner[r]);
      put(p, rec.partner[r]);
      for (std::size_t c = 0; c < w; ++c) put(p, rec.state[r * w + c]);
    }
    bytes_to[q] = static_cast<int>(of[q].size() * bytes);
  }
  rec.compact(keep);
  std::vector<int> bytes_from;
  const std::vector<char> in = exchange_(out, bytes_to, bytes_from);
  const char* g = in.data();
  std::vector<Real> st(w);
  for (std::size_t k = 0; k < in.size() / bytes; ++k) {
    Id own = 0, other = 0;
    get(g, own);
    get(g, other);
    for (std::size_t c = 0; c < w; ++c) get(g, st[c]);
    rec.push_back(own, other, st.data());
  }
}

template <int D>
void MpiDomain<D>::build_ghosts(Store& s, Real width) {
  const double t0 = MPI_Wtime();
  s.truncate_to_owned();
  std::vector<std::vector<std::uint32_t>> idx_of(size_);
  std::vector<std::vector<std::uint8_t>> shift_of(size_);
  const bool images = this->box_.any();
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    targets_.clear();
    ghost_ranks(s.x[i], width, targets_);
    // A member of a rigid clump is owned where its body's centre of mass is, which may not
    // be the owner of its own position: that rank needs it too, and this one does not.
    const int own = owner_rank(s.x[i]);
    if (own != rank_) targets_.push_back(own);
    for (const int r : targets_)
      if (r != rank_) {
        idx_of[r].push_back(static_cast<std::uint32_t>(i));
        if (images) shift_of[r].push_back(static_cast<std::uint8_t>(PeriodicBox<D>::kNoShift));
      }
    if (!images) continue;
    // Periodic images: every rank that owns the shifted position or needs it as a ghost, this
    // one included.
    this->box_.for_each_image(s.x[i], width, [&](int code) {
      const Vec<D> p = this->box_.shifted(s.x[i], code);
      targets_.clear();
      targets_.push_back(owner_rank(p));
      ghost_ranks(p, width, targets_);
      for (const int r : targets_) {
        idx_of[r].push_back(static_cast<std::uint32_t>(i));
        shift_of[r].push_back(static_cast<std::uint8_t>(code));
      }
    });
  }
  std::vector<int> bytes_to, bytes_from;
  const std::vector<char> out =
      images ? pack_records(s, idx_of, bytes_to, &shift_of, &this->box_) : pack_records(s, idx_of, bytes_to);
  append_records(s, exchange_(out, bytes_to, bytes_from));

  // Keep the lists for update_ghosts.
  send_idx_.clear();
  send_shift_.clear();
  stats_.ghost_partners = 0;
  for (int r = 0; r < size_; ++r) {
    send_idx_.insert(send_idx_.end(), idx_of[r].begin(), idx_of[r].end());
    send_shift_.insert(send_shift_.end(), shift_of[r].begin(), shift_of[r].end());
    send_count_[r] = static_cast<int>(idx_of[r].size());
    if (send_count_[r]) ++stats_.ghost_partners;
  }
  // (what each rank sends this one at every refresh: the records it sent now)
  const std::size_t rec = record_bytes(s);
  for (int r = 0; r < size_; ++r) recv_count_[r] = static_cast<int>(static_cast<std::size_t>(bytes_from[r]) / rec);
  stats_.ghosts = s.n_ghost();
  stats_.update_bytes = send_idx_.size() * kStateBytes<D>;
  stats_.build_seconds += MPI_Wtime() - t0;
}

template <int D>
void MpiDomain<D>::update_ghosts(Store& s, bool half) {
  const double t0 = MPI_Wtime();
  const std::size_t B = kStateBytes<D> + (half ? sizeof(Vec<D>) + sizeof(Ang<D>) : 0);
  send_buf_.resize(send_idx_.size() * B);
  recv_buf_.resize(s.n_ghost() * B);
  char* p = send_buf_.data();
  for (std::size_t k = 0; k < send_idx_.size(); ++k) {
    const std::uint32_t i = send_idx_[k];
    // (Periodic images: their positions shifted as at the build.)
    put(p, send_shift_.empty() ? s.x[i] : this->box_.shifted(s.x[i], send_shift_[k]));
    put(p, s.v[i]);
    put(p, s.w[i]);
    if (half) {
      put(p, s.v0[i]);
      put(p, s.w0[i]);
    }
  }
  req_.clear();
  std::size_t roff = 0, soff = 0;
  for (int r = 0; r < size_; ++r) {
    if (recv_count_[r] == 0) continue;
    req_.emplace_back();
    MPI_Irecv(recv_buf_.data() + roff, static_cast<int>(recv_count_[r] * B), MPI_BYTE, r, kGhostTag, comm_,
              &req_.back());
    roff += recv_count_[r] * B;
  }
  for (int r = 0; r < size_; ++r) {
    if (send_count_[r] == 0) continue;
    req_.emplace_back();
    MPI_Isend(send_buf_.data() + soff, static_cast<int>(send_count_[r] * B), MPI_BYTE, r, kGhostTag, comm_,
              &req_.back());
    count_message(send_count_[r] * B);
    soff += send_count_[r] * B;
  }
  MPI_Waitall(static_cast<int>(req_.size()), req_.data(), MPI_STATUSES_IGNORE);
  // Ghosts were appended in source-rank order, as the receive buffer is laid out.
  const char* q = recv_buf_.data();
  for (std::size_t g = s.n_owned; g < s.size(); ++g) {
    get(q, s.x[g]);
    get(q, s.v[g]);
    get(q, s.w[g]);
    if (half) {
      get(q, s.v0[g]);
      get(q, s.w0[g]);
    }
  }
  ++stats_.updates;
  stats_.update_seconds += MPI_Wtime() - t0;
}

template <int D>
Real MpiDomain<D>::measure_imbalance(const Store& s, long long* total_out) {
  long long n = static_cast<long long>(s.n_owned), nmax = 0;
  MPI_Allreduce(&n, &nmax, 1, MPI_LONG_LONG, MPI_MAX, comm_);
  count_reduction(sizeof n);
  const long long total = sum_all(n);
  if (total_out) *total_out = total;
  if (total == 0) return 0;
  const Real imbalance = static_cast<Real>(nmax) * size_ / static_cast<Real>(total);
  stats_.max_imbalance = std::max(stats_.max_imbalance, imbalance);
  stats_.last_imbalance = imbalance;
  return imbalance;
}

template <int D>
Real MpiDomain<D>::max_all(Real v) const {
  Real out = v;
  MPI_Allreduce(&v, &out, 1, MPI_DOUBLE, MPI_MAX, comm_);
  count_reduction(sizeof v);
  return out;
}

template <int D>
long long MpiDomain<D>::sum_all(long long v) const {
  long long out = v;
  MPI_Allreduce(&v, &out, 1, MPI_LONG_LONG, MPI_SUM, comm_);
  count_reduction(sizeof v);
  return out;
}

template <int D>
void MpiDomain<D>::sum_all(std::vector<long long>& v) const {
  if (v.empty()) return;
  MPI_Allreduce(MPI_IN_PLACE, v.data(), static_cast<int>(v.size()), MPI_LONG_LONG, MPI_SUM, comm_);
  count_reduction(v.size() * sizeof(long long));
}

template <int D>
void MpiDomain<D>::max_all(std::vector<Real>& v) const {
  if (v.empty()) return;
  MPI_Allreduce(MPI_IN_PLACE, v.data(), static_cast<int>(v.size()), MPI_DOUBLE, MPI_MAX, comm_);
  count_reduction(v.size() * sizeof(Real));
}

template <int D>
std::vector<double> MpiDomain<D>::gather_all(const std::vector<double>& local) const {
  const int n = static_cast<int>(local.size());
  std::vector<int> counts(size_), displs(size_, 0);
  MPI_Allgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, comm_);
  count_reduction(sizeof n);
  for (int r = 1; r < size_; ++r) displs[r] = displs[r - 1] + counts[r - 1];
  std::vector<double> all(static_cast<std::size_t>(displs[size_ - 1]) + counts[size_ - 1]);
  MPI_Allgatherv(local.data(), n, MPI_DOUBLE, all.data(), counts.data(), displs.data(), MPI_DOUBLE, comm_);
  count_reduction(local.size() * sizeof(double));
  return all;
}

template <int D>
std::string MpiDomain<D>::first_message(const std::string& local) const {
  int mine = local.empty() ? size_ : rank_, first = size_;
  MPI_Allreduce(&mine, &first, 1, MPI_INT, MPI_MIN, comm_);
  count_reduction(sizeof mine);
  if (first == size_) return "";
  int len = static_cast<int>(local.size());
  MPI_Bcast(&len, 1, MPI_INT, first, comm_);
  std::string msg = rank_ == first ? local : std::string(static_cast<std::size_t>(len), ' ');
  MPI_Bcast(msg.data(), len, MPI_CHAR, first, comm_);
  count_reduction(sizeof len);
  count_reduction(rank_ == first ? msg.size() : 0);
  return msg;
}

template <int D>
void MpiDomain<D>::print_timers(const std::string& kind) const {
  const double life = MPI_Wtime() - created_;
  std::ostringstream o;
  o << std::setprecision(4) << "granula timers (" << kind << "), rank " << rank_ << "/" << size_ << ": update_ghosts "
    << stats_.update_seconds << " s in " << stats_.updates << " calls (" << 100 * stats_.update_seconds / life
    << "% of " << life << " s), build_ghosts " << stats_.build_seconds << " s, migrate+balance "
    << stats_.migrate_seconds << " s; " << stats_.ghosts << " ghosts, sends to " << stats_.ghost_partners << " ranks, "
    << stats_.update_bytes << " bytes sent per update, max imbalance " << stats_.max_imbalance << ", "
    << stats_.balances << " balances, " << stats_.migrated << " migrated (" << stats_.far_migrated
    << " past a neighbour)\n";
  std::cerr << o.str() << std::flush;
}

template class MpiDomain<2>;
template class MpiDomain<3>;

}  // namespace granula::parallel
