#include "runtime/decode/generate.h"

#include <algorithm>
#include <string>

#include "runtime/decode/sampling.h"
#include "taihri/error.h"

namespace taihri {

Generation generate_greedy(TextSession& session, std::span<const int64_t> prompt_ids,
                           std::vector<float> logits, const GenerateOptions& options) {
  if (int64_t(logits.size()) != session.vocab_size()) {
    throw Error("generate_greedy needs one row of " + std::to_string(session.vocab_size()) +
                " logits");
  }
  if (options.repetition_penalty <= 0.0) throw Error("repetition_penalty must be positive");
  const float penalty = float(options.repetition_penalty);
  std::vector<int64_t> history(prompt_ids.begin(), prompt_ids.end());
  Generation result;
  for (int64_t step = 0; step < options.max_new_tokens; ++step) {
    if (penalty != 1.0f) apply_repetition_penalty(logits, history, penalty);
    const int64_t token = argmax(logits);
    result.tokens.push_back(token);
    history.push_back(token);
    if (std::find(options.stop_ids.begin(), options.stop_ids.end(), token) !=
        options.stop_ids.end()) {
      result.stopped = true;
      break;
    }
    if (step + 1 < options.max_new_tokens) {
      const std::span<const float> next = session.decode_step(token);
      logits.assign(next.begin(), next.end());
    }
  }
  return result;
}

}  // namespace taihri
