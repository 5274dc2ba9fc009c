// Splitting text on added tokens the way HF's AddedVocabulary does: leftmost-longest
// non-overlapping matches of the token contents, then the single_word, lstrip and rstrip rules.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace taihri::tok {

struct AddedToken {
  int32_t id = 0;
  std::string content;
  bool special = false;
  bool lstrip = false;       // absorb the whitespace before it
  bool rstrip = false;       // absorb the whitespace after it
  bool single_word = false;  // match only where it is not inside a word
  bool normalized = false;   // match against the normalized text instead of the raw one
};

class AddedTokenMatcher {
 public:
  // `patterns[i]` is the text matched for `tokens[i]` (its content, normalized when the token
  // is). Empty patterns never match.
  AddedTokenMatcher(const std::vector<const AddedToken*>& tokens, const std::vector<std::string>& patterns);
  AddedTokenMatcher() = default;

  bool empty() const { return tokens_.empty(); }

  struct Piece {
    size_t begin, end;
    const AddedToken* token;  // null for text between tokens
  };
  // Splits `text` (valid UTF-8) into pieces; appends them to `out` in order.
  void split(std::string_view text, std::vector<Piece>& out) const;

 private:
  struct Node {
    int32_t token = -1;  // index into tokens_ of the pattern ending here
    std::vector<std::pair<unsigned char, int32_t>> children;  // sorted by byte
  };
  // Length of the longest pattern at text[pos], its token through `token`; 0 if none.
  size_t longest_at(std::string_view text, size_t pos, int32_t* token) const;

  std::vector<const AddedToken*> tokens_;
  std::vector<Node> nodes_;
  bool first_byte_[256] = {};
};

}  // namespace taihri::tok
