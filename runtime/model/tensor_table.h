// The tensors a Qwen3-VL model file must hold, with their shapes, derived from the config alone.
// The converter checks checkpoints against it and the random-model writer generates from it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "runtime/model/model_config.h"

namespace taihri {

enum class TensorRole {
  kLinear,       // [out, in] matrix of a Linear layer
  kEmbedding,    // token embedding table [vocab, hidden]
  kLmHead,       // output projection [vocab, hidden] (absent when tied)
  kPatchEmbed,   // Conv3d kernel [out, C, T, P, P]
  kPosEmbed,     // learned position table [n, hidden]
  kBias,         // Linear or conv bias
  kNormWeight,   // RMSNorm / LayerNorm weight
  kNormBias,     // LayerNorm bias
};

struct TensorSpec {
  std::string name;
  std::vector<int64_t> shape;
  TensorRole role;
};

std::vector<TensorSpec> expected_tensors(const ModelConfig& config);

}  // namespace taihri
