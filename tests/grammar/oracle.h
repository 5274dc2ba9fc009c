// The tests' own view of a TAIHRI answer, written independently of runtime/grammar: a
// backtracking matcher that says whether a token sequence is a prefix of some valid canonical
// answer, and a checker of finished answers that first reads them the way TAIHRI's parser does
// (regular expressions over the decoded text) and then applies the stricter rules.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "runtime/decode/grammar.h"

namespace taihri::grammar::test {

// `open` + inner + `close`, built by appends (GCC 12 warns falsely on `"<" + std::to_string(n)`).
std::string wrapped(std::string_view open, std::string_view inner, std::string_view close);

// One unit of decoded output: a byte of an ordinary token, or a whole added token.
struct Unit {
  bool added = false;
  char byte = 0;
  std::string content;  // added token's content
};

// Units of a token sequence; nullopt when an id is not a token of the vocabulary.
std::optional<std::vector<Unit>> units_of(const Vocabulary& v, const std::vector<int32_t>& ids);

// True when `units` can be extended to a valid answer for `request` (a finished answer counts).
// `atomic` holds the lexemes that are added tokens in this vocabulary: those must appear as
// that token, every other lexeme as ordinary bytes.
bool is_valid_prefix(const std::vector<Unit>& units, const Request& request,
                     const std::set<std::string>& atomic, const std::string& end_token);

// A finished answer as read back.
struct Answer {
  std::optional<std::array<int, 4>> box;
  std::vector<int> joints2;
  std::vector<std::array<int, 2>> bins2;
  std::vector<int> joints3;
  std::vector<std::array<int, 3>> bins3;
};

// Reads `text` the way TAIHRI's parser.py does (loose), then checks the strict rules: the text is
// exactly the canonical spelling of what was read and ends with `end_token`; joints valid, each
// once, the same joints in the same order in 3D; bins 0..999; x0 <= x1, y0 <= y1; the request's
// joint set, order and box mode. Returns the answer or an error message.
struct Checked {
  std::optional<Answer> answer;
  std::string error;
};
Checked check_answer(const std::string& text, const Request& request, const std::string& end_token);

// Lexemes of the language that are added tokens of `v`.
std::set<std::string> atomic_lexemes(const Vocabulary& v, const std::string& end_token);

}  // namespace taihri::grammar::test
