// Small random Qwen3-VL models built in memory, for checking the forward pass against naive
// re-implementations in the tests.
#pragma once

#include <cstdint>

#include "runtime/model/model_config.h"
#include "runtime/model/model_file.h"

namespace taihri::test {

// A tiny config: vision width 32 (4 heads, head_dim 8), depth 3 with DeepStack taps at
// blocks 0 and 2, a 6x6 position table; text width 32, 2 layers, 4 heads over 2 kv heads,
// head_dim 8, mrope_section [2, 1, 1], vocab 160 with image pad id 150 (and the other vision
// special ids just below it).
ModelConfig tiny_config();

// Every tensor of expected_tensors(config), random but deterministic in `seed`, stored as
// `dtype` (F32 or BF16).
ModelFile random_model(const ModelConfig& config, uint32_t seed, DType dtype = DType::F32);

}  // namespace taihri::test
