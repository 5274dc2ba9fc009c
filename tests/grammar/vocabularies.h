// The vocabularies the grammar tests run on: the three real kinds (stock Qwen3, TAIHRI's added
// tokens, Rex-Omni's bins over the last 1,000 ordinary ids), loaded and compiled once per
// process, and small synthetic ones for exhaustive mask checks.
#pragma once

#include <memory>
#include <string>

#include "runtime/decode/grammar.h"

namespace taihri::grammar::test {

enum class Kind { kStock, kTaihri, kRex };
const char* kind_name(Kind kind);

// Qwen3-VL's lm_head width; the TAIHRI test vocabulary has more ids (152,695), so its model
// would be resized to the next multiple of 64.
inline constexpr int32_t kQwenLogits = 151936;
inline constexpr int32_t kTaihriLogits = 152704;

const Vocabulary& vocabulary(Kind kind);
const std::shared_ptr<const Grammar>& grammar(Kind kind);

// Synthetic vocabularies: every printable ASCII byte, a few dozen multi-byte tokens (some that
// cross lexeme boundaries, bins or joint choices), unrelated added and special tokens, an id
// with no token and logits wider than the vocabulary. kStock spells markers, joints and bins;
// kTaihri has them all as added tokens; kRex has only the bins as added tokens.
Vocabulary tiny_vocabulary(Kind kind);

}  // namespace taihri::grammar::test
