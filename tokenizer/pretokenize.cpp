#include "tokenizer/pretokenize.h"

#include "tokenizer/unicode.h"

namespace taihri::tok {
namespace {

struct Char {
  char32_t cp;
  uint32_t len;
  uint8_t flags;
};

inline Char char_at(std::string_view s, size_t i) {
  unicode::CodePoint c = unicode::decode_valid(s.data() + i);
  return {c.cp, c.len, unicode::flags(c.cp)};
}

inline bool is_other(const Char& c) {
  return !(c.flags & (unicode::kLetter | unicode::kNumber | unicode::kSpace));
}

inline bool is_newline(char32_t cp) { return cp == '\r' || cp == '\n'; }

// Length of a contraction suffix (s, t, re, ve, m, ll, d; case-insensitive with Unicode case
// folding, under which U+017F LONG S is an s) at `pos`, just after an apostrophe; 0 if none.
size_t contraction_len(std::string_view s, size_t pos) {
  if (pos >= s.size()) return 0;
  auto lower = [&](size_t i) -> char {
    if (i >= s.size()) return 0;
    char c = s[i];
    return (c >= 'A' && c <= 'Z') ? char(c - 'A' + 'a') : c;
  };
  char c = lower(pos);
  if (c == 's' || c == 't' || c == 'm' || c == 'd') return 1;
  if (s.compare(pos, 2, "\xC5\xBF") == 0) return 2;
  char d = lower(pos + 1);
  if ((c == 'r' && d == 'e') || (c == 'v' && d == 'e') || (c == 'l' && d == 'l')) return 2;
  return 0;
}

size_t letters_end(std::string_view s, size_t i) {
  while (i < s.size()) {
    Char c = char_at(s, i);
    if (!(c.flags & unicode::kLetter)) break;
    i += c.len;
  }
  return i;
}

}  // namespace

size_t qwen2_piece_end(std::string_view s, size_t pos) {
  const size_t n = s.size();
  Char c = char_at(s, pos);
  size_t after = pos + c.len;

  // (?i:'s|'t|'re|'ve|'m|'ll|'d)
  if (c.cp == '\'') {
    if (size_t k = contraction_len(s, after)) return after + k;
  }
  // [^\r\n\p{L}\p{N}]?\p{L}+
  if (c.flags & unicode::kLetter) return letters_end(s, after);
  if (!(c.flags & unicode::kNumber) && !is_newline(c.cp) && after < n &&
      (char_at(s, after).flags & unicode::kLetter)) {
    return letters_end(s, after);
  }
  // \p{N}
  if (c.flags & unicode::kNumber) return after;
  // ' ?[^\s\p{L}\p{N}]+[\r\n]*'
  size_t others = pos;
  if (c.cp == ' ' && after < n && is_other(char_at(s, after))) others = after;
  if (others != pos || is_other(c)) {
    size_t i = others;
    while (i < n) {
      Char d = char_at(s, i);
      if (!is_other(d)) break;
      i += d.len;
    }
    while (i < n && is_newline(char32_t(s[i]))) ++i;
    return i;
  }
  // Only whitespace is left. The run of it decides the remaining alternatives.
  size_t end = pos, last_start = pos, newline_end = 0;
  size_t count = 0;
  while (end < n) {
    Char d = char_at(s, end);
    if (!(d.flags & unicode::kSpace)) break;
    last_start = end;
    end += d.len;
    ++count;
    if (is_newline(d.cp)) newline_end = end;
  }
  // \s*[\r\n]+ : the greedy \s* backs off to the last newline of the run.
  if (newline_end != 0) return newline_end;
  // \s+(?!\S) : all of the run at the end of the text, else all but its last character.
  if (end == n) return end;
  if (count >= 2) return last_start;
  // \s+
  return end;
}

}  // namespace taihri::tok
