#include "runtime/decode/constrained.h"

#include <algorithm>
#include <chrono>
#include <unordered_set>

#include "runtime/decode/bin_distribution.h"
#include "runtime/decode/sampling.h"
#include "taihri/error.h"

namespace taihri {

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// The positions of `prompt` (the ids from cache index `first`) followed by `extra` text tokens
// (one position each, on all three axes).
RopeIndex extended_rope(const RopeIndex& prompt, int64_t first, int64_t extra) {
  RopeIndex r;
  r.length = prompt.length + extra;
  r.rope_delta = prompt.rope_delta;
  r.positions.resize(size_t(3 * r.length));
  for (int axis = 0; axis < 3; ++axis) {
    std::copy_n(prompt.positions.begin() + axis * prompt.length, prompt.length,
                r.positions.begin() + axis * r.length);
    for (int64_t i = 0; i < extra; ++i) {
      r.positions[size_t(axis * r.length + prompt.length + i)] = first + prompt.length + i + prompt.rope_delta;
    }
  }
  return r;
}

}  // namespace

// Each pass already knows the set the next choice is made from, so with sparse_logits its lm_head
// computes only those rows; a sampled token and the forced run after it go through the decoder
// together.
ConstrainedAnswer decode_constrained(TextSession& text, std::shared_ptr<const grammar::Grammar> grammar,
                                     std::span<const int16_t> bin_value, std::span<const int64_t> prompt,
                                     const VisionFeatures* image, const RopeIndex& uncached_rope,
                                     const ConstrainedOptions& options, ConstrainedStats& stats) {
  const int64_t cached = text.cache_len();
  if (cached >= int64_t(prompt.size())) throw Error("the cache already holds the whole prompt");
  const std::span<const int64_t> uncached = prompt.subspan(size_t(cached));
  BinDistributionRecorder recorder(*grammar, bin_value);
  grammar::GrammarState state(std::move(grammar), options.request);
  const float penalty = options.repetition_penalty;
  std::unordered_set<int64_t> seen(prompt.begin(), prompt.end());
  std::vector<int64_t> out;
  const int64_t delta = uncached_rope.rope_delta;
  // Runs tokens through the decoder; the logits of the last one are then those of `allowed`
  // (index i holds allowed.ids[i]), or the whole vocabulary.
  std::span<const float> logits;
  bool sparse = false;
  auto pass = [&](std::span<const int64_t> tokens, const VisionFeatures* img, const RopeIndex& r,
                  const grammar::Allowed& allowed) {
    TextSession::LogitRequest want;
    sparse = options.sparse_logits && !allowed.dense;
    if (sparse) want.only_ids = allowed.ids;
    stats.sparse_heads += sparse;
    logits = text.run(tokens, img, r, want);
  };
  auto feed = [&](std::span<const int64_t> tokens, const grammar::Allowed& allowed) {
    RopeIndex r;
    r.length = int64_t(tokens.size());
    r.rope_delta = delta;
    r.positions.resize(size_t(3 * r.length));
    for (int64_t i = 0; i < r.length; ++i) {
      int64_t p = text.cache_len() + i + delta;
      for (int axis = 0; axis < 3; ++axis) r.positions[size_t(axis * r.length + i)] = p;
    }
    ++stats.forward_passes;
    pass(tokens, nullptr, r, allowed);
  };
  // Tokens appended since the last forward pass.
  std::vector<int64_t> pending;
  std::vector<float> scores;
  auto append = [&](int32_t id) {
    const int digits_before = state.bin_digits();
    state.advance(id);
    recorder.appended(id, digits_before, state.bin_digits());
    out.push_back(id);
    seen.insert(id);
    pending.push_back(id);
  };
  // Token-by-token feeding (no jump-forward): each pass but the last only needs the logit of the
  // forced token after it.
  std::vector<int32_t> next_forced(1);
  auto feed_one_by_one = [&](const grammar::Allowed& allowed) {
    for (size_t i = 0; i + 1 < pending.size(); ++i) {
      next_forced[0] = int32_t(pending[i + 1]);
      feed(std::span(&pending[i], 1), {next_forced, false});
    }
    feed(std::span(&pending.back(), 1), allowed);
  };
  auto t_prefill = Clock::now();
  bool prefilled = false;
  auto t_decode = Clock::now();
  while (!state.finished()) {
    std::vector<int32_t> forced(state.forced().begin(), state.forced().end());
    for (int32_t id : forced) append(id);
    if (state.finished()) break;
    const grammar::Allowed allowed = state.allowed();
    if (!prefilled) {
      if (pending.empty()) {
        pass(uncached, image, uncached_rope, allowed);
      } else if (options.jump_forward) {
        // The prompt and the tokens forced before the first choice in one pass.
        std::vector<int64_t> first(uncached.begin(), uncached.end());
        first.insert(first.end(), pending.begin(), pending.end());
        pass(first, image, extended_rope(uncached_rope, cached, int64_t(pending.size())), allowed);
      } else {
        next_forced[0] = int32_t(pending[0]);
        pass(uncached, image, uncached_rope, {next_forced, false});
        feed_one_by_one(allowed);
      }
      pending.clear();
      prefilled = true;
      stats.prefill_ms = ms_since(t_prefill);
      t_decode = Clock::now();
    } else if (!pending.empty()) {
      if (options.jump_forward) feed(pending, allowed);
      else feed_one_by_one(allowed);
      pending.clear();
    }
    scores.resize(allowed.ids.size());
    for (size_t i = 0; i < allowed.ids.size(); ++i) {
      const int32_t id = allowed.ids[i];
      float s = logits[sparse ? i : size_t(id)];
      if (penalty != 1.0f && seen.count(id)) s = penalised_logit(s, penalty);
      scores[i] = s;
    }
    const std::vector<float>* bins = recorder.choice(state, scores, allowed.ids);
    if (bins && options.bins == BinChoice::kMedian) {
      const int median = median_of(*bins);
      const auto at = std::find_if(allowed.ids.begin(), allowed.ids.end(),
                                   [&](int32_t id) { return bin_value[size_t(id)] == median; });
      append(*at);
    } else {
      append(grammar::argmax_sparse(scores, allowed.ids));
    }
  }
  if (!prefilled) throw Error("the grammar finished before the first choice");
  stats.decode_ms = ms_since(t_decode);
  return {std::move(out), recorder.take()};
}

}  // namespace taihri
