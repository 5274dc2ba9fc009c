#include "runtime/model/tensor_table.h"

namespace taihri {

// Names are those of transformers' Qwen3VLForConditionalGeneration state dict (>= 4.57).
std::vector<TensorSpec> expected_tensors(const ModelConfig& c) {
  std::vector<TensorSpec> out;
  auto add = [&](std::string name, std::vector<int64_t> shape, TensorRole role) {
    out.push_back({std::move(name), std::move(shape), role});
  };
  const auto& v = c.vision;
  const int64_t dv = v.hidden_size;
  const int64_t merged = dv * v.spatial_merge_size * v.spatial_merge_size;
  add("model.visual.patch_embed.proj.weight",
      {dv, v.in_channels, v.temporal_patch_size, v.patch_size, v.patch_size}, TensorRole::kPatchEmbed);
  add("model.visual.patch_embed.proj.bias", {dv}, TensorRole::kBias);
  add("model.visual.pos_embed.weight", {v.num_position_embeddings, dv}, TensorRole::kPosEmbed);
  for (int64_t i = 0; i < v.depth; ++i) {
    std::string p = "model.visual.blocks." + std::to_string(i) + ".";
    add(p + "norm1.weight", {dv}, TensorRole::kNormWeight);
    add(p + "norm1.bias", {dv}, TensorRole::kNormBias);
    add(p + "norm2.weight", {dv}, TensorRole::kNormWeight);
    add(p + "norm2.bias", {dv}, TensorRole::kNormBias);
    add(p + "attn.qkv.weight", {3 * dv, dv}, TensorRole::kLinear);
    add(p + "attn.qkv.bias", {3 * dv}, TensorRole::kBias);
    add(p + "attn.proj.weight", {dv, dv}, TensorRole::kLinear);
    add(p + "attn.proj.bias", {dv}, TensorRole::kBias);
    add(p + "mlp.linear_fc1.weight", {v.intermediate_size, dv}, TensorRole::kLinear);
    add(p + "mlp.linear_fc1.bias", {v.intermediate_size}, TensorRole::kBias);
    add(p + "mlp.linear_fc2.weight", {dv, v.intermediate_size}, TensorRole::kLinear);
    add(p + "mlp.linear_fc2.bias", {dv}, TensorRole::kBias);
  }
  // Qwen3VLVisionPatchMerger: the main merger normalises before the 2x2 concat (width dv), the
  // DeepStack mergers after it (width merged).
  auto merger = [&](const std::string& p, int64_t norm_width) {
    add(p + "norm.weight", {norm_width}, TensorRole::kNormWeight);
    add(p + "norm.bias", {norm_width}, TensorRole::kNormBias);
    add(p + "linear_fc1.weight", {merged, merged}, TensorRole::kLinear);
    add(p + "linear_fc1.bias", {merged}, TensorRole::kBias);
    add(p + "linear_fc2.weight", {v.out_hidden_size, merged}, TensorRole::kLinear);
    add(p + "linear_fc2.bias", {v.out_hidden_size}, TensorRole::kBias);
  };
  merger("model.visual.merger.", dv);
  for (size_t j = 0; j < v.deepstack_visual_indexes.size(); ++j) {
    merger("model.visual.deepstack_merger_list." + std::to_string(j) + ".", merged);
  }

  const auto& t = c.text;
  const int64_t d = t.hidden_size;
  const int64_t q = t.num_attention_heads * t.head_dim;
  const int64_t kv = t.num_key_value_heads * t.head_dim;
  add("model.language_model.embed_tokens.weight", {t.vocab_size, d}, TensorRole::kEmbedding);
  for (int64_t i = 0; i < t.num_hidden_layers; ++i) {
    std::string p = "model.language_model.layers." + std::to_string(i) + ".";
    add(p + "input_layernorm.weight", {d}, TensorRole::kNormWeight);
    add(p + "self_attn.q_proj.weight", {q, d}, TensorRole::kLinear);
    add(p + "self_attn.k_proj.weight", {kv, d}, TensorRole::kLinear);
    add(p + "self_attn.v_proj.weight", {kv, d}, TensorRole::kLinear);
    if (t.attention_bias) {
      add(p + "self_attn.q_proj.bias", {q}, TensorRole::kBias);
      add(p + "self_attn.k_proj.bias", {kv}, TensorRole::kBias);
      add(p + "self_attn.v_proj.bias", {kv}, TensorRole::kBias);
    }
    add(p + "self_attn.o_proj.weight", {d, q}, TensorRole::kLinear);
    if (t.attention_bias) add(p + "self_attn.o_proj.bias", {d}, TensorRole::kBias);
    add(p + "self_attn.q_norm.weight", {t.head_dim}, TensorRole::kNormWeight);
    add(p + "self_attn.k_norm.weight", {t.head_dim}, TensorRole::kNormWeight);
    add(p + "post_attention_layernorm.weight", {d}, TensorRole::kNormWeight);
    add(p + "mlp.gate_proj.weight", {t.intermediate_size, d}, TensorRole::kLinear);
    add(p + "mlp.up_proj.weight", {t.intermediate_size, d}, TensorRole::kLinear);
    add(p + "mlp.down_proj.weight", {d, t.intermediate_size}, TensorRole::kLinear);
  }
  add("model.language_model.norm.weight", {d}, TensorRole::kNormWeight);
  if (!t.tie_word_embeddings) add("lm_head.weight", {t.vocab_size, d}, TensorRole::kLmHead);
  return out;
}

}  // namespace taihri
