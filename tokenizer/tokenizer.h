// Qwen2/Qwen3 byte-level BPE tokenizer, identical in output to Hugging Face tokenizers for
// tokenizer.json files of that family: added tokens are split out first, the rest is NFC
// normalized, cut by the Qwen2 pre-tokenizer and merged by BPE rank.
//
// A Tokenizer is immutable after loading and safe to use from several threads; copies share
// the loaded data.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "tokenizer/added_tokens.h"

namespace taihri::tok {

class Tokenizer {
 public:
  // Loads a HF tokenizer.json (merges as pairs or as "a b" strings). Throws taihri::Error for
  // an unreadable or malformed file and for a model, normalizer, pre-tokenizer or decoder other
  // than the Qwen2 byte-level BPE layout.
  static Tokenizer from_json_file(const std::string& path);
  static Tokenizer from_json_text(std::string_view json, const std::string& label = "<memory>");

  // The binary form stored in .taihri files (to_blob): versioned and checksummed; every size
  // and id is checked, so truncated or corrupt bytes throw taihri::Error.
  static Tokenizer from_blob(std::span<const uint8_t> blob);
  std::vector<uint8_t> to_blob() const;

  // Token ids of `text`, which must be valid UTF-8 (taihri::Error otherwise). Added tokens in
  // the text are recognised; no BOS/EOS is added.
  std::vector<int32_t> encode(std::string_view text) const;
  // The same, appending to `ids`.
  void encode_append(std::string_view text, std::vector<int32_t>& ids) const;

  // Text of `ids`: token bytes concatenated, invalid UTF-8 replaced by U+FFFD. Special added
  // tokens are dropped when `skip_special_tokens`. An id that is no token throws taihri::Error.
  std::string decode(std::span<const int32_t> ids, bool skip_special_tokens = false) const;

  // Max id + 1 over vocab and added tokens.
  int32_t size() const;
  // Id of an added token by its content, or of a vocab entry by its text in the file
  // (byte-level spelling, e.g. "Ġthe").
  std::optional<int32_t> token_id(std::string_view text) const;
  // Bytes the decoder emits for one token. For an added token that is its content, except that
  // HF's decoder maps it back through the byte-level alphabet when every character is in it
  // (the same for plain ASCII contents). Throws taihri::Error for an id that is no token.
  std::string token_bytes(int32_t id) const;
  bool is_token(int32_t id) const;
  bool is_added(int32_t id) const;
  bool is_special(int32_t id) const;
  // Added tokens in the order of the file.
  const std::vector<AddedToken>& added_tokens() const;
  bool normalizes_nfc() const;

  struct Model;

 private:
  explicit Tokenizer(std::shared_ptr<const Model> model) : model_(std::move(model)) {}
  std::shared_ptr<const Model> model_;
};

// The checksum from_blob verifies: the header's u64 at byte 24 holds it, computed over every
// other byte. For tools that patch a blob in place (fuzz/ repairs mutated blobs with it, so that
// mutations reach the sections behind the check).
uint64_t blob_checksum(std::span<const uint8_t> blob);

// Turns ids into text as they arrive: each push returns only complete UTF-8 characters, so a
// character split over several tokens appears once all of its bytes are in. The text of all
// pushes followed by flush() equals Tokenizer::decode of all ids.
class StreamingDecoder {
 public:
  explicit StreamingDecoder(const Tokenizer& tokenizer, bool skip_special_tokens = false);

  std::string push(int32_t id);
  // Whatever is still held (an incomplete character becomes U+FFFD); the decoder is then empty.
  std::string flush();

 private:
  Tokenizer tokenizer_;
  bool skip_special_;
  std::string pending_;  // bytes of an incomplete character
};

}  // namespace taihri::tok
