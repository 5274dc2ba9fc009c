// Constrained decoding of TAIHRI answers (docs/grammar.md): the output language of
// ../shared/spec/taihri.md §4 in its canonical spelling, as a byte/added-token automaton compiled
// against one vocabulary into per-state token transitions, so that a decode step costs a lookup
// of the allowed ids instead of a pass over the 151,936 logits.
//
// Canonical text (one space between items, ", " between bins, box optional):
//   <|box_start|><x0><y0><x1><y1><|box_end|> <|kpt2d_start|> <|name|> <x>, <y> ... <|kpt2d_end|>
//   <|kpt3d_start|> <|name|> <x>, <y>, <z> ... <|kpt3d_end|><|im_end|>   (one line in the output)
// A lexeme whose whole text is an added token of the vocabulary (`<|box_start|>`, `<261>` in
// the TAIHRI vocabulary, ...) may only be written as that token, because the tokenizer never
// spells an added token's content with ordinary tokens; every other lexeme is spelled with
// ordinary tokens, which may cross lexeme boundaries (`>,` or ` <|`).
//
// One Grammar per vocabulary serves every request: the request (which joints, order, box, token
// budget) only changes the run-time context that filters a handful of transitions.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "taihri/keypoints.h"

namespace taihri::tok {
class Tokenizer;
}

namespace taihri::grammar {

// The 22 SMPL joints of include/taihri/keypoints.h (index = joint id).
using ::taihri::kJointCount;
using ::taihri::kJointNames;

enum class TokenKind : uint8_t { kUndefined, kOrdinary, kAdded, kSpecial };

// What the grammar needs to know of a vocabulary. Ids at or beyond bytes.size() and ids of kind
// kUndefined are never allowed; neither is any added or special token that is not a lexeme.
struct Vocabulary {
  int32_t logits_width = 0;          // width of one logits row (the model's vocab_size)
  std::vector<std::string> bytes;    // per id: the bytes the token decodes to (added: content)
  std::vector<TokenKind> kinds;      // per id, same length as bytes
  // Canonical ids of plain text (used to spell forced text the way the tokenizer would).
  std::function<std::vector<int32_t>(std::string_view)> encode;
};

// The view of a loaded tokenizer; `logits_width` must be at least tokenizer.size().
Vocabulary vocabulary_from_tokenizer(const tok::Tokenizer& tokenizer, int32_t logits_width);

enum class BoxMode : uint8_t { kOff, kOn, kOptional };

struct Request {
  // Requested joints (SMPL indices, each once). Empty: free mode, the model writes 1..22 joints
  // of its choice.
  std::vector<int> joints;
  bool any_order = false;  // requested joints in any order instead of the given one
  BoxMode box = BoxMode::kOptional;
  // Budget of new tokens (forced tokens and the end token included); the answer always closes
  // within it.
  int64_t max_new_tokens = 2048;
};

// The ids allowed next, ascending. `dense` says the set is large enough that computing every
// lm_head row and masking is cheaper than computing only these rows.
struct Allowed {
  std::span<const int32_t> ids;
  bool dense = false;
};

// Sizes of the compiled tables, for docs/grammar.md and the session log.
struct GrammarStats {
  int64_t states = 0;
  int64_t token_edges = 0;       // (state, token) transitions
  int64_t constrained_edges = 0;  // of those, edges whose acceptance depends on the request
  int64_t table_bytes = 0;        // memory of the run-time tables
};

class GrammarState;
struct Event;

class Grammar {
 public:
  // Compiles the language against `vocabulary`. Throws taihri::Error when the end token is not
  // a single added token, when only some of <0>..<999> are added tokens, when a byte the
  // language spells has no single-byte ordinary token, or when the vocabulary is wider than
  // the logits.
  static std::shared_ptr<const Grammar> compile(const Vocabulary& vocabulary,
                                                std::string_view end_token = "<|im_end|>");
  ~Grammar();

  const GrammarStats& stats() const;
  int32_t end_token() const;
  int32_t logits_width() const;
  // The digit an ordinary token's text starts with (0..9), or -1; id < logits_width(). Inside a
  // digit-spelled bin it tells a digit from the closing '>'.
  int leading_digit(int32_t id) const;
  // Token id of an added token that is a lexeme of the language (e.g. "<|kpt2d_start|>"), or
  // nullopt when the lexeme is spelled with ordinary tokens in this vocabulary.
  std::optional<int32_t> atomic_token(std::string_view lexeme) const;

  struct Tables;

 private:
  friend class GrammarState;
  explicit Grammar(std::unique_ptr<Tables> tables);
  std::unique_ptr<Tables> tables_;
};

// One answer being decoded. Not thread-safe; one per request.
class GrammarState {
 public:
  // Throws taihri::Error for an unknown or repeated joint, or when max_new_tokens cannot hold
  // the shortest valid answer (shortest_answer() says how many it needs).
  GrammarState(std::shared_ptr<const Grammar> grammar, const Request& request);

  // Ids the model may emit next; never empty. Valid until the next advance.
  Allowed allowed();
  // Appends one token; throws taihri::Error when it is not allowed.
  void advance(int32_t id);
  // The tokens the grammar decides alone from here (jump-forward), spelled as the tokenizer
  // would spell the forced text; stops before a token a longer vocabulary token could replace.
  // Empty when the next token is a real choice. Valid until the next advance.
  std::span<const int32_t> forced();

  bool finished() const;          // the end token has been emitted
  // Inside a digit-spelled bin (after its '<'): how many digits it has so far (0..3); -1
  // elsewhere, and always in a vocabulary with whole-bin tokens.
  int bin_digits() const;
  int64_t tokens_used() const;
  int64_t tokens_left() const;
  // Tokens of the shortest valid completion from here (0 once finished).
  int64_t shortest_completion() const;
  int64_t shortest_answer() const { return shortest_answer_; }
  // The joints written in the 2D section so far, in order.
  std::vector<int> joints_written() const;

  struct Context {
    uint32_t used = 0;           // joint bits written in 2D
    uint8_t count2 = 0;          // 2D entries
    uint8_t count3 = 0;          // 3D entries
    std::array<uint8_t, kJointCount> order{};  // 2D joints in order
    std::array<int16_t, 4> box{};  // closed box bins
    int16_t bin_value = 0;       // digits of the open box bin
    int8_t bin_digits = 0;
  };

 private:
  uint32_t available(int section, const Context& context) const;
  bool apply_events(Context& context, const Event* events, uint32_t count) const;
  int64_t estimate(int32_t state, const Context& context) const;
  int64_t rest2(const Context& context) const;
  int64_t rest3(const Context& context) const;
  int64_t box_rest(int32_t state, const Context& context) const;
  bool budget_tight() const;

  std::shared_ptr<const Grammar> grammar_;
  const Grammar::Tables* t_ = nullptr;
  uint32_t requested_ = 0;      // bits of requested joints (free mode: 0)
  std::vector<uint8_t> order_;  // requested joints in the given order
  bool any_order_ = false;
  BoxMode box_ = BoxMode::kOptional;
  int64_t budget_ = 0;
  int64_t used_ = 0;
  int64_t shortest_answer_ = 0;
  int32_t state_ = 0;
  Context context_;
  std::vector<int32_t> scratch_;
  std::vector<int32_t> forced_;
  bool forced_valid_ = false;
};

// Sets every logit whose id is not in `allowed` (ascending) to -infinity.
void mask_logits(std::span<float> logits, std::span<const int32_t> allowed);
// The allowed id with the largest logit in a full row (first one on ties, as torch.argmax over
// the masked row).
int32_t argmax_allowed(std::span<const float> logits, std::span<const int32_t> allowed);
// The same when only the allowed rows were computed: values[i] is the logit of ids[i].
int32_t argmax_sparse(std::span<const float> values, std::span<const int32_t> ids);

// Per id of the grammar's vocabulary (logits_width entries): the value N of the whole-bin added
// token <N>, or -1. All -1 where the vocabulary spells bins with ordinary digit tokens.
std::vector<int16_t> bin_values(const Grammar& grammar);

}  // namespace taihri::grammar
