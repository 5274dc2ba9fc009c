// Unicode support of the tokenizer: code-point classes of HF's regex engine, strict and lossy
// UTF-8, and NFC with the normalization data HF tokenizers uses.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "tokenizer/unicode_tables.h"

namespace taihri::tok::unicode {

// Per-code-point flags.
enum : uint8_t {
  kLetter = 1,      // \p{L} as HF's Oniguruma matches it
  kNumber = 2,      // \p{N} likewise
  kSpace = 4,       // \s likewise (also Rust's char::is_whitespace)
  kNfcSafe = 8,     // a string of such code points is already NFC
  kWord = 16,       // \w of the Rust regex crate (single_word boundaries of added tokens)
};

inline uint8_t flags(char32_t cp) {
  return tables::kFlagBlocks[size_t(tables::kFlagIndex[cp >> 8]) * 256 + (cp & 255)];
}

// One code point of valid UTF-8 starting at p (the caller has validated the text).
struct CodePoint {
  char32_t cp;
  uint32_t len;
};
inline CodePoint decode_valid(const char* p) {
  auto b = [p](int i) { return char32_t(static_cast<unsigned char>(p[i])); };
  char32_t c = b(0);
  if (c < 0x80) return {c, 1};
  if (c < 0xE0) return {((c & 0x1F) << 6) | (b(1) & 0x3F), 2};
  if (c < 0xF0) return {((c & 0x0F) << 12) | ((b(1) & 0x3F) << 6) | (b(2) & 0x3F), 3};
  return {((c & 0x07) << 18) | ((b(1) & 0x3F) << 12) | ((b(2) & 0x3F) << 6) | (b(3) & 0x3F), 4};
}

void append_utf8(std::string& out, char32_t cp);

// Looks at the bytes [p, p + n), n >= 1. Returns the length of the code point there when it is
// valid; 0 when the bytes are a proper prefix of a valid sequence that more bytes could
// complete; -k when invalid, k being the length of the maximal subpart to replace by one
// U+FFFD (Unicode's "substitution of maximal subparts", as Rust's from_utf8_lossy does).
int utf8_sequence(const unsigned char* p, size_t n);

// Offset of the first byte that is not part of valid UTF-8, or npos.
size_t first_invalid_utf8(std::string_view s);

// Appends `bytes` to `out` with every invalid sequence (an incomplete tail included) replaced
// by U+FFFD.
void append_lossy_utf8(std::string& out, std::string_view bytes);

// True when every code point of valid UTF-8 `s` is NFC-safe, so nfc(s) == s.
bool is_nfc_quick(std::string_view s);

// NFC of valid UTF-8 `s`.
std::string nfc(std::string_view s);

}  // namespace taihri::tok::unicode
