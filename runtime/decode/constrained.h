// Greedy decoding under the TAIHRI grammar (docs/grammar.md), from the prefill on: each step
// chooses among the ids the grammar allows, runs of forced tokens are appended without choosing
// (and, with jump-forward, fed to the decoder in one batched pass), and each pass computes only
// the lm_head rows of the next choice when that set is small.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "runtime/decode/grammar.h"
#include "taihri/confidence.h"
#include "runtime/qwen3vl/text.h"

namespace taihri {

// How a choice among whole-bin tokens (<0>..<999>) is made: the argmax, or the median of the
// bins' distribution (docs/grammar.md, "Bin decoding"). Other choices are always the argmax.
enum class BinChoice { kArgmax, kMedian };

struct ConstrainedOptions {
  grammar::Request request;  // joints, order, box, token budget
  float repetition_penalty = 1.0f;
  BinChoice bins = BinChoice::kArgmax;
  bool jump_forward = true;   // forced runs in one batched pass
  bool sparse_logits = true;  // only the allowed lm_head rows where the set is small
};

// What the decoding cost.
struct ConstrainedStats {
  double prefill_ms = 0, decode_ms = 0;
  int64_t forward_passes = 0;  // decoder passes after the prefill
  int64_t sparse_heads = 0;    // passes (the prefill included) whose lm_head ran on allowed rows only
};

struct ConstrainedAnswer {
  std::vector<int64_t> tokens;  // the generated ids, the end token included
  // Every bin the answer writes (box, 2D, 3D, in writing order): its distribution at the step that
  // chose it, from the same scores as the choice (a forced bin is certain).
  std::vector<BinDistribution> bins;
};

// Runs the prompt through `text` as the first pass and decodes the answer. The session's cache may already hold the prompt's first
// text.cache_len() ids (a frame's prefix, for several questions): the first pass runs the rest,
// with `image` at its image pads (null when there are none) and positions `uncached_rope`; the
// repetition penalty still sees the whole prompt. `bin_value` is grammar::bin_values(*grammar).
// The session's cache holds the prompt and the answer afterwards. Throws taihri::Error as
// GrammarState does (e.g. a budget too small).
ConstrainedAnswer decode_constrained(TextSession& text, std::shared_ptr<const grammar::Grammar> grammar,
                                     std::span<const int16_t> bin_value, std::span<const int64_t> prompt,
                                     const VisionFeatures* image, const RopeIndex& uncached_rope,
                                     const ConstrainedOptions& options, ConstrainedStats& stats);

}  // namespace taihri
