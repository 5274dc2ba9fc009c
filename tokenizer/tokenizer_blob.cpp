// The tokenizer's binary form inside .taihri files. Little-endian, 4-byte aligned:
//   header (32 bytes): magic "TAIHRTOK", u32 version, u32 flags (1: NFC, 2: ignore_merges),
//                      u64 total size, u64 checksum of all other bytes
//   u32 vocab id count V, u32 offsets[V + 1], vocab bytes (padded to 4)
//   u32 merge count M, M x {u32 left, u32 right, u32 merged} in rank order
//   u32 added count A, A x {u32 id, u32 flags (1 special, 2 lstrip, 4 rstrip, 8 single_word,
//                           16 normalized), u32 length, content (padded to 4)}
// Loading copies the arrays and rebuilds the hash tables; it never trusts a size or an id
// before checking it.
#include <cstring>

#include "taihri/error.h"
#include "tokenizer/model.h"
#include "tokenizer/tokenizer.h"

namespace taihri::tok {
namespace {

constexpr char kMagic[8] = {'T', 'A', 'I', 'H', 'R', 'T', 'O', 'K'};
constexpr uint32_t kVersion = 1;
constexpr size_t kHeaderSize = 32;
constexpr size_t kSizeOffset = 16, kChecksumOffset = 24;
constexpr uint32_t kFlagNfc = 1, kFlagIgnoreMerges = 2;
constexpr uint32_t kAddedSpecial = 1, kAddedLstrip = 2, kAddedRstrip = 4, kAddedSingleWord = 8,
                   kAddedNormalized = 16;

}  // namespace

// Multiply-xor over 64-bit words of the blob, its checksum field excluded: each step is a
// bijection of the state, so any change confined to one word always changes the result.
uint64_t blob_checksum(std::span<const uint8_t> blob) {
  uint64_t h = 0x243F6A8885A308D3ull ^ blob.size();
  auto mix = [&h](uint64_t w) {
    h = (h ^ w) * 0x9E3779B97F4A7C15ull;
    h ^= h >> 29;
  };
  size_t i = 0;
  for (; i + 8 <= blob.size(); i += 8) {
    if (i == kChecksumOffset) continue;
    uint64_t w;
    std::memcpy(&w, blob.data() + i, 8);
    mix(w);
  }
  uint64_t tail = 0;
  for (size_t k = 0; i + k < blob.size(); ++k) tail |= uint64_t(blob[i + k]) << (8 * k);
  mix(tail);
  return h ^ (h >> 32);
}

namespace {

class Writer {
 public:
  void u32(uint32_t v) {
    for (int i = 0; i < 4; ++i) out.push_back(uint8_t(v >> (8 * i)));
  }
  void u64(uint64_t v) {
    for (int i = 0; i < 8; ++i) out.push_back(uint8_t(v >> (8 * i)));
  }
  void bytes(std::string_view s) {
    out.insert(out.end(), s.begin(), s.end());
    while (out.size() % 4) out.push_back(0);
  }
  std::vector<uint8_t> out;
};

class Reader {
 public:
  explicit Reader(std::span<const uint8_t> data) : data_(data) {}

  [[noreturn]] static void fail(const std::string& what) { throw Error("tokenizer blob: " + what); }

  void need(size_t n, const char* what) const {
    if (n > data_.size() - pos_) fail(std::string("truncated while reading ") + what);
  }
  uint32_t u32(const char* what) {
    need(4, what);
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t(data_[pos_ + size_t(i)]) << (8 * i);
    pos_ += 4;
    return v;
  }
  uint64_t u64(const char* what) {
    uint64_t lo = u32(what);
    return lo | uint64_t(u32(what)) << 32;
  }
  // A count of items of `item_size` bytes each that must fit in what is left.
  uint32_t count(size_t item_size, const char* what) {
    uint32_t n = u32(what);
    if (uint64_t(n) * item_size > data_.size() - pos_) fail(std::string("count of ") + what + " exceeds the blob");
    return n;
  }
  std::string_view bytes(size_t n, const char* what) {
    need(n, what);
    std::string_view s(reinterpret_cast<const char*>(data_.data() + pos_), n);
    pos_ += n;
    size_t pad = (4 - n % 4) % 4;
    need(pad, what);
    pos_ += pad;
    return s;
  }
  void skip(size_t n) { pos_ += n; }
  bool at_end() const { return pos_ == data_.size(); }

 private:
  std::span<const uint8_t> data_;
  size_t pos_ = 0;
};

}  // namespace

std::vector<uint8_t> Tokenizer::to_blob() const {
  const Model& m = *model_;
  Writer w;
  w.out.insert(w.out.end(), kMagic, kMagic + 8);
  w.u32(kVersion);
  w.u32((m.nfc ? kFlagNfc : 0) | (m.ignore_merges ? kFlagIgnoreMerges : 0));
  w.u64(0);  // total size, patched below
  w.u64(0);  // checksum, patched below
  w.u32(uint32_t(m.vocab_count()));
  for (uint32_t o : m.vocab_offsets) w.u32(o);
  w.bytes(m.vocab_pool);
  w.u32(uint32_t(m.merges.size()));
  for (const Merge& mg : m.merges) {
    w.u32(uint32_t(mg.left));
    w.u32(uint32_t(mg.right));
    w.u32(uint32_t(mg.merged));
  }
  w.u32(uint32_t(m.added.size()));
  for (const AddedToken& t : m.added) {
    w.u32(uint32_t(t.id));
    w.u32((t.special ? kAddedSpecial : 0) | (t.lstrip ? kAddedLstrip : 0) | (t.rstrip ? kAddedRstrip : 0) |
          (t.single_word ? kAddedSingleWord : 0) | (t.normalized ? kAddedNormalized : 0));
    w.u32(uint32_t(t.content.size()));
    w.bytes(t.content);
  }
  std::vector<uint8_t>& out = w.out;
  uint64_t size = out.size();
  for (int i = 0; i < 8; ++i) out[kSizeOffset + size_t(i)] = uint8_t(size >> (8 * i));
  uint64_t sum = blob_checksum(out);
  for (int i = 0; i < 8; ++i) out[kChecksumOffset + size_t(i)] = uint8_t(sum >> (8 * i));
  return out;
}

Tokenizer Tokenizer::from_blob(std::span<const uint8_t> blob) {
  if (blob.size() < kHeaderSize) Reader::fail("shorter than its header");
  if (std::memcmp(blob.data(), kMagic, 8) != 0) Reader::fail("bad magic (not a taihri tokenizer)");
  Reader r(blob);
  r.skip(8);
  uint32_t version = r.u32("version");
  if (version != kVersion) {
    Reader::fail("version " + std::to_string(version) + " is not supported (expected " + std::to_string(kVersion) + ")");
  }
  uint32_t flags = r.u32("flags");
  if (flags & ~(kFlagNfc | kFlagIgnoreMerges)) Reader::fail("unknown flags");
  uint64_t size = r.u64("size");
  if (size != blob.size()) {
    Reader::fail("size field says " + std::to_string(size) + " bytes, got " + std::to_string(blob.size()));
  }
  uint64_t sum = r.u64("checksum");
  if (sum != blob_checksum(blob)) Reader::fail("checksum mismatch (corrupt data)");

  auto m = std::make_unique<Model>();
  m->nfc = flags & kFlagNfc;
  m->ignore_merges = flags & kFlagIgnoreMerges;
  uint32_t vocab = r.count(4, "vocab offsets");
  m->vocab_offsets.resize(size_t(vocab) + 1);
  for (uint32_t& o : m->vocab_offsets) o = r.u32("vocab offsets");
  for (size_t i = 1; i < m->vocab_offsets.size(); ++i) {
    if (m->vocab_offsets[i] < m->vocab_offsets[i - 1]) Reader::fail("vocab offsets are not increasing");
  }
  m->vocab_pool = std::string(r.bytes(m->vocab_offsets.back(), "vocab bytes"));
  uint32_t merges = r.count(12, "merges");
  m->merges.resize(merges);
  for (Merge& mg : m->merges) {
    mg.left = int32_t(r.u32("merges"));
    mg.right = int32_t(r.u32("merges"));
    mg.merged = int32_t(r.u32("merges"));
  }
  uint32_t added = r.count(12, "added tokens");
  m->added.resize(added);
  for (AddedToken& t : m->added) {
    t.id = int32_t(r.u32("added token"));
    uint32_t f = r.u32("added token");
    if (f & ~uint32_t(31)) Reader::fail("unknown added-token flags");
    t.special = f & kAddedSpecial;
    t.lstrip = f & kAddedLstrip;
    t.rstrip = f & kAddedRstrip;
    t.single_word = f & kAddedSingleWord;
    t.normalized = f & kAddedNormalized;
    uint32_t len = r.u32("added token");
    t.content = std::string(r.bytes(len, "added token content"));
  }
  if (!r.at_end()) Reader::fail("trailing bytes after the added tokens");
  return Tokenizer(finish_model(std::move(m), "blob"));
}

}  // namespace taihri::tok
