// Bin distributions of the constrained decoder on the tiny random models (both vocabularies),
// checked against softmaxes computed here from dense logits of a replay, and the confidence the
// session derives from them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "runtime/decode/constrained.h"
#include "runtime/decode/grammar.h"
#include "runtime/model/model_file.h"
#include "runtime/model/weights.h"
#include "runtime/qwen3vl/text.h"
#include "taihri/confidence.h"
#include "taihri/geometry.h"
#include "taihri/result_json.h"
#include "tiny_sessions.h"
#include "tokenizer/tokenizer.h"

namespace taihri {
namespace {

// A tiny model's decoder and grammar, driven without a Session so that its logits can be read.
struct Decoder {
  ModelFile file;
  std::unique_ptr<tok::Tokenizer> tokenizer;
  std::unique_ptr<Weights> weights;
  std::shared_ptr<const grammar::Grammar> grammar;
  std::vector<int16_t> bin_value;

  explicit Decoder(const std::string& path) : file(ModelFile::open(path)) {
    tokenizer = std::make_unique<tok::Tokenizer>(tok::Tokenizer::from_blob(file.tokenizer_section()));
    weights = std::make_unique<Weights>(file);
    grammar = grammar::Grammar::compile(
        grammar::vocabulary_from_tokenizer(*tokenizer, int32_t(file.config().text.vocab_size)));
    bin_value = grammar::bin_values(*grammar);
  }
};

const std::vector<int64_t> kPrompt = {3, 8, 21, 8, 40, 17};

RopeIndex text_rope(int64_t length) {
  RopeIndex r;
  r.length = length;
  for (int axis = 0; axis < 3; ++axis) {
    for (int64_t i = 0; i < length; ++i) r.positions.push_back(i);
  }
  return r;
}

grammar::Request three_joints(grammar::BoxMode box = grammar::BoxMode::kOn) {
  grammar::Request r;
  r.joints = {16, 18, 20};
  r.box = box;
  r.max_new_tokens = 200;
  return r;
}

ConstrainedAnswer decode(Decoder& d, BinChoice bins = BinChoice::kArgmax,
                         grammar::BoxMode box = grammar::BoxMode::kOn) {
  TextSession text(*d.weights);
  ConstrainedOptions options;
  options.request = three_joints(box);
  options.bins = bins;
  ConstrainedStats stats;
  return decode_constrained(text, d.grammar, d.bin_value, kPrompt, nullptr, text_rope(int64_t(kPrompt.size())),
                            options, stats);
}

// One choice of a replay: the allowed ids and their softmax from the dense row, in double.
struct Choice {
  std::vector<int32_t> ids;
  std::vector<double> probability;
  int bin_digits = -1;  // the grammar's position inside a spelled bin
};

std::vector<double> softmax_of(std::span<const float> row, std::span<const int32_t> ids) {
  double top = -1e300;
  for (int32_t id : ids) top = std::max(top, double(row[size_t(id)]));
  std::vector<double> p;
  double total = 0;
  for (int32_t id : ids) total += std::exp(double(row[size_t(id)]) - top);
  for (int32_t id : ids) p.push_back(std::exp(double(row[size_t(id)]) - top) / total);
  return p;
}

// Replays `tokens` one by one with dense logits; for each token, the choice it was made at
// (nullopt for a forced token).
std::vector<std::optional<Choice>> replay(Decoder& d, std::span<const int64_t> tokens) {
  TextSession text(*d.weights);
  std::vector<float> row = text.prefill(kPrompt, nullptr, text_rope(int64_t(kPrompt.size())));
  grammar::GrammarState state(d.grammar, three_joints());
  std::vector<std::optional<Choice>> out;
  for (int64_t token : tokens) {
    if (!state.forced().empty()) {
      EXPECT_EQ(state.forced()[0], token);
      out.push_back(std::nullopt);
    } else {
      Choice c;
      const grammar::Allowed allowed = state.allowed();
      c.ids.assign(allowed.ids.begin(), allowed.ids.end());
      c.probability = softmax_of(row, c.ids);
      c.bin_digits = state.bin_digits();
      out.push_back(std::move(c));
    }
    state.advance(int32_t(token));
    const std::span<const float> next = text.decode_step(token);
    row.assign(next.begin(), next.end());
  }
  return out;
}

double total(const BinDistribution& b) {
  double sum = 0;
  for (float p : b.probability) sum += p;
  return sum;
}

TEST(BinDistributions, WholeBinsAreTheSoftmaxOfTheLogits) {
  Decoder d(TAIHRI_TINY_TAIHRI_MODEL);
  const ConstrainedAnswer answer = decode(d);
  const auto choices = replay(d, answer.tokens);
  ASSERT_EQ(answer.bins.size(), 4u + 3 * 2 + 3 * 3);
  size_t next = 0;
  for (size_t t = 0; t < answer.tokens.size(); ++t) {
    const int bin = d.bin_value[size_t(answer.tokens[t])];
    if (bin < 0) continue;
    const BinDistribution& b = answer.bins.at(next++);
    EXPECT_EQ(b.chosen, bin);
    EXPECT_TRUE(b.exact);
    EXPECT_NEAR(total(b), 1.0, 1e-5);
    std::vector<double> expected(1000, 0.0);
    if (choices[t]) {
      for (size_t i = 0; i < choices[t]->ids.size(); ++i) {
        expected[size_t(d.bin_value[size_t(choices[t]->ids[i])])] = choices[t]->probability[i];
      }
    } else {
      expected[size_t(bin)] = 1;
    }
    for (int v = 0; v < 1000; ++v) ASSERT_NEAR(b.probability[size_t(v)], expected[size_t(v)], 1e-6) << t << " " << v;
  }
  EXPECT_EQ(next, answer.bins.size());
}

TEST(BinDistributions, MedianDecodingReadsTheSameDistribution) {
  Decoder d(TAIHRI_TINY_TAIHRI_MODEL);
  const ConstrainedAnswer answer = decode(d, BinChoice::kMedian);
  for (const BinDistribution& b : answer.bins) {
    double below = 0;
    for (int v = 0; v < b.chosen; ++v) below += b.probability[size_t(v)];
    EXPECT_LT(below, 0.5 + 1e-6);
    EXPECT_GE(below + b.probability[size_t(b.chosen)], 0.5 - 1e-6);
  }
}

// The probability that a spelled bin starts with `prefix` ("", "3", "31", ...) and, with
// `closed`, has no further digit.
double prefix_mass(const BinDistribution& b, const std::string& prefix, bool closed) {
  double mass = 0;
  for (int v = 0; v < 1000; ++v) {
    const std::string s = std::to_string(v);
    if (s.rfind(prefix, 0) == 0 && (!closed || s == prefix)) mass += b.probability[size_t(v)];
  }
  return mass;
}

// For each bin of a stock-vocabulary answer: the digit steps a replay saw, grouped by the first
// byte of each allowed token's text.
struct SpelledSteps {
  int value = 0;
  std::vector<std::array<double, 11>> steps;  // per digit position reached by a choice
  std::vector<int> positions;
};

std::vector<SpelledSteps> spelled_steps(Decoder& d, const ConstrainedAnswer& answer) {
  const auto choices = replay(d, answer.tokens);
  std::vector<SpelledSteps> bins;
  bool inside = false;
  for (size_t t = 0; t < answer.tokens.size(); ++t) {
    if (choices[t] && choices[t]->bin_digits >= 0 && choices[t]->bin_digits <= 2) {
      if (!inside) bins.emplace_back();
      inside = true;
      std::array<double, 11> step{};
      for (size_t i = 0; i < choices[t]->ids.size(); ++i) {
        const std::string piece = d.tokenizer->decode(std::vector<int32_t>{choices[t]->ids[i]}, false);
        const bool digit = !piece.empty() && piece[0] >= '0' && piece[0] <= '9';
        step[digit ? size_t(piece[0] - '0') : 10] += choices[t]->probability[i];
      }
      bins.back().steps.push_back(step);
      bins.back().positions.push_back(choices[t]->bin_digits);
    } else if (inside && (!choices[t] || choices[t]->bin_digits < 0)) {
      inside = false;
    }
  }
  return bins;
}

TEST(BinDistributions, SpelledBinsFollowTheDigitSoftmaxesOfTheLogits) {
  Decoder d(TAIHRI_TINY_MODEL);
  const ConstrainedAnswer answer = decode(d);
  ASSERT_EQ(answer.bins.size(), 4u + 3 * 2 + 3 * 3);
  const std::vector<SpelledSteps> steps = spelled_steps(d, answer);
  ASSERT_EQ(steps.size(), answer.bins.size());
  for (size_t k = 0; k < answer.bins.size(); ++k) {
    const BinDistribution& b = answer.bins[k];
    EXPECT_FALSE(b.exact);
    EXPECT_NEAR(total(b), 1.0, 1e-5);
    const std::string digits = std::to_string(b.chosen);
    for (size_t s = 0; s < steps[k].steps.size(); ++s) {
      const size_t position = size_t(steps[k].positions[s]);
      if (position >= digits.size() + 1 || (b.chosen == 0 && position > 0)) continue;
      const std::string prefix = digits.substr(0, position);
      const double reached = prefix_mass(b, prefix, false);
      // The recorded distribution has the replay's conditionals along the chosen path.
      for (int next = 0; next <= 9; ++next) {
        if (position == 0 && next == 0) {
          EXPECT_NEAR(prefix_mass(b, "0", true), steps[k].steps[s][0], 1e-5);
          continue;
        }
        EXPECT_NEAR(prefix_mass(b, prefix + char('0' + next), false), reached * steps[k].steps[s][size_t(next)], 1e-5)
            << k << " at " << position;
      }
      if (position > 0) {
        EXPECT_NEAR(prefix_mass(b, prefix, true), reached * steps[k].steps[s][10], 1e-5);
      }
    }
  }
}

// The exact distribution of every bin of a stock-vocabulary answer (box off: no corner rule),
// with one extra pass per prefix ("<d", "<dd"), against the recorded approximation: printed for
// docs/grammar.md.
TEST(BinDistributions, SpelledApproximationAgainstTheExactEnumeration) {
  Decoder d(TAIHRI_TINY_MODEL);
  const ConstrainedAnswer answer = decode(d, BinChoice::kArgmax, grammar::BoxMode::kOff);
  ASSERT_EQ(answer.bins.size(), 3u * 2 + 3 * 3);
  TextSession text(*d.weights);
  std::vector<float> row = text.prefill(kPrompt, nullptr, text_rope(int64_t(kPrompt.size())));
  grammar::GrammarState state(d.grammar, three_joints(grammar::BoxMode::kOff));
  std::vector<int32_t> digit_token(10);
  for (int v = 0; v < 10; ++v) digit_token[size_t(v)] = d.tokenizer->encode(std::to_string(v)).at(0);
  // The step from a state at a digit position: probabilities of the digits and of closing.
  const auto step_at = [&](grammar::GrammarState& s, std::span<const float> logits) {
    const grammar::Allowed allowed = s.allowed();
    const std::vector<double> p = softmax_of(logits, allowed.ids);
    std::array<double, 11> step{};
    for (size_t i = 0; i < p.size(); ++i) {
      const int digit = d.grammar->leading_digit(allowed.ids[i]);
      step[digit >= 0 ? size_t(digit) : 10] += p[i];
    }
    return step;
  };
  size_t bin = 0, compared = 0;
  double worst_tv = 0, tv_sum = 0, std_ratio_sum = 0;
  for (size_t t = 0; t < answer.tokens.size(); ++t) {
    if (state.bin_digits() == 0 && state.forced().empty()) {
      // Exact: P(v) = product of the true conditionals along v's own digits.
      std::vector<double> exact(1000, 0.0);
      const auto first = step_at(state, row);
      exact[0] = first[0];
      const int64_t base = text.cache_len();
      for (int d1 = 1; d1 <= 9; ++d1) {
        grammar::GrammarState s1 = state;
        s1.advance(digit_token[size_t(d1)]);
        text.truncate(base);
        const std::span<const float> l1 = text.decode_step(digit_token[size_t(d1)]);
        const std::vector<float> row1(l1.begin(), l1.end());
        const auto second = step_at(s1, row1);
        exact[size_t(d1)] = first[size_t(d1)] * second[10];
        for (int d2 = 0; d2 <= 9; ++d2) {
          if (second[size_t(d2)] == 0) continue;
          grammar::GrammarState s2 = s1;
          s2.advance(digit_token[size_t(d2)]);
          text.truncate(base + 1);
          const auto third = step_at(s2, text.decode_step(digit_token[size_t(d2)]));
          const double p2 = first[size_t(d1)] * second[size_t(d2)];
          exact[size_t(d1 * 10 + d2)] = p2 * third[10];
          for (int d3 = 0; d3 <= 9; ++d3) exact[size_t(d1 * 100 + d2 * 10 + d3)] = p2 * third[size_t(d3)];
        }
      }
      text.truncate(base);
      double sum = 0, tv = 0;
      for (double p : exact) sum += p;
      EXPECT_NEAR(sum, 1.0, 1e-9);
      const BinDistribution& approx = answer.bins.at(bin);
      BinDistribution exact_bins;
      exact_bins.chosen = approx.chosen;
      for (int v = 0; v < 1000; ++v) {
        tv += std::abs(exact[size_t(v)] - approx.probability[size_t(v)]) / 2;
        exact_bins.probability.push_back(float(exact[size_t(v)]));
      }
      // Both agree on the leading digit's distribution.
      for (int d1 = 0; d1 <= 9; ++d1) {
        EXPECT_NEAR(prefix_mass(approx, std::to_string(d1), false), prefix_mass(exact_bins, std::to_string(d1), false),
                    1e-5);
      }
      std::printf("bin %zu (chosen %d): total variation %.3f, std %.1f approximate vs %.1f exact bins, "
                  "mass_5 %.3f vs %.3f\n",
                  bin, approx.chosen, tv, bin_std(approx), bin_std(exact_bins), mass_within(approx, kMassRadius),
                  mass_within(exact_bins, kMassRadius));
      worst_tv = std::max(worst_tv, tv);
      tv_sum += tv;
      std_ratio_sum += bin_std(approx) / bin_std(exact_bins);
      ++compared;
    }
    const int before = state.bin_digits();
    state.advance(int32_t(answer.tokens[t]));
    if (before >= 0 && d.grammar->leading_digit(int32_t(answer.tokens[t])) < 0) ++bin;
    const std::span<const float> next = text.decode_step(answer.tokens[t]);
    row.assign(next.begin(), next.end());
  }
  ASSERT_GT(compared, 5u);
  std::printf("%zu bins: total variation mean %.3f, worst %.3f; approximate/exact std mean %.2f\n", compared,
              tv_sum / double(compared), worst_tv, std_ratio_sum / double(compared));
}

TEST(Confidence, SessionResultsCarryDistributionsAndJson) {
  for (Session* session : {&stock_session(), &taihri_vocab_session()}) {
    Request request = small_request();
    request.joints = {"right_shoulder", "right_elbow", "right_wrist"};
    request.options.box = BoxMode::kOff;
    const Result r = session->run(request);
    ASSERT_EQ(r.distributions.size(), 3u);
    ASSERT_EQ(r.keypoints.confidence.size(), 3u);
    for (size_t i = 0; i < 3; ++i) {
      ASSERT_TRUE(r.distributions[i].bins_2d && r.distributions[i].bins_3d);
      const JointConfidence& c = r.keypoints.confidence[i];
      EXPECT_TRUE(c.has_distributions);
      // A pixel bin of the 640x448 model input is 640 / 999 model pixels, 1.6 original ones at
      // f = 500 (scale 2); a metre bin 5 / 999 (x) and 4 / 999 (z).
      const double u_bins = c.std_px[0] / (r.geometry.crop.width / 999.0 / r.geometry.scale_x);
      EXPECT_NEAR(u_bins, bin_std((*r.distributions[i].bins_2d)[0]), 1e-6);
      EXPECT_NEAR(c.std_m[2] / (4.0 / 999), bin_std((*r.distributions[i].bins_3d)[2]), 1e-6);
      double smallest = 1;
      for (const auto& b : *r.distributions[i].bins_2d) smallest = std::min(smallest, mass_within(b, 5));
      for (const auto& b : *r.distributions[i].bins_3d) smallest = std::min(smallest, mass_within(b, 5));
      EXPECT_DOUBLE_EQ(c.mass_5, smallest);
    }
    const std::string json = result_to_json(r, ResultJsonOptions{});
    for (const char* key : {"\"confidence\"", "\"std_px\"", "\"std_m\"", "\"mass_5\"", "\"at_border\"", "\"in_frame\""}) {
      EXPECT_NE(json.find(key), std::string::npos) << key;
    }
  }
}

}  // namespace
}  // namespace taihri
