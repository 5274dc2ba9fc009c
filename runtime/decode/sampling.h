// Choosing the next token from a row of logits: TAIHRI's repetition penalty (transformers'
// RepetitionPenaltyLogitsProcessor) and the greedy argmax. The free-text and the
// grammar-constrained decoders both choose through these, so they penalise identically.
#pragma once

#include <cstdint>
#include <span>

namespace taihri {

// RepetitionPenaltyLogitsProcessor on one score of an id already in the sequence:
// torch.where(score < 0, score * penalty, score / penalty).
inline float penalised_logit(float score, float penalty) {
  return score < 0.0f ? score * penalty : score / penalty;
}

// Every distinct id of `history` (the whole sequence so far, prompt and image pads included)
// gets penalised_logit; each id once, however often it occurs. Throws taihri::Error on an id
// outside the scores.
void apply_repetition_penalty(std::span<float> scores, std::span<const int64_t> history,
                              float penalty);

// Index of the first maximum (torch.argmax).
int64_t argmax(std::span<const float> scores);

}  // namespace taihri
