#include "runtime/decode/sampling.h"

#include <algorithm>
#include <string>
#include <unordered_set>

#include "taihri/error.h"

namespace taihri {

void apply_repetition_penalty(std::span<float> scores, std::span<const int64_t> history,
                              float penalty) {
  std::unordered_set<int64_t> seen;
  for (int64_t id : history) {
    if (id < 0 || id >= int64_t(scores.size())) {
      throw Error("token id " + std::to_string(id) + " is outside the " +
                  std::to_string(scores.size()) + " scores");
    }
    if (!seen.insert(id).second) continue;
    scores[size_t(id)] = penalised_logit(scores[size_t(id)], penalty);
  }
}

int64_t argmax(std::span<const float> scores) {
  if (scores.empty()) throw Error("argmax of an empty score row");
  return int64_t(std::max_element(scores.begin(), scores.end()) - scores.begin());
}

}  // namespace taihri
