#include "runtime/decode/bin_distribution.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "taihri/error.h"
#include "taihri/geometry.h"

namespace taihri {

std::vector<float> whole_bin_softmax(std::span<const float> scores, std::span<const int32_t> ids,
                                     std::span<const int16_t> bin_value) {
  if (ids.empty() || scores.size() != ids.size()) throw Error("whole_bin_softmax: bad sizes");
  const float top = *std::max_element(scores.begin(), scores.end());
  std::vector<double> weight(ids.size());
  double total = 0;
  for (size_t i = 0; i < ids.size(); ++i) {
    const int32_t id = ids[i];
    if (id < 0 || size_t(id) >= bin_value.size() || bin_value[size_t(id)] < 0) {
      throw Error("whole_bin_softmax: id " + std::to_string(id) + " is not a bin token");
    }
    weight[i] = std::exp(double(scores[i]) - top);
    total += weight[i];
  }
  std::vector<float> probability(size_t(kBinCount), 0.0f);
  for (size_t i = 0; i < ids.size(); ++i) probability[size_t(bin_value[size_t(ids[i])])] = float(weight[i] / total);
  return probability;
}

int median_of(std::span<const float> probability) {
  if (probability.empty()) throw Error("median_of: no bins");
  double total = 0;
  for (float p : probability) total += p;
  double cumulative = 0;
  for (size_t b = 0; b < probability.size(); ++b) {
    cumulative += probability[b];
    if (cumulative >= 0.5 * total) return int(b);
  }
  return int(probability.size()) - 1;
}

namespace {

DigitStep certain(size_t option) {
  DigitStep s{};
  s[option] = 1;
  return s;
}

DigitStep uniform_step() {
  DigitStep s;
  s.fill(1.0 / 11);
  return s;
}

}  // namespace

BinDistribution spelled_bin_distribution(const SpelledBin& bin) {
  if (bin.value < 0 || bin.value >= kBinCount || bin.digits < 1 || bin.digits > 3) {
    throw Error("spelled_bin_distribution: bin " + std::to_string(bin.value) + " of " +
                std::to_string(bin.digits) + " digits");
  }
  const std::string digits = std::to_string(bin.value);
  const auto digit = [&](size_t k) { return size_t(digits[k] - '0'); };
  // Each position's step: observed, else what the chosen path did there (a forced digit or
  // close), else borrowed.
  const DigitStep first = bin.steps[0].value_or(certain(digit(0)));
  DigitStep second, third;
  if (bin.value == 0) {
    second = third = uniform_step();
  } else {
    second = bin.steps[1].value_or(certain(digits.size() > 1 ? digit(1) : kCloseBin));
    third = bin.steps[2].value_or(digits.size() > 2   ? certain(digit(2))
                                  : digits.size() > 1 ? certain(kCloseBin)
                                                      : second);
  }
  std::vector<double> p(size_t(kBinCount), 0.0);
  p[0] = first[0];
  for (int d1 = 1; d1 <= 9; ++d1) {
    const double p1 = first[size_t(d1)];
    p[size_t(d1)] += p1 * second[kCloseBin];
    for (int d2 = 0; d2 <= 9; ++d2) {
      const double p2 = p1 * second[size_t(d2)];
      p[size_t(d1 * 10 + d2)] += p2 * third[kCloseBin];
      for (int d3 = 0; d3 <= 9; ++d3) p[size_t(d1 * 100 + d2 * 10 + d3)] += p2 * third[size_t(d3)];
    }
  }
  double total = 0;
  for (double v : p) total += v;
  BinDistribution out;
  out.chosen = bin.value;
  out.exact = false;
  out.probability.resize(size_t(kBinCount));
  for (size_t b = 0; b < p.size(); ++b) out.probability[b] = float(p[b] / total);
  return out;
}

BinDistributionRecorder::BinDistributionRecorder(const grammar::Grammar& grammar, std::span<const int16_t> bin_value)
    : grammar_(grammar), bin_value_(bin_value) {}

const std::vector<float>* BinDistributionRecorder::choice(const grammar::GrammarState& state,
                                                          std::span<const float> scores,
                                                          std::span<const int32_t> ids) {
  const bool all_bins = std::all_of(ids.begin(), ids.end(), [&](int32_t id) { return bin_value_[size_t(id)] >= 0; });
  if (all_bins) {
    chosen_bins_ = whole_bin_softmax(scores, ids, bin_value_);
    has_chosen_bins_ = true;
    return &chosen_bins_;
  }
  const int position = state.bin_digits();
  if (position < 0 || position > 2) return nullptr;
  const float top = *std::max_element(scores.begin(), scores.end());
  DigitStep step{};
  double total = 0;
  for (size_t i = 0; i < ids.size(); ++i) {
    const int d = grammar_.leading_digit(ids[i]);
    const double w = std::exp(double(scores[i]) - top);
    step[d >= 0 ? size_t(d) : kCloseBin] += w;
    total += w;
  }
  for (double& s : step) s /= total;
  spelled_.steps[size_t(position)] = step;
  return nullptr;
}

void BinDistributionRecorder::appended(int32_t id, int digits_before, int digits_after) {
  if (bin_value_[size_t(id)] >= 0) {
    BinDistribution d;
    d.chosen = bin_value_[size_t(id)];
    if (has_chosen_bins_) {
      d.probability = std::move(chosen_bins_);
    } else {
      // A bin the grammar forced (a box's far corner pinned at 999) is certain.
      d.probability.assign(size_t(kBinCount), 0.0f);
      d.probability[size_t(d.chosen)] = 1;
    }
    has_chosen_bins_ = false;
    written_.push_back(std::move(d));
    return;
  }
  // Digit-spelled bins: Qwen3's pre-tokenizer splits digits one by one, so a token inside a bin is
  // one digit or the closing '>' (with whatever follows it).
  bool opens = digits_before < 0 && digits_after >= 0;
  if (digits_before >= 0) {
    const int d = grammar_.leading_digit(id);
    if (d >= 0) {
      spelled_.value = spelled_.value * 10 + d;
      ++spelled_.digits;
    } else {
      written_.push_back(spelled_bin_distribution(spelled_));
      opens = digits_after >= 0;
    }
  }
  if (opens) spelled_ = SpelledBin{};
}

}  // namespace taihri
