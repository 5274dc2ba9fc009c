#include "tokenizer/tokenizer.h"

#include <algorithm>
#include <bit>
#include <forward_list>

#include "taihri/error.h"
#include "tokenizer/byte_level.h"
#include "tokenizer/model.h"
#include "tokenizer/pretokenize.h"
#include "tokenizer/unicode.h"

namespace taihri::tok {
namespace {

uint64_t hash_bytes(std::string_view s) {
  uint64_t h = 0xCBF29CE484222325ull;  // FNV-1a
  for (unsigned char c : s) h = (h ^ c) * 0x100000001B3ull;
  return h;
}

std::string_view slice(const std::vector<uint32_t>& offsets, const std::string& pool, int32_t id) {
  return std::string_view(pool).substr(offsets[size_t(id)], offsets[size_t(id) + 1] - offsets[size_t(id)]);
}

// What HF's ByteLevel decoder emits for an added token: its characters mapped back to bytes
// when all of them are in the byte-level alphabet, else its UTF-8 as it is.
std::string added_token_decoded_bytes(const std::string& content) {
  if (auto bytes = token_text_to_bytes(content)) return *bytes;
  return content;
}

// Words already encoded during one encode call, so repeated words skip BPE. Entries point into
// the text being encoded and at the ids already produced for the word.
class WordCache {
 public:
  struct Hit {
    uint32_t offset, count;
  };
  const Hit* find(std::string_view word, uint64_t hash) const {
    if (slots_.empty()) return nullptr;
    for (size_t i = hash & mask_;; i = (i + 1) & mask_) {
      const Slot& s = slots_[i];
      if (!s.word.data()) return nullptr;
      if (s.hash == hash && s.word == word) return &s.hit;
    }
  }
  void insert(std::string_view word, uint64_t hash, Hit hit) {
    if ((used_ + 1) * 2 > slots_.size()) grow();
    size_t i = hash & mask_;
    while (slots_[i].word.data()) i = (i + 1) & mask_;
    slots_[i] = Slot{hash, word, hit};
    ++used_;
  }

 private:
  struct Slot {
    uint64_t hash = 0;
    std::string_view word;
    Hit hit{};
  };
  void grow() {
    std::vector<Slot> old = std::move(slots_);
    slots_.assign(std::max<size_t>(64, old.size() * 2), Slot{});
    mask_ = slots_.size() - 1;
    for (const Slot& s : old) {
      if (!s.word.data()) continue;
      size_t i = s.hash & mask_;
      while (slots_[i].word.data()) i = (i + 1) & mask_;
      slots_[i] = s;
    }
  }
  std::vector<Slot> slots_;
  size_t mask_ = 0;
  size_t used_ = 0;
};

struct EncodeState {
  BpeScratch bpe;
  WordCache cache;
  std::vector<AddedTokenMatcher::Piece> pieces;
  std::vector<AddedTokenMatcher::Piece> inner;
  // NFC results stay alive (and in place) for the whole call: the cache points into them.
  std::forward_list<std::string> normalized;
};

void encode_words(const Tokenizer::Model& m, std::string_view text, EncodeState& st,
                  std::vector<int32_t>& ids) {
  size_t pos = 0;
  while (pos < text.size()) {
    size_t end = qwen2_piece_end(text, pos);
    std::string_view word = text.substr(pos, end - pos);
    pos = end;
    if (word.size() == 1) {
      ids.push_back(m.byte_ids[static_cast<unsigned char>(word[0])]);
      continue;
    }
    uint64_t hash = hash_bytes(word);
    if (const WordCache::Hit* hit = st.cache.find(word, hash)) {
      size_t old_size = ids.size();
      ids.resize(old_size + hit->count);
      std::copy_n(ids.begin() + hit->offset, hit->count, ids.begin() + ptrdiff_t(old_size));
      continue;
    }
    size_t before = ids.size();
    int32_t whole = m.ignore_merges ? m.vocab_index.find(word, m.vocab_offsets, m.vocab_pool) : -1;
    if (whole >= 0) {
      ids.push_back(whole);
    } else {
      bpe_encode_word(word, m.byte_ids, m.merge_table, st.bpe, ids);
    }
    st.cache.insert(word, hash, {uint32_t(before), uint32_t(ids.size() - before)});
  }
}

void encode_segment(const Tokenizer::Model& m, std::string_view raw, EncodeState& st,
                    std::vector<int32_t>& ids) {
  std::string_view text = raw;
  if (m.nfc && !unicode::is_nfc_quick(raw)) {
    st.normalized.push_front(unicode::nfc(raw));
    text = st.normalized.front();
  }
  if (m.normalized_matcher.empty()) {
    encode_words(m, text, st, ids);
    return;
  }
  st.inner.clear();
  m.normalized_matcher.split(text, st.inner);
  for (const auto& piece : st.inner) {
    if (piece.token) {
      ids.push_back(piece.token->id);
    } else {
      encode_words(m, text.substr(piece.begin, piece.end - piece.begin), st, ids);
    }
  }
}

}  // namespace

int32_t BytesIndex::build(const std::vector<uint32_t>& offsets, const std::string& pool) {
  size_t count = offsets.size() - 1;
  size_t capacity = std::bit_ceil(std::max<size_t>(16, count * 2));
  slots_.assign(capacity, -1);
  mask_ = capacity - 1;
  for (int32_t id = 0; id < int32_t(count); ++id) {
    std::string_view bytes = slice(offsets, pool, id);
    if (bytes.empty()) continue;
    size_t i = hash_bytes(bytes) & mask_;
    for (; slots_[i] >= 0; i = (i + 1) & mask_) {
      if (slice(offsets, pool, slots_[i]) == bytes) return id;
    }
    slots_[i] = id;
  }
  return -1;
}

int32_t BytesIndex::find(std::string_view bytes, const std::vector<uint32_t>& offsets,
                         const std::string& pool) const {
  if (slots_.empty()) return -1;
  for (size_t i = hash_bytes(bytes) & mask_; slots_[i] >= 0; i = (i + 1) & mask_) {
    if (slice(offsets, pool, slots_[i]) == bytes) return slots_[i];
  }
  return -1;
}

std::shared_ptr<const Tokenizer::Model> finish_model(std::unique_ptr<Tokenizer::Model> model,
                                                     const std::string& label) {
  Tokenizer::Model& m = *model;
  auto fail = [&](const std::string& what) { throw Error("tokenizer " + label + ": " + what); };
  const int32_t vocab_count = m.vocab_count();
  if (vocab_count <= 0) fail("empty vocab");
  if (vocab_count > MergeTable::kMaxIds) fail("vocab of " + std::to_string(vocab_count) + " ids is too large");
  if (m.merges.size() >= MergeTable::kMaxMerges) fail(std::to_string(m.merges.size()) + " merges are too many");
  for (size_t i = 1; i < m.vocab_offsets.size(); ++i) {
    if (m.vocab_offsets[i] < m.vocab_offsets[i - 1]) fail("vocab offsets are not increasing");
  }
  if (m.vocab_offsets.back() != m.vocab_pool.size()) fail("vocab offsets do not end at the pool size");
  if (int32_t dup = m.vocab_index.build(m.vocab_offsets, m.vocab_pool); dup >= 0) {
    fail("vocab id " + std::to_string(dup) + " repeats the bytes of another entry");
  }
  for (int b = 0; b < 256; ++b) {
    m.byte_ids[size_t(b)] = m.vocab_index.find(std::string(1, char(b)), m.vocab_offsets, m.vocab_pool);
    if (m.byte_ids[size_t(b)] < 0) {
      fail("vocab has no token for byte " + std::to_string(b) + " (not a byte-level BPE vocab)");
    }
  }
  for (size_t rank = 0; rank < m.merges.size(); ++rank) {
    const Merge& mg = m.merges[rank];
    auto valid = [&](int32_t id) { return id >= 0 && id < vocab_count && !m.vocab_bytes(id).empty(); };
    if (!valid(mg.left) || !valid(mg.right) || !valid(mg.merged)) {
      fail("merge " + std::to_string(rank) + " names an id outside the vocab");
    }
    std::string_view l = m.vocab_bytes(mg.left), r = m.vocab_bytes(mg.right), x = m.vocab_bytes(mg.merged);
    if (x.size() != l.size() + r.size() || x.substr(0, l.size()) != l || x.substr(l.size()) != r) {
      fail("merge " + std::to_string(rank) + " does not produce the concatenation of its parts");
    }
  }
  m.merge_table = MergeTable(m.merges, m.byte_ids);

  m.size = vocab_count;
  for (size_t i = 0; i < m.added.size(); ++i) {
    const AddedToken& t = m.added[i];
    // HF gives added tokens a vocab id or the next free one, so no id lies beyond this bound;
    // checking it also bounds what a hostile file can make us allocate.
    if (t.id < 0 || size_t(t.id) >= size_t(vocab_count) + m.added.size()) {
      fail("added token id " + std::to_string(t.id) + " out of range");
    }
    if (t.content.empty()) fail("added token " + std::to_string(t.id) + " has empty content");
    if (unicode::first_invalid_utf8(t.content) != std::string_view::npos) {
      fail("added token " + std::to_string(t.id) + " is not valid UTF-8");
    }
    m.size = std::max(m.size, t.id + 1);
  }
  m.kinds.assign(size_t(m.size), Tokenizer::Model::kNone);
  for (int32_t id = 0; id < vocab_count; ++id) {
    if (!m.vocab_bytes(id).empty()) m.kinds[size_t(id)] = Tokenizer::Model::kVocab;
  }
  std::vector<int32_t> added_at(size_t(m.size), -1);
  for (size_t i = 0; i < m.added.size(); ++i) {
    const AddedToken& t = m.added[i];
    if (added_at[size_t(t.id)] >= 0) fail("two added tokens have id " + std::to_string(t.id));
    added_at[size_t(t.id)] = int32_t(i);
    m.kinds[size_t(t.id)] = t.special ? Tokenizer::Model::kSpecial : Tokenizer::Model::kAdded;
    if (!m.added_by_content.emplace(t.content, i).second) fail("two added tokens have the same content");
  }
  // Decoded bytes per id; added tokens take precedence over a vocab entry of the same id.
  m.decode_offsets.assign(size_t(m.size) + 1, 0);
  m.decode_pool.reserve(m.vocab_pool.size());
  for (int32_t id = 0; id < m.size; ++id) {
    if (added_at[size_t(id)] >= 0) {
      m.decode_pool += added_token_decoded_bytes(m.added[size_t(added_at[size_t(id)])].content);
    } else if (id < vocab_count) {
      m.decode_pool += m.vocab_bytes(id);
    }
    m.decode_offsets[size_t(id) + 1] = uint32_t(m.decode_pool.size());
  }

  std::vector<const AddedToken*> raw, normalized;
  std::vector<std::string> raw_patterns, normalized_patterns;
  for (const AddedToken& t : m.added) {
    (t.normalized ? normalized : raw).push_back(&t);
    (t.normalized ? normalized_patterns : raw_patterns).push_back(t.content);
  }
  m.raw_matcher = AddedTokenMatcher(raw, raw_patterns);
  m.normalized_matcher = AddedTokenMatcher(normalized, normalized_patterns);
  return std::shared_ptr<const Tokenizer::Model>(std::move(model));
}

void Tokenizer::encode_append(std::string_view text, std::vector<int32_t>& ids) const {
  const Model& m = *model_;
  if (size_t bad = unicode::first_invalid_utf8(text); bad != std::string_view::npos) {
    throw Error("tokenizer: input is not valid UTF-8 (byte " + std::to_string(bad) + ")");
  }
  EncodeState st;
  if (m.raw_matcher.empty()) {
    encode_segment(m, text, st, ids);
    return;
  }
  m.raw_matcher.split(text, st.pieces);
  for (const auto& piece : st.pieces) {
    if (piece.token) {
      ids.push_back(piece.token->id);
    } else {
      encode_segment(m, text.substr(piece.begin, piece.end - piece.begin), st, ids);
    }
  }
}

std::vector<int32_t> Tokenizer::encode(std::string_view text) const {
  std::vector<int32_t> ids;
  ids.reserve(text.size() / 3 + 8);
  encode_append(text, ids);
  return ids;
}

std::string Tokenizer::decode(std::span<const int32_t> ids, bool skip_special_tokens) const {
  std::string bytes;
  for (int32_t id : ids) {
    if (!is_token(id)) throw Error("tokenizer: id " + std::to_string(id) + " is not a token");
    if (skip_special_tokens && model_->kinds[size_t(id)] == Model::kSpecial) continue;
    bytes += model_->decoded_bytes(id);
  }
  std::string text;
  text.reserve(bytes.size());
  unicode::append_lossy_utf8(text, bytes);
  return text;
}

int32_t Tokenizer::size() const { return model_->size; }

std::optional<int32_t> Tokenizer::token_id(std::string_view text) const {
  const Model& m = *model_;
  if (auto it = m.added_by_content.find(std::string(text)); it != m.added_by_content.end()) {
    return m.added[it->second].id;
  }
  auto bytes = token_text_to_bytes(text);
  if (!bytes) return std::nullopt;
  int32_t id = m.vocab_index.find(*bytes, m.vocab_offsets, m.vocab_pool);
  if (id < 0) return std::nullopt;
  return id;
}

bool Tokenizer::is_token(int32_t id) const {
  return id >= 0 && id < model_->size && model_->kinds[size_t(id)] != Model::kNone;
}

std::string Tokenizer::token_bytes(int32_t id) const {
  if (!is_token(id)) throw Error("tokenizer: id " + std::to_string(id) + " is not a token");
  return std::string(model_->decoded_bytes(id));
}

bool Tokenizer::is_added(int32_t id) const {
  return is_token(id) && model_->kinds[size_t(id)] >= Model::kAdded;
}

bool Tokenizer::is_special(int32_t id) const {
  return is_token(id) && model_->kinds[size_t(id)] == Model::kSpecial;
}

const std::vector<AddedToken>& Tokenizer::added_tokens() const { return model_->added; }

bool Tokenizer::normalizes_nfc() const { return model_->nfc; }

StreamingDecoder::StreamingDecoder(const Tokenizer& tokenizer, bool skip_special_tokens)
    : tokenizer_(tokenizer), skip_special_(skip_special_tokens) {}

std::string StreamingDecoder::push(int32_t id) {
  if (skip_special_ && tokenizer_.is_special(id)) return {};
  pending_ += tokenizer_.token_bytes(id);
  const auto* p = reinterpret_cast<const unsigned char*>(pending_.data());
  size_t n = pending_.size(), done = 0;
  while (done < n) {
    if (p[done] < 0x80) {
      ++done;
      continue;
    }
    int len = unicode::utf8_sequence(p + done, n - done);
    if (len == 0) break;  // wait for the rest of this character
    done += size_t(len > 0 ? len : -len);
  }
  std::string out;
  unicode::append_lossy_utf8(out, std::string_view(pending_).substr(0, done));
  pending_.erase(0, done);
  return out;
}

std::string StreamingDecoder::flush() {
  std::string out;
  unicode::append_lossy_utf8(out, pending_);
  pending_.clear();
  return out;
}

}  // namespace taihri::tok
