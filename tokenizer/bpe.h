// Byte-level BPE: the merge table and the merge loop (lowest rank first, leftmost on ties,
// as HF's BPE model does).
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

namespace taihri::tok {

struct Merge {
  int32_t left;
  int32_t right;
  int32_t merged;
};

// Map from a pair of token ids to the rank of its merge. Lookups are memory-bound, so each
// entry is one 64-bit word (left id, right id, rank) in an open-addressing table, and the
// merge result is fetched by rank only when a merge happens.
class MergeTable {
 public:
  static constexpr int kIdBits = 21;
  static constexpr int32_t kMaxIds = (int32_t(1) << kIdBits) - 1;  // all-ones marks empty slots
  static constexpr uint32_t kMaxMerges = uint32_t(1) << 22;
  static constexpr uint32_t kNoRank = ~uint32_t(0);

  // `merges` in rank order, ids below kMaxIds, fewer than kMaxMerges (finish_model checks);
  // `byte_ids` the token of each single byte. A pair listed twice keeps its last rank, as HF's
  // map does.
  MergeTable(std::span<const Merge> merges, const std::array<int32_t, 256>& byte_ids);
  MergeTable() : MergeTable({}, {}) {}

  uint32_t rank(int32_t left, int32_t right) const {
    uint64_t pair = pack(left, right);
    for (size_t i = slot(pair);; i = (i + 1) & mask_) {
      uint64_t e = entries_[i];
      if ((e >> kRankBits) == pair) return uint32_t(e & kRankMask);
      if (e == kEmpty) return kNoRank;
    }
  }
  // Merges of two single-byte tokens are also indexed densely by their bytes: every first merge
  // of a word is one of them, and the dense table stays in cache where the hash table does not.
  uint32_t byte_pair_rank(unsigned char left, unsigned char right) const {
    return byte_pair_ranks_[size_t(left) << 8 | right];
  }
  int32_t merged(uint32_t rank) const { return merged_[rank]; }

 private:
  static constexpr int kRankBits = 22;
  static constexpr uint64_t kRankMask = (uint64_t(1) << kRankBits) - 1;
  static constexpr uint64_t kEmpty = ~uint64_t(0);
  static uint64_t pack(int32_t left, int32_t right) { return uint64_t(uint32_t(left)) << kIdBits | uint32_t(right); }
  size_t slot(uint64_t pair) const { return size_t((pair * 0x9E3779B97F4A7C15ull) >> shift_); }

  std::vector<uint64_t> entries_;
  std::vector<uint32_t> byte_pair_ranks_;
  std::vector<int32_t> merged_;  // by rank
  size_t mask_ = 0;
  unsigned shift_ = 64;
};

// Reusable buffers of the merge loops, so encoding a text allocates once.
struct BpeScratch {
  struct Candidate {
    uint32_t rank;
    uint32_t pos;
    int32_t left, right;  // the pair when it was seen: a candidate is stale once either changed
  };
  std::vector<int32_t> ids;
  std::vector<uint32_t> prev, next, ranks;
  std::vector<Candidate> heap;
};

// Appends the BPE ids of `word` (raw bytes, at least one) to `out`. `byte_ids` gives the id of
// each single byte's token. Short words take bpe_scan, long ones bpe_heap.
void bpe_encode_word(std::string_view word, const std::array<int32_t, 256>& byte_ids,
                     const MergeTable& merges, BpeScratch& scratch, std::vector<int32_t>& out);

// The two merge loops, equal in result. bpe_scan rescans the pair ranks after each merge
// (quadratic, but everything stays in a few cache lines); bpe_heap keeps candidates in a heap
// (n log n) for long words such as runs of CJK text.
void bpe_scan(std::string_view word, const std::array<int32_t, 256>& byte_ids, const MergeTable& merges,
              BpeScratch& scratch, std::vector<int32_t>& out);
void bpe_heap(std::string_view word, const std::array<int32_t, 256>& byte_ids, const MergeTable& merges,
              BpeScratch& scratch, std::vector<int32_t>& out);

}  // namespace taihri::tok
