// Property test: random logit streams (10,000 per vocabulary kind and request mode with
// TAIHRI_GRAMMAR_STREAMS=10000, 2,000 by default). Each stream
// decodes greedily under the grammar (random logits make argmax a uniform pick among the allowed
// ids), half of them with jump-forward, half with a budget a few tokens above the shortest
// answer; every answer must pass the independent checker of oracle.h and close within budget.
//
// Random logits are drawn only for the allowed ids: argmax over the masked 151,936-wide row
// depends on nothing else. The first steps of one stream in 250 draw the whole row instead
// and check that masking it and picking from the allowed ids agree.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <random>

#include "oracle.h"
#include "vocabularies.h"

namespace taihri::grammar::test {
namespace {

const std::string kEnd = "<|im_end|>";

// 10,000 streams per vocabulary kind and mode take about 40 s of CPU for all twelve, so the
// default run does 2,000 and TAIHRI_GRAMMAR_STREAMS=10000 runs the full count.
int streams() {
  const char* env = std::getenv("TAIHRI_GRAMMAR_STREAMS");
  return env ? std::max(1, std::atoi(env)) : 2000;
}

struct Mode {
  const char* name;
  Request request;
};

std::vector<Mode> modes() {
  Request free_any;
  Request ordered;
  ordered.joints = {16, 18, 20};
  ordered.box = BoxMode::kOff;
  Request any_order;
  any_order.joints = {16, 17, 18, 19, 20, 21};
  any_order.any_order = true;
  any_order.box = BoxMode::kOn;
  Request free_box;
  free_box.box = BoxMode::kOn;
  return {{"free_box_optional", free_any},
          {"ordered3_box_off", ordered},
          {"any_order6_box_on", any_order},
          {"free_box_on", free_box}};
}

struct Totals {
  int64_t streams = 0, tokens = 0, sampled = 0, forced_runs = 0, full_rows = 0;
};

class Property : public ::testing::TestWithParam<std::tuple<Kind, int>> {};

TEST_P(Property, RandomStreamsGiveValidAnswers) {
  const Kind kind = std::get<0>(GetParam());
  const Mode mode = modes()[size_t(std::get<1>(GetParam()))];
  const Vocabulary& v = vocabulary(kind);
  const auto& g = grammar(kind);
  const std::set<std::string> atomic = atomic_lexemes(v, kEnd);
  const int64_t shortest = GrammarState(g, mode.request).shortest_answer();
  std::mt19937 rng(uint32_t(1234 + 17 * int(kind) + std::get<1>(GetParam())));
  // Logits from a xorshift generator: uniform in [0, 1), cheap enough for whole rows.
  uint64_t bits = 0x9e3779b97f4a7c15ull ^ rng();
  const auto logit = [&bits] {
    bits ^= bits << 13;
    bits ^= bits >> 7;
    bits ^= bits << 17;
    return float(bits >> 40) * (1.0f / 16777216.0f);
  };
  std::vector<float> values, row;
  Totals totals, jump_totals;
  int failures = 0;
  std::string first_failure;
  const auto fail = [&](const std::string& what) {
    if (failures++ == 0) first_failure = what;
  };
  const int count = streams();
  for (int stream = 0; stream < count; ++stream) {
    Request request = mode.request;
    const bool jump = stream % 2 == 0;
    const bool tight = (stream / 2) % 2 == 0;
    const bool full_row_stream = stream % 250 == 7;
    request.max_new_tokens = tight ? shortest + int64_t(rng() % 24) : 4096;
    GrammarState state(g, request);
    std::vector<int32_t> out;
    int64_t sampled = 0, runs = 0;
    while (!state.finished() && int64_t(out.size()) <= request.max_new_tokens) {
      if (jump) {
        const std::vector<int32_t> forced(state.forced().begin(), state.forced().end());
        if (!forced.empty()) {
          ++runs;
          for (int32_t id : forced) {
            const Allowed allowed = state.allowed();
            if (!std::binary_search(allowed.ids.begin(), allowed.ids.end(), id)) {
              fail("forced token " + std::to_string(id) + " is not allowed");
            }
            state.advance(id);
            out.push_back(id);
          }
          continue;
        }
      }
      const Allowed allowed = state.allowed();
      int32_t pick;
      if (full_row_stream && sampled < 8) {
        row.resize(size_t(v.logits_width));
        for (float& x : row) x = logit();
        pick = argmax_allowed(row, allowed.ids);
        mask_logits(row, allowed.ids);
        const int32_t dense = int32_t(std::max_element(row.begin(), row.end()) - row.begin());
        if (dense != pick) fail("masked full row picks " + std::to_string(dense));
        ++totals.full_rows;
      } else {
        values.resize(allowed.ids.size());
        for (float& x : values) x = logit();
        pick = argmax_sparse(values, allowed.ids);
      }
      state.advance(pick);
      out.push_back(pick);
      ++sampled;
    }
    if (!state.finished() || int64_t(out.size()) > request.max_new_tokens) {
      fail("stream " + std::to_string(stream) + " did not close within " +
           std::to_string(request.max_new_tokens) + " tokens");
      continue;
    }
    // The text as TAIHRI's parser would see it, and no spelled run that hides an added token.
    std::string text, run;
    for (int32_t id : out) {
      text += v.bytes[size_t(id)];
      if (v.kinds[size_t(id)] == TokenKind::kOrdinary) {
        run += v.bytes[size_t(id)];
        continue;
      }
      for (const std::string& lexeme : atomic) {
        if (run.find(lexeme) != std::string::npos) fail("spelled " + lexeme + " in " + text);
      }
      run.clear();
    }
    const Checked checked = check_answer(text, request, kEnd);
    if (!checked.answer) fail(checked.error);
    Totals& t = jump ? jump_totals : totals;
    ++t.streams;
    t.tokens += int64_t(out.size());
    t.sampled += sampled;
    t.forced_runs += runs;
  }
  EXPECT_EQ(failures, 0) << first_failure;
  EXPECT_EQ(totals.streams + jump_totals.streams, count);
  // A forward pass per sampled token; each forced run rides along with the pass before it.
  const double plain = double(totals.tokens) / double(totals.streams);
  const double passes = double(jump_totals.sampled) / double(jump_totals.streams);
  const double jump_tokens = double(jump_totals.tokens) / double(jump_totals.streams);
  std::printf("%s/%s: %d streams, %.1f tokens per answer without jump-forward, %.1f tokens and "
              "%.1f forward passes per answer with it (%.0f%% fewer passes), %lld full rows\n",
              kind_name(kind), mode.name, count, plain, jump_tokens, passes,
              100.0 * (1.0 - passes / jump_tokens), (long long)totals.full_rows);
  EXPECT_LT(passes, 0.7 * jump_tokens);
}

INSTANTIATE_TEST_SUITE_P(
    KindsAndModes, Property,
    ::testing::Combine(::testing::Values(Kind::kStock, Kind::kTaihri, Kind::kRex), ::testing::Range(0, 4)),
    [](const auto& info) {
      return std::string(kind_name(std::get<0>(info.param))) + "_" + modes()[size_t(std::get<1>(info.param))].name;
    });

}  // namespace
}  // namespace taihri::grammar::test
