#include "tokenizer/bpe.h"

#include <algorithm>
#include <bit>

namespace taihri::tok {

MergeTable::MergeTable(std::span<const Merge> merges, const std::array<int32_t, 256>& byte_ids) {
  // At most ~60% full, so probe runs stay short.
  size_t capacity = std::bit_ceil(std::max<size_t>(16, merges.size() * 5 / 3 + 1));
  entries_.assign(capacity, kEmpty);
  mask_ = capacity - 1;
  shift_ = 64 - unsigned(std::countr_zero(capacity));
  merged_.resize(merges.size());
  for (size_t rank = 0; rank < merges.size(); ++rank) {
    const Merge& m = merges[rank];
    merged_[rank] = m.merged;
    uint64_t pair = pack(m.left, m.right);
    size_t i = slot(pair);
    while (entries_[i] != kEmpty && (entries_[i] >> kRankBits) != pair) i = (i + 1) & mask_;
    entries_[i] = pair << kRankBits | rank;
  }
  byte_pair_ranks_.resize(size_t(1) << 16);
  for (size_t a = 0; a < 256; ++a) {
    for (size_t b = 0; b < 256; ++b) byte_pair_ranks_[a << 8 | b] = rank(byte_ids[a], byte_ids[b]);
  }
}

namespace {

// Min-heap order on (rank, position): the lowest rank merges first, the leftmost on ties.
bool later(const BpeScratch::Candidate& a, const BpeScratch::Candidate& b) {
  return a.rank != b.rank ? a.rank > b.rank : a.pos > b.pos;
}

}  // namespace

// Up to this many bytes the rescanning loop is faster than the heap (measured on English).
constexpr size_t kScanMaxBytes = 48;

void bpe_encode_word(std::string_view word, const std::array<int32_t, 256>& byte_ids,
                     const MergeTable& merges, BpeScratch& scratch, std::vector<int32_t>& out) {
  if (word.size() == 1) {
    out.push_back(byte_ids[static_cast<unsigned char>(word[0])]);
  } else if (word.size() <= kScanMaxBytes) {
    bpe_scan(word, byte_ids, merges, scratch, out);
  } else {
    bpe_heap(word, byte_ids, merges, scratch, out);
  }
}

void bpe_scan(std::string_view word, const std::array<int32_t, 256>& byte_ids, const MergeTable& merges,
              BpeScratch& s, std::vector<int32_t>& out) {
  size_t n = word.size();
  s.ids.resize(n);
  s.ranks.resize(n);
  for (size_t i = 0; i < n; ++i) s.ids[i] = byte_ids[static_cast<unsigned char>(word[i])];
  // ranks[i] is the rank of the pair (ids[i], ids[i + 1]).
  for (size_t i = 0; i + 1 < n; ++i) {
    s.ranks[i] = merges.byte_pair_rank(static_cast<unsigned char>(word[i]), static_cast<unsigned char>(word[i + 1]));
  }
  while (n > 1) {
    size_t best = 0;
    for (size_t i = 1; i + 1 < n; ++i) {
      if (s.ranks[i] < s.ranks[best]) best = i;
    }
    if (s.ranks[best] == MergeTable::kNoRank) break;
    s.ids[best] = merges.merged(s.ranks[best]);
    for (size_t i = best + 1; i + 1 < n; ++i) {
      s.ids[i] = s.ids[i + 1];
      s.ranks[i] = s.ranks[i + 1];
    }
    --n;
    if (best > 0) s.ranks[best - 1] = merges.rank(s.ids[best - 1], s.ids[best]);
    if (best + 1 < n) s.ranks[best] = merges.rank(s.ids[best], s.ids[best + 1]);
  }
  out.insert(out.end(), s.ids.begin(), s.ids.begin() + ptrdiff_t(n));
}

void bpe_heap(std::string_view word, const std::array<int32_t, 256>& byte_ids, const MergeTable& merges,
              BpeScratch& s, std::vector<int32_t>& out) {
  const uint32_t n = uint32_t(word.size());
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
    uint32_t rank = merges.byte_pair_rank(static_cast<unsigned char>(word[i]), static_cast<unsigned char>(word[i + 1]));
    if (rank != MergeTable::kNoRank) s.heap.push_back({rank, i, s.ids[i], s.ids[i + 1]});
  }
  std::make_heap(s.heap.begin(), s.heap.end(), later);
  auto push = [&](uint32_t pos) {
    int32_t left = s.ids[pos], right = s.ids[s.next[pos]];
    uint32_t rank = merges.rank(left, right);
    if (rank != MergeTable::kNoRank) {
      s.heap.push_back({rank, pos, left, right});
      std::push_heap(s.heap.begin(), s.heap.end(), later);
    }
  };
  while (!s.heap.empty()) {
    std::pop_heap(s.heap.begin(), s.heap.end(), later);
    const BpeScratch::Candidate top = s.heap.back();
    s.heap.pop_back();
    const uint32_t pos = top.pos;
    const uint32_t right = s.next[pos];
    if (right >= n || s.ids[pos] != top.left || s.ids[right] != top.right) continue;
    s.ids[pos] = merges.merged(top.rank);
    s.ids[right] = -1;
    s.next[pos] = s.next[right];
    if (s.next[pos] < n) s.prev[s.next[pos]] = pos;
    if (s.prev[pos] < n) push(s.prev[pos]);
    if (s.next[pos] < n) push(pos);
  }
  for (uint32_t i = 0; i < n; i = s.next[i]) out.push_back(s.ids[i]);
}

}  // namespace taihri::tok
