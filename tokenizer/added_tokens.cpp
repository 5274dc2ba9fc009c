#include "tokenizer/added_tokens.h"

#include <algorithm>

#include "tokenizer/unicode.h"

namespace taihri::tok {
namespace {

// Last code point of s[0, end) (valid UTF-8, end > 0).
char32_t last_code_point(std::string_view s, size_t end) {
  size_t i = end - 1;
  while (i > 0 && (static_cast<unsigned char>(s[i]) & 0xC0) == 0x80) --i;
  return unicode::decode_valid(s.data() + i).cp;
}

bool is_word(char32_t cp) { return unicode::flags(cp) & unicode::kWord; }
bool is_space(char32_t cp) { return unicode::flags(cp) & unicode::kSpace; }

}  // namespace

AddedTokenMatcher::AddedTokenMatcher(const std::vector<const AddedToken*>& tokens,
                                     const std::vector<std::string>& patterns)
    : tokens_(tokens) {
  nodes_.emplace_back();
  for (size_t t = 0; t < patterns.size(); ++t) {
    const std::string& p = patterns[t];
    if (p.empty()) continue;
    first_byte_[static_cast<unsigned char>(p[0])] = true;
    int32_t node = 0;
    for (unsigned char b : p) {
      auto& children = nodes_[size_t(node)].children;
      auto it = std::lower_bound(children.begin(), children.end(), b,
                                 [](const auto& c, unsigned char v) { return c.first < v; });
      if (it != children.end() && it->first == b) {
        node = it->second;
      } else {
        int32_t next = int32_t(nodes_.size());
        children.insert(it, {b, next});
        nodes_.emplace_back();
        node = next;
      }
    }
    // The same pattern twice: the first token keeps it.
    if (nodes_[size_t(node)].token < 0) nodes_[size_t(node)].token = int32_t(t);
  }
}

size_t AddedTokenMatcher::longest_at(std::string_view text, size_t pos, int32_t* token) const {
  size_t best = 0;
  int32_t node = 0;
  for (size_t i = pos; i < text.size(); ++i) {
    const auto& children = nodes_[size_t(node)].children;
    unsigned char b = static_cast<unsigned char>(text[i]);
    auto it = std::lower_bound(children.begin(), children.end(), b,
                               [](const auto& c, unsigned char v) { return c.first < v; });
    if (it == children.end() || it->first != b) break;
    node = it->second;
    if (nodes_[size_t(node)].token >= 0) {
      best = i + 1 - pos;
      *token = nodes_[size_t(node)].token;
    }
  }
  return best;
}

void AddedTokenMatcher::split(std::string_view text, std::vector<Piece>& out) const {
  size_t start_offset = 0;  // end of the last piece emitted
  size_t pos = 0;
  while (pos < text.size()) {
    if (!first_byte_[static_cast<unsigned char>(text[pos])]) {
      ++pos;
      continue;
    }
    int32_t t = -1;
    size_t len = longest_at(text, pos, &t);
    if (len == 0) {
      ++pos;
      continue;
    }
    size_t start = pos, stop = pos + len;
    // Matching resumes after this match even when the rules below discard it.
    pos = stop;
    const AddedToken* token = tokens_[size_t(t)];
    if (token->single_word) {
      bool word_before = start > 0 && is_word(last_code_point(text, start));
      bool word_after = stop < text.size() && is_word(unicode::decode_valid(text.data() + stop).cp);
      if (word_before || word_after) continue;
    }
    if (token->lstrip) {
      size_t s = start;
      while (s > 0 && is_space(last_code_point(text, s))) {
        size_t i = s - 1;
        while (i > 0 && (static_cast<unsigned char>(text[i]) & 0xC0) == 0x80) --i;
        s = i;
      }
      // Whitespace an earlier piece already took stays with it.
      start = std::max(s, start_offset);
    }
    if (token->rstrip) {
      while (stop < text.size()) {
        unicode::CodePoint c = unicode::decode_valid(text.data() + stop);
        if (!is_space(c.cp)) break;
        stop += c.len;
      }
    }
    if (start_offset < start) out.push_back({start_offset, start, nullptr});
    out.push_back({start, stop, token});
    start_offset = stop;
  }
  if (start_offset < text.size()) out.push_back({start_offset, text.size(), nullptr});
}

}  // namespace taihri::tok
