#include "tokenizer/unicode.h"

#include <algorithm>
#include <vector>

namespace taihri::tok::unicode {
namespace {

constexpr char32_t kHangulSBase = 0xAC00, kHangulLBase = 0x1100, kHangulVBase = 0x1161,
                   kHangulTBase = 0x11A7;
constexpr char32_t kHangulLCount = 19, kHangulVCount = 21, kHangulTCount = 28;
constexpr char32_t kHangulNCount = kHangulVCount * kHangulTCount;
constexpr char32_t kHangulSCount = kHangulLCount * kHangulNCount;

uint8_t combining_class(char32_t cp) {
  return tables::kCccBlocks[size_t(tables::kCccIndex[cp >> 8]) * 256 + (cp & 255)];
}

void decompose(char32_t cp, std::vector<char32_t>& out) {
  if (cp >= kHangulSBase && cp < kHangulSBase + kHangulSCount) {
    char32_t s = cp - kHangulSBase;
    out.push_back(kHangulLBase + s / kHangulNCount);
    out.push_back(kHangulVBase + (s % kHangulNCount) / kHangulTCount);
    if (s % kHangulTCount != 0) out.push_back(kHangulTBase + s % kHangulTCount);
    return;
  }
  const char32_t* begin = tables::kDecompCodePoints;
  const char32_t* end = begin + tables::kDecompCount;
  const char32_t* it = std::lower_bound(begin, end, cp);
  if (it == end || *it != cp) {
    out.push_back(cp);
    return;
  }
  uint32_t span = tables::kDecompSpans[it - begin];
  const char32_t* pool = tables::kDecompPool + (span >> 8);
  out.insert(out.end(), pool, pool + (span & 255));
}

// The primary composite of (a, b), or 0.
char32_t compose(char32_t a, char32_t b) {
  if (a >= kHangulLBase && a < kHangulLBase + kHangulLCount && b >= kHangulVBase &&
      b < kHangulVBase + kHangulVCount) {
    return kHangulSBase + ((a - kHangulLBase) * kHangulVCount + (b - kHangulVBase)) * kHangulTCount;
  }
  if (a >= kHangulSBase && a < kHangulSBase + kHangulSCount && (a - kHangulSBase) % kHangulTCount == 0 &&
      b > kHangulTBase && b < kHangulTBase + kHangulTCount) {
    return a + (b - kHangulTBase);
  }
  uint64_t key = uint64_t(a) << 21 | b;
  const uint64_t* begin = tables::kCompPairs;
  const uint64_t* end = begin + tables::kCompCount;
  const uint64_t* it = std::lower_bound(begin, end, key);
  return it != end && *it == key ? tables::kCompResults[it - begin] : 0;
}

}  // namespace

void append_utf8(std::string& out, char32_t cp) {
  if (cp < 0x80) {
    out += char(cp);
  } else if (cp < 0x800) {
    out += char(0xC0 | (cp >> 6));
    out += char(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += char(0xE0 | (cp >> 12));
    out += char(0x80 | ((cp >> 6) & 0x3F));
    out += char(0x80 | (cp & 0x3F));
  } else {
    out += char(0xF0 | (cp >> 18));
    out += char(0x80 | ((cp >> 12) & 0x3F));
    out += char(0x80 | ((cp >> 6) & 0x3F));
    out += char(0x80 | (cp & 0x3F));
  }
}

int utf8_sequence(const unsigned char* p, size_t n) {
  unsigned char c = p[0];
  if (c < 0x80) return 1;
  int need;
  unsigned char lo = 0x80, hi = 0xBF;  // allowed range of the second byte
  if (c >= 0xC2 && c <= 0xDF) {
    need = 2;
  } else if (c >= 0xE0 && c <= 0xEF) {
    need = 3;
    if (c == 0xE0) lo = 0xA0;  // overlong
    if (c == 0xED) hi = 0x9F;  // surrogates
  } else if (c >= 0xF0 && c <= 0xF4) {
    need = 4;
    if (c == 0xF0) lo = 0x90;  // overlong
    if (c == 0xF4) hi = 0x8F;  // above U+10FFFF
  } else {
    return -1;
  }
  for (int i = 1; i < need; ++i) {
    if (size_t(i) >= n) return 0;
    unsigned char b = p[i];
    bool ok = i == 1 ? (b >= lo && b <= hi) : (b >= 0x80 && b <= 0xBF);
    if (!ok) return -i;
  }
  return need;
}

size_t first_invalid_utf8(std::string_view s) {
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  size_t i = 0, n = s.size();
  while (i < n) {
    if (p[i] < 0x80) {
      ++i;
      continue;
    }
    int len = utf8_sequence(p + i, n - i);
    if (len <= 0) return i;
    i += size_t(len);
  }
  return std::string_view::npos;
}

void append_lossy_utf8(std::string& out, std::string_view bytes) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  size_t i = 0, n = bytes.size();
  while (i < n) {
    size_t run = i;
    while (run < n && p[run] < 0x80) ++run;
    out.append(bytes.data() + i, run - i);
    i = run;
    if (i == n) break;
    int len = utf8_sequence(p + i, n - i);
    if (len > 0) {
      out.append(bytes.data() + i, size_t(len));
      i += size_t(len);
    } else {
      out += "\xEF\xBF\xBD";
      // An incomplete tail is one maximal subpart: everything left.
      i += len == 0 ? n - i : size_t(-len);
    }
  }
}

bool is_nfc_quick(std::string_view s) {
  size_t i = 0;
  while (i < s.size()) {
    if (static_cast<unsigned char>(s[i]) < 0x80) {
      ++i;
      continue;
    }
    CodePoint c = decode_valid(s.data() + i);
    if (!(flags(c.cp) & kNfcSafe)) return false;
    i += c.len;
  }
  return true;
}

namespace {

// The full algorithm on one stretch of text: decompose, reorder marks, compose.
void nfc_stretch(std::string_view s, std::string& result) {
  std::vector<char32_t> chars;
  chars.reserve(s.size());
  for (size_t i = 0; i < s.size();) {
    CodePoint c = decode_valid(s.data() + i);
    decompose(c.cp, chars);
    i += c.len;
  }
  // Canonical ordering: stable sort of every run of non-starters by combining class.
  for (size_t i = 0; i < chars.size();) {
    if (combining_class(chars[i]) == 0) {
      ++i;
      continue;
    }
    size_t j = i;
    while (j < chars.size() && combining_class(chars[j]) != 0) ++j;
    std::stable_sort(chars.begin() + ptrdiff_t(i), chars.begin() + ptrdiff_t(j),
                     [](char32_t a, char32_t b) { return combining_class(a) < combining_class(b); });
    i = j;
  }
  // Canonical composition: a character combines with the last starter unless something
  // between them has a combining class of 0 or not below its own (it is then blocked).
  std::vector<char32_t> out;
  out.reserve(chars.size());
  size_t starter = SIZE_MAX;
  uint8_t last_class = 0;
  for (char32_t c : chars) {
    uint8_t cls = combining_class(c);
    if (starter != SIZE_MAX) {
      bool adjacent = out.size() == starter + 1;
      if (adjacent || last_class < cls) {
        if (char32_t composite = compose(out[starter], c)) {
          out[starter] = composite;
          continue;
        }
      }
    }
    if (cls == 0) starter = out.size();
    last_class = cls;
    out.push_back(c);
  }
  for (char32_t c : out) append_utf8(result, c);
}

}  // namespace

std::string nfc(std::string_view s) {
  // A safe code point never combines with what precedes it, so the text splits before each one
  // into stretches that normalize independently: only stretches holding an unsafe code point
  // (from the safe one before it up to the next safe one) need the full algorithm.
  std::string result;
  result.reserve(s.size() + 8);
  size_t copied = 0;      // s[0, copied) is in result
  size_t last_safe = 0;   // start of the latest safe code point
  size_t i = 0;
  while (i < s.size()) {
    CodePoint c = static_cast<unsigned char>(s[i]) < 0x80 ? CodePoint{char32_t(s[i]), 1} : decode_valid(s.data() + i);
    if (flags(c.cp) & kNfcSafe) {
      last_safe = i;
      i += c.len;
      continue;
    }
    size_t begin = std::max(last_safe, copied), end = i + c.len;
    while (end < s.size()) {
      CodePoint d = decode_valid(s.data() + end);
      if (flags(d.cp) & kNfcSafe) break;
      end += d.len;
    }
    result.append(s.data() + copied, begin - copied);
    nfc_stretch(s.substr(begin, end - begin), result);
    copied = i = end;
  }
  result.append(s.data() + copied, s.size() - copied);
  return result;
}

}  // namespace taihri::tok::unicode
