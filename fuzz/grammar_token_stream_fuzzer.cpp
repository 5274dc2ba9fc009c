// Arbitrary token-id streams fed to the TAIHRI grammar on the tests' small vocabularies (spelled,
// atomic and bin-only markers). Whatever the grammar accepts must be a prefix of a valid answer by
// the tests' independent oracle (tests/grammar/oracle.h), what it offers in allowed() must be what
// advance() accepts, and a finished answer must pass the oracle's strict check.
#include <fuzzer/FuzzedDataProvider.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "grammar/oracle.h"
#include "grammar/vocabularies.h"
#include "runtime/decode/grammar.h"
#include "taihri/error.h"

namespace {

using namespace taihri::grammar;

const std::string kEnd = "<|im_end|>";

struct Compiled {
  Vocabulary vocabulary;
  std::shared_ptr<const Grammar> grammar;
  std::set<std::string> atomic;
};

const Compiled& compiled(test::Kind kind) {
  static const std::array<Compiled, 3> all = [] {
    std::array<Compiled, 3> out;
    for (test::Kind k : {test::Kind::kStock, test::Kind::kTaihri, test::Kind::kRex}) {
      Compiled& c = out[size_t(k)];
      c.vocabulary = test::tiny_vocabulary(k);
      c.grammar = Grammar::compile(c.vocabulary, kEnd);
      c.atomic = test::atomic_lexemes(c.vocabulary, kEnd);
    }
    return out;
  }();
  return all[size_t(kind)];
}

// At most this many tokens per input: the oracle re-reads the whole prefix at every step.
constexpr int kMaxSteps = 96;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzedDataProvider input(data, size);
  const Compiled& c = compiled(test::Kind(input.ConsumeIntegralInRange(0, 2)));
  const Vocabulary& v = c.vocabulary;
  Request request;
  request.box = BoxMode(input.ConsumeIntegralInRange(0, 2));
  request.any_order = input.ConsumeBool();
  request.max_new_tokens = input.ConsumeIntegralInRange(1, 400);
  const int requested = input.ConsumeIntegralInRange(0, 4);
  for (int i = 0; i < requested; ++i) request.joints.push_back(input.ConsumeIntegralInRange(0, 23));

  std::unique_ptr<GrammarState> state;
  try {
    state = std::make_unique<GrammarState>(c.grammar, request);
  } catch (const taihri::Error&) {
    return 0;  // an unknown or repeated joint, or a budget below the shortest answer
  }
  std::vector<int32_t> accepted;
  for (int step = 0; step < kMaxSteps && !state->finished() && input.remaining_bytes() > 0; ++step) {
    const Allowed allowed = state->allowed();
    if (allowed.ids.empty()) std::abort();
    // Mostly an offered id, so that streams get deep into the answer; otherwise any id at all.
    int32_t id = 0;
    if (input.ConsumeBool()) {
      id = allowed.ids[input.ConsumeIntegralInRange<size_t>(0, allowed.ids.size() - 1)];
    } else {
      id = input.ConsumeIntegralInRange<int32_t>(-2, v.logits_width + 2);
    }
    const bool offered = std::binary_search(allowed.ids.begin(), allowed.ids.end(), id);
    try {
      state->advance(id);
    } catch (const taihri::Error&) {
      if (offered) std::abort();
      continue;
    }
    if (!offered) std::abort();
    accepted.push_back(id);
    const auto units = test::units_of(v, accepted);
    if (!units || !test::is_valid_prefix(*units, request, c.atomic, kEnd)) std::abort();
    if (state->tokens_used() > request.max_new_tokens) std::abort();
  }
  if (state->finished()) {
    std::string text;
    for (int32_t id : accepted) text += v.bytes[size_t(id)];
    if (!test::check_answer(text, request, kEnd).answer) std::abort();
  }
  return 0;
}
