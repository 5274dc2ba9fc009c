#include "tokenizer/bpe.h"

#include <algorithm>
#include <bit>

namespace taihri::tok {

MergeTable::MergeTable(std::span<const Merge> merges) {
  // At most ~60% full, so probe runs stay short.
  size_t capacity = std::bit_ceil(std::max<size_t>(16, merges.size() * 5 / 3 + 1));
  entries_.assign(capacity, Entry{kEmpty, 0, 0});
  mask_ = capacity - 1;
  shift_ = 64 - unsigned(std::countr_zero(capacity));
  for (size_t rank = 0; rank < merges.size(); ++rank) {
    const Merge& m = merges[rank];
    uint64_t key = pack(m.left, m.right);
    size_t i = slot(key);
    while (entries_[i].key != kEmpty && entries_[i].key != key) i = (i + 1) & mask_;
    entries_[i] = Entry{key, uint32_t(rank), m.merged};
  }
}

namespace {

// Min-heap order on (rank, position): the lowest rank merges first, the leftmost on ties.
bool later(const BpeScratch::Candidate& a, const BpeScratch::Candidate& b) {
  return a.rank != b.rank ? a.rank > b.rank : a.pos > b.pos;
}

}  // namespace

void bpe_encode_word(std::string_view word, const std::array<int32_t, 256>& byte_ids,
                     const MergeTable& merges, BpeScratch& s, std::vector<int32_t>& out) {
  const uint32_t n = uint32_t(word.size());
  if (n == 1) {
    out.push_back(byte_ids[static_cast<unsigned char>(word[0])]);
    return;
  }
  s.ids.resize(n);
  s.prev.resize(n);
  s.next.resize(n);
  s.heap.clear();
  for (uint32_t i = 0; i < n; ++i) {
    s.ids[i] = byte_ids[static_cast<unsigned char>(word[i])];
    s.prev[i] = i - 1;  // wraps to UINT32_MAX for the first symbol: "none"
    s.next[i] = i + 1;
  }
  for (uint32_t i = 0; i + 1 < n; ++i) {
    if (const auto* e = merges.find(s.ids[i], s.ids[i + 1])) s.heap.push_back({e->rank, i});
  }
  std::make_heap(s.heap.begin(), s.heap.end(), later);
  while (!s.heap.empty()) {
    std::pop_heap(s.heap.begin(), s.heap.end(), later);
    const BpeScratch::Candidate top = s.heap.back();
    s.heap.pop_back();
    const uint32_t pos = top.pos;
    const uint32_t right = s.next[pos];
    // Candidates go stale when a neighbour merged first; the pair's current rank tells.
    if (s.ids[pos] < 0 || right >= n) continue;
    const auto* e = merges.find(s.ids[pos], s.ids[right]);
    if (!e || e->rank != top.rank) continue;
    s.ids[pos] = e->merged;
    s.ids[right] = -1;
    s.next[pos] = s.next[right];
    if (s.next[pos] < n) s.prev[s.next[pos]] = pos;
    if (s.prev[pos] < n) {
      if (const auto* l = merges.find(s.ids[s.prev[pos]], s.ids[pos])) {
        s.heap.push_back({l->rank, s.prev[pos]});
        std::push_heap(s.heap.begin(), s.heap.end(), later);
      }
    }
    if (s.next[pos] < n) {
      if (const auto* r = merges.find(s.ids[pos], s.ids[s.next[pos]])) {
        s.heap.push_back({r->rank, pos});
        std::push_heap(s.heap.begin(), s.heap.end(), later);
      }
    }
  }
  for (uint32_t i = 0; i < n; i = s.next[i]) out.push_back(s.ids[i]);
}

}  // namespace taihri::tok
