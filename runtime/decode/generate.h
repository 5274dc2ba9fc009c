// Greedy free-text decoding over a TextSession, with TAIHRI's repetition penalty, stop ids and a
// token budget.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "runtime/qwen3vl/text.h"

namespace taihri {

struct GenerateOptions {
  int64_t max_new_tokens = 2048;
  double repetition_penalty = 1.0;  // 1.0 disables it
  std::vector<int64_t> stop_ids;    // generation ends after emitting one of these
};

struct Generation {
  std::vector<int64_t> tokens;  // new tokens, the stop token included when one was produced
  bool stopped = false;         // true when a stop id ended it, false when the budget did
};

// Greedy loop: `logits` are the raw logits of the last prompt position produced by the session's
// prefill of `prompt_ids`; each step penalises, takes the argmax and feeds it back with
// decode_step. The session's cache grows by the tokens fed.
Generation generate_greedy(TextSession& session, std::span<const int64_t> prompt_ids,
                           std::vector<float> logits, const GenerateOptions& options);

}  // namespace taihri
