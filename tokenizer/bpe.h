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

// Open-addressing map from a pair of token ids to the merge's rank and result.
class MergeTable {
 public:
  struct Entry {
    uint64_t key;
    uint32_t rank;
    int32_t merged;
  };

  // `merges` in rank order; `byte_ids` the token of each single byte. A pair listed twice keeps
  // its last rank, as HF's map does.
  MergeTable(std::span<const Merge> merges, const std::array<int32_t, 256>& byte_ids);
  MergeTable() : MergeTable({}, {}) {}

  // Merges of two single-byte tokens are also indexed densely by their bytes: every first merge
  // of a word is one of them, and the dense table stays in cache where the hash table does not.
  struct PairMerge {
    uint32_t rank;  // kNoRank when the pair does not merge
    int32_t merged;
  };
  static constexpr uint32_t kNoRank = ~uint32_t(0);
  PairMerge byte_pair(unsigned char left, unsigned char right) const { return byte_pairs_[size_t(left) << 8 | right]; }

  const Entry* find(int32_t left, int32_t right) const {
    uint64_t key = pack(left, right);
    for (size_t i = slot(key);; i = (i + 1) & mask_) {
      const Entry& e = entries_[i];
      if (e.key == key) return &e;
      if (e.key == kEmpty) return nullptr;
    }
  }

 private:
  static constexpr uint64_t kEmpty = ~uint64_t(0);
  static uint64_t pack(int32_t left, int32_t right) {
    return uint64_t(uint32_t(left)) << 32 | uint32_t(right);
  }
  size_t slot(uint64_t key) const { return size_t((key * 0x9E3779B97F4A7C15ull) >> shift_); }

  std::vector<Entry> entries_;
  std::vector<PairMerge> byte_pairs_;
  size_t mask_ = 0;
  unsigned shift_ = 64;
};

// Reusable buffers of the merge loop, so encoding a text allocates once.
struct BpeScratch {
  struct Candidate {
    uint32_t rank;
    uint32_t pos;
    int32_t left, right;  // the pair when it was seen: a candidate is stale once either changed
    int32_t merged;
  };
  std::vector<int32_t> ids, merged;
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
