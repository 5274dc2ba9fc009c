#include "tokenizer/byte_level.h"

#include "tokenizer/unicode.h"

namespace taihri::tok {
namespace {

struct Alphabet {
  std::array<char32_t, 256> to_cp{};
  std::array<int16_t, 324> to_byte{};  // every mapped code point is below 324

  Alphabet() {
    to_byte.fill(-1);
    // Printable Latin-1 bytes keep their own code point; the others are shifted to 256 + n in
    // byte order, the mapping GPT-2 introduced and Qwen inherited.
    int shifted = 0;
    for (int b = 0; b < 256; ++b) {
      bool printable = (b >= 0x21 && b <= 0x7E) || (b >= 0xA1 && b <= 0xAC) || (b >= 0xAE && b <= 0xFF);
      char32_t cp = printable ? char32_t(b) : char32_t(256 + shifted++);
      to_cp[b] = cp;
      to_byte[cp] = int16_t(b);
    }
  }
};

const Alphabet& alphabet() {
  static const Alphabet a;
  return a;
}

}  // namespace

char32_t byte_to_codepoint(uint8_t b) { return alphabet().to_cp[b]; }

std::optional<uint8_t> codepoint_to_byte(char32_t cp) {
  if (cp >= alphabet().to_byte.size()) return std::nullopt;
  int16_t b = alphabet().to_byte[cp];
  if (b < 0) return std::nullopt;
  return uint8_t(b);
}

std::string bytes_to_token_text(std::string_view bytes) {
  std::string out;
  out.reserve(bytes.size() * 2);
  for (unsigned char c : bytes) unicode::append_utf8(out, byte_to_codepoint(c));
  return out;
}

std::optional<std::string> token_text_to_bytes(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  size_t i = 0;
  while (i < text.size()) {
    unsigned char c = static_cast<unsigned char>(text[i]);
    char32_t cp;
    size_t len;
    if (c < 0x80) {
      cp = c, len = 1;
    } else if ((c & 0xE0) == 0xC0) {
      cp = c & 0x1F, len = 2;
    } else if ((c & 0xF0) == 0xE0) {
      cp = c & 0x0F, len = 3;
    } else {
      return std::nullopt;
    }
    if (i + len > text.size()) return std::nullopt;
    for (size_t k = 1; k < len; ++k) {
      unsigned char cc = static_cast<unsigned char>(text[i + k]);
      if ((cc & 0xC0) != 0x80) return std::nullopt;
      cp = (cp << 6) | (cc & 0x3F);
    }
    auto b = codepoint_to_byte(cp);
    if (!b) return std::nullopt;
    out += char(*b);
    i += len;
  }
  return out;
}

}  // namespace taihri::tok
