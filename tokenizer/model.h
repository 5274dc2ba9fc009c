// The loaded tokenizer (internal to tokenizer/): what the JSON and blob loaders fill in, and the
// lookup structures finish_model() derives from it.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "tokenizer/added_tokens.h"
#include "tokenizer/bpe.h"
#include "tokenizer/tokenizer.h"

namespace taihri::tok {

// Byte string -> id over the strings pool[offsets[id], offsets[id + 1]) (empty: no entry),
// open addressing.
class BytesIndex {
 public:
  // Returns the first id whose bytes repeat an earlier id's, or -1 when all are distinct.
  int32_t build(const std::vector<uint32_t>& offsets, const std::string& pool);
  // -1 when absent.
  int32_t find(std::string_view bytes, const std::vector<uint32_t>& offsets, const std::string& pool) const;

 private:
  std::vector<int32_t> slots_;
  size_t mask_ = 0;
};

struct Tokenizer::Model {
  // What the files hold.
  bool nfc = false;
  bool ignore_merges = false;
  // Vocab: the bytes of id i are vocab_pool[vocab_offsets[i], vocab_offsets[i + 1]); an empty
  // range means the id has no vocab entry.
  std::vector<uint32_t> vocab_offsets{0};
  std::string vocab_pool;
  std::vector<Merge> merges;  // in rank order
  std::vector<AddedToken> added;

  // Derived by finish_model().
  int32_t size = 0;
  std::array<int32_t, 256> byte_ids{};
  MergeTable merge_table;
  BytesIndex vocab_index;
  std::unordered_map<std::string, size_t> added_by_content;  // index into `added`
  enum Kind : uint8_t { kNone, kVocab, kAdded, kSpecial };
  std::vector<Kind> kinds;  // per id
  std::vector<uint32_t> decode_offsets;
  std::string decode_pool;
  AddedTokenMatcher raw_matcher;         // tokens with normalized == false, on the raw text
  AddedTokenMatcher normalized_matcher;  // the others, on the normalized text

  int32_t vocab_count() const { return int32_t(vocab_offsets.size()) - 1; }
  std::string_view vocab_bytes(int32_t id) const {
    return std::string_view(vocab_pool).substr(vocab_offsets[size_t(id)],
                                               vocab_offsets[size_t(id) + 1] - vocab_offsets[size_t(id)]);
  }
  std::string_view decoded_bytes(int32_t id) const {
    return std::string_view(decode_pool).substr(decode_offsets[size_t(id)],
                                                decode_offsets[size_t(id) + 1] - decode_offsets[size_t(id)]);
  }
};

// Checks the loaded data and derives the lookup structures; throws taihri::Error naming
// `label` and the problem.
std::shared_ptr<const Tokenizer::Model> finish_model(std::unique_ptr<Tokenizer::Model> model,
                                                     const std::string& label);

}  // namespace taihri::tok
