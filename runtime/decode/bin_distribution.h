// The distribution over bins 0..999 of every coordinate a constrained answer writes, from the
// scores its choices are made from (docs/grammar.md, "Bin distributions"), and the median bin
// decoding reads from the same distribution.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "runtime/decode/grammar.h"
#include "taihri/confidence.h"

namespace taihri {

// softmax(scores) over whole-bin ids (scores[i] belongs to ids[i]), indexed by bin value: 1,000
// entries, 0 where a bin is not allowed. Throws taihri::Error when an id is no bin token of
// `bin_value` (grammar::bin_values) or the sizes differ.
std::vector<float> whole_bin_softmax(std::span<const float> scores, std::span<const int32_t> ids,
                                     std::span<const int16_t> bin_value);
// The first bin, in value order, at which the cumulative probability reaches one half. Unlike
// the argmax it stays inside the body of a spread distribution when a sharp mode sits elsewhere
// (a clipped border bin).
int median_of(std::span<const float> probability);

// At one position of a digit-spelled bin: the probability of each next digit (0..9) and of
// closing the bin (index 10).
using DigitStep = std::array<double, 11>;
inline constexpr size_t kCloseBin = 10;

// A digit-spelled bin's value and the steps observed at its positions (after 0, 1 and 2 digits;
// nullopt where the grammar forced the position).
struct SpelledBin {
  int value = 0;
  int digits = 0;
  std::array<std::optional<DigitStep>, 3> steps;
};
// Without extra passes only the chosen path's conditionals are known: P(d1 d2 d3) = P(d1) ·
// P(d2 | d1*) · P(d3 | d1* d2*) (and closing likewise), each branch borrowing the chosen one's
// shape; an unobserved position borrows the step before it, and after a written 0 (no digit after
// it) the other branches are uniform over their continuations.
BinDistribution spelled_bin_distribution(const SpelledBin& bin);

// Follows one answer through the constrained decoder: sees the scores of each choice and every
// appended token, and keeps one BinDistribution per written bin, in writing order.
class BinDistributionRecorder {
 public:
  BinDistributionRecorder(const grammar::Grammar& grammar, std::span<const int16_t> bin_value);

  // At a choice made from `scores` over `ids` in `state`: returns the bins' distribution when
  // every id is a whole-bin token (for the median), else nullptr.
  const std::vector<float>* choice(const grammar::GrammarState& state, std::span<const float> scores,
                                   std::span<const int32_t> ids);
  // After every appended token (chosen or forced); `digits_before` is state.bin_digits() before
  // the token, `digits_after` after it.
  void appended(int32_t id, int digits_before, int digits_after);

  std::vector<BinDistribution> take() { return std::move(written_); }

 private:
  const grammar::Grammar& grammar_;
  std::span<const int16_t> bin_value_;
  std::vector<float> chosen_bins_;  // the last whole-bin choice's distribution
  bool has_chosen_bins_ = false;
  SpelledBin spelled_;
  std::vector<double> exp_;
  std::vector<BinDistribution> written_;
};

}  // namespace taihri
