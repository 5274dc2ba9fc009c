// The tensors of a Qwen3-VL model file, named and shaped from the config alone, in one place:
// the vision encoder and the text decoder resolve their weights through vision_tensors() and
// text_tensors(), the converter checks checkpoints against expected_tensors() and the
// random-model writer generates from it.
#pragma once

#include <cstdint>
#include <optional>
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

enum class Tower { kVision, kText };

struct TensorSpec {
  std::string name;
  std::vector<int64_t> shape;
  TensorRole role;
  Tower tower;
  int64_t layer = -1;  // index of the vision block or decoder layer holding it; -1 outside them
};

// A Linear layer: weight [out, in] (the patch embedding's 5-D kernel counts as [out, C*T*P*P]).
struct LinearSpec {
  TensorSpec weight;
  std::optional<TensorSpec> bias;
  int64_t out = 0, in = 0;
};

// A LayerNorm (weight and bias) or, without bias, an RMSNorm.
struct NormSpec {
  TensorSpec weight;
  std::optional<TensorSpec> bias;
};

struct VisionBlockTensors {
  NormSpec norm1, norm2;
  LinearSpec qkv, proj, fc1, fc2;
};

// Qwen3VLVisionPatchMerger: the main merger normalises before the 2x2 concat (width hidden),
// the DeepStack mergers after it (width hidden * merge^2).
struct MergerTensors {
  NormSpec norm;
  LinearSpec fc1, fc2;
};

struct VisionTensors {
  LinearSpec patch_embed;
  TensorSpec pos_embed;  // [num_position_embeddings, hidden]
  std::vector<VisionBlockTensors> blocks;
  MergerTensors merger;
  std::vector<MergerTensors> deepstack_mergers;
};

struct TextLayerTensors {
  NormSpec input_norm;
  LinearSpec q_proj, k_proj, v_proj, o_proj;  // biases only with attention_bias
  NormSpec q_norm, k_norm;                    // [head_dim]
  NormSpec post_norm;
  LinearSpec gate_proj, up_proj, down_proj;
};

struct TextTensors {
  TensorSpec embed_tokens;  // [vocab, hidden]
  std::vector<TextLayerTensors> layers;
  NormSpec norm;
  // In the file only when tie_word_embeddings is false; tied, the decoder multiplies by
  // embed_tokens.
  LinearSpec lm_head;
};

VisionTensors vision_tensors(const VisionConfig& config);
TextTensors text_tensors(const TextConfig& config);

// Every tensor a file holds, in file order.
std::vector<TensorSpec> expected_tensors(const ModelConfig& config);

}  // namespace taihri
