// Greedy generation: TAIHRI's repetition-penalty semantics, argmax ties, stop ids and budget.
#include "runtime/decode/generate.h"
#include "runtime/decode/sampling.h"

#include <gtest/gtest.h>

#include <vector>

#include "random_model.h"
#include "runtime/model/weights.h"
#include "taihri/error.h"

namespace taihri {
namespace {

TEST(RepetitionPenalty, DividesPositiveMultipliesNegativeOncePerId) {
  std::vector<float> scores = {2.0f, -2.0f, 0.0f, 3.0f, -1.0f};
  // Id 0 occurs three times and is still penalised once; ids 3 and 4 are not in the history.
  const std::vector<int64_t> history = {0, 1, 0, 2, 0};
  apply_repetition_penalty(scores, history, 1.25f);
  EXPECT_FLOAT_EQ(scores[0], 2.0f / 1.25f);
  EXPECT_FLOAT_EQ(scores[1], -2.0f * 1.25f);
  EXPECT_FLOAT_EQ(scores[2], 0.0f);
  EXPECT_FLOAT_EQ(scores[3], 3.0f);
  EXPECT_FLOAT_EQ(scores[4], -1.0f);
  const std::vector<int64_t> outside = {5};
  EXPECT_THROW(apply_repetition_penalty(scores, outside, 1.25f), Error);
}

TEST(Argmax, FirstMaximumWins) {
  const std::vector<float> scores = {1.0f, 4.0f, -2.0f, 4.0f};
  EXPECT_EQ(argmax(scores), 1);
}

TEST(GenerateGreedy, PenaltySteersTheChoiceAndStopsOnStopIds) {
  const ModelConfig config = test::tiny_config();
  const ModelFile file = test::random_model(config, 41);
  const Weights weights(file);
  TextSession session(weights);
  const std::vector<int64_t> prompt = {3, 8, 21, 8};
  RopeIndex rope;
  rope.length = 4;
  for (int64_t axis = 0; axis < 3; ++axis) {
    for (int64_t i = 0; i < 4; ++i) rope.positions.push_back(i);
  }
  const std::vector<float> logits = session.prefill(prompt, nullptr, rope);

  GenerateOptions plain;
  plain.max_new_tokens = 12;
  const Generation g = generate_greedy(session, prompt, logits, plain);
  ASSERT_EQ(g.tokens.size(), size_t(12));
  EXPECT_FALSE(g.stopped);
  EXPECT_EQ(session.cache_len(), 4 + 11);
  // Each token is the argmax of the raw logits of its step.
  session.truncate(4);
  std::vector<float> step = logits;
  for (size_t s = 0; s < g.tokens.size(); ++s) {
    ASSERT_EQ(g.tokens[s], argmax(step)) << s;
    const std::span<const float> next = session.decode_step(g.tokens[s]);
    step.assign(next.begin(), next.end());
  }

  // With a strong penalty each step is the argmax of the penalised row (prompt ids included).
  session.truncate(4);
  GenerateOptions penalised = plain;
  penalised.repetition_penalty = 3.0;
  const Generation p = generate_greedy(session, prompt, logits, penalised);
  session.truncate(4);
  std::vector<int64_t> history = prompt;
  step = logits;
  for (size_t s = 0; s < p.tokens.size(); ++s) {
    std::vector<float> processed = step;
    apply_repetition_penalty(processed, history, 3.0f);
    ASSERT_EQ(p.tokens[s], argmax(processed)) << s;
    history.push_back(p.tokens[s]);
    const std::span<const float> next = session.decode_step(p.tokens[s]);
    step.assign(next.begin(), next.end());
  }

  // A stop id ends generation and is kept as the last token.
  session.truncate(4);
  GenerateOptions stopping = plain;
  stopping.stop_ids = {g.tokens[2]};
  const Generation s = generate_greedy(session, prompt, logits, stopping);
  EXPECT_TRUE(s.stopped);
  ASSERT_LE(s.tokens.size(), size_t(3));
  EXPECT_EQ(s.tokens.back(), g.tokens[2]);
}

}  // namespace
}  // namespace taihri
