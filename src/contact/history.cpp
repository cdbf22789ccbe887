#include "granula/contact/history.hpp"

#include <algorithm>
#include <cstdint>
#include <string>
#include <unordered_map>

#include "granula/core/error.hpp"

namespace granula::contact {
namespace {

struct KeyHash {
  std::size_t operator()(const std::pair<Id, Id>& k) const {
    const auto a = static_cast<std::uint64_t>(k.first), b = static_cast<std::uint64_t>(k.second);
    return static_cast<std::size_t>(a * 0x9E3779B97F4A7C15ull ^ (b + 0x7F4A7C159E3779B9ull + (a << 6) + (a >> 2)));
  }
};

}  // namespace

int history_width(const std::string& kind) {
  if (kind == "none") return 0;
  if (kind == "impulse") return 1;
  // The others: parts joined by '+', in the order spring, rolling, jkr.
  const char* parts[3] = {"spring", "rolling", "jkr"};
  const int widths[3] = {3, 3, 1};
  int w = 0, next = 0;
  std::size_t at = 0;
  while (at <= kind.size()) {
    const std::size_t end = std::min(kind.find('+', at), kind.size());
    const std::string part = kind.substr(at, end - at);
    int k = next;
    while (k < 3 && part != parts[k]) ++k;
    if (k == 3)
      throw InputError("unknown contact history '" + kind +
                       "' (none | impulse | spring, rolling, jkr joined by '+' in that order)");
    w += widths[k];
    next = k + 1;
    at = end + 1;
  }
  return w;
}

bool history_has(const std::string& kind, const std::string& part) {
  std::size_t at = 0;
  while (at <= kind.size()) {
    const std::size_t end = std::min(kind.find('+', at), kind.size());
    if (kind.compare(at, end - at, part) == 0 && end - at == part.size()) return true;
    at = end + 1;
  }
  return false;
}

void ContactHistory::detach(particles::ContactRecords& out) const {
  out.width = width_;
  const auto w = static_cast<std::size_t>(width_);
  for (std::size_t h = 0; h < key_i_.size(); ++h) {
    const Real* s = state_.data() + h * w;
    bool any = false;
    for (std::size_t c = 0; c < w; ++c) any = any || s[c] != 0;
    if (!any) continue;
    out.push_back(key_i_[h], key_j_[h], s);
    if (j_owned_[h]) {
      if (odd_) {
        Real neg[8];
        for (std::size_t c = 0; c < w; ++c) neg[c] = -s[c];
        out.push_back(key_j_[h], key_i_[h], neg);
      } else {
        out.push_back(key_j_[h], key_i_[h], s);
      }
    }
  }
}

template <int D>
void ContactHistory::attach(const particles::Store<D>& s, const neighbor::NeighborList<D>& nl,
                            particles::ContactRecords& in, bool consume) {
  const auto& off = nl.offsets();
  const auto& nb = nl.partners();
  const std::size_t n = nb.size();
  key_i_.resize(n);
  key_j_.resize(n);
  j_owned_.resize(n);
  for (std::size_t i = 0; i + 1 < off.size(); ++i)
    for (std::uint32_t h = off[i]; h < off[i + 1]; ++h) {
      key_i_[h] = s.id[i];
      key_j_[h] = s.id[nb[h]];
      j_owned_[h] = nb[h] < s.n_owned ? 1 : 0;
    }
  restore_from(in, consume);
}

template <int D>
void ContactHistory::attach_walls(const particles::Store<D>& s, const neighbor::NeighborList<D>& nl,
                                  particles::ContactRecords& in, bool consume) {
  const auto& off = nl.wall_offsets();
  const auto& wid = nl.wall_ids();
  const std::size_t n = wid.size();
  key_i_.resize(n);
  key_j_.resize(n);
  j_owned_.assign(n, 0);
  for (std::size_t i = 0; i + 1 < off.size(); ++i)
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
      key_i_[k] = s.id[i];
      key_j_[k] = -1 - static_cast<Id>(wid[k]);
    }
  restore_from(in, consume);
}

void ContactHistory::restore_from(particles::ContactRecords& in, bool consume) {
  const std::size_t n = key_i_.size(), w = static_cast<std::size_t>(width_);
  state_.assign(n * w, 0);
  if (!in_place_) next_.assign(n * w, 0);
  seen_.assign(n, 0);
  if (!in.empty()) {
    std::unordered_map<std::pair<Id, Id>, std::size_t, KeyHash> at;
    at.reserve(in.size());
    for (std::size_t r = 0; r < in.size(); ++r) at.emplace(std::pair<Id, Id>{in.owner[r], in.partner[r]}, r);
    for (std::size_t h = 0; h < n; ++h) {
      const auto it = at.find({key_i_[h], key_j_[h]});
      if (it == at.end()) continue;
      std::copy_n(in.state_of(it->second), w, state_.data() + h * w);
    }
  }
  if (consume) in.clear();
}

void ContactHistory::begin_stage(bool first, bool last) {
  if (first && !in_place_) next_ = state_;
  first_stage_ = first;
  if (last) std::fill(seen_.begin(), seen_.end(), 0);
}

void ContactHistory::end_stage(bool last) {
  first_stage_ = false;
  if (!last) return;
  const auto w = static_cast<std::size_t>(width_);
  for (std::size_t h = 0; h < seen_.size(); ++h)
    if (!seen_[h]) std::fill_n(proposal() + h * w, w, Real(0));
}

template void ContactHistory::attach<2>(const particles::Store<2>&, const neighbor::NeighborList<2>&,
                                        particles::ContactRecords&, bool);
template void ContactHistory::attach<3>(const particles::Store<3>&, const neighbor::NeighborList<3>&,
                                        particles::ContactRecords&, bool);
template void ContactHistory::attach_walls<2>(const particles::Store<2>&, const neighbor::NeighborList<2>&,
                                              particles::ContactRecords&, bool);
template void ContactHistory::attach_walls<3>(const particles::Store<3>&, const neighbor::NeighborList<3>&,
                                              particles::ContactRecords&, bool);

}  // namespace granula::contact
