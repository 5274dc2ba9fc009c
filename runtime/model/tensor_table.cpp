#include "runtime/model/tensor_table.h"

namespace taihri {

namespace {

// Builds the specs of one tower; names are those of transformers'
// Qwen3VLForConditionalGeneration state dict (>= 4.57).
struct SpecMaker {
  Tower tower;
  int64_t layer = -1;

  TensorSpec tensor(std::string name, std::vector<int64_t> shape, TensorRole role) const {
    return {std::move(name), std::move(shape), role, tower, layer};
  }
  LinearSpec linear(const std::string& prefix, int64_t out, int64_t in, bool bias) const {
    LinearSpec s{tensor(prefix + ".weight", {out, in}, TensorRole::kLinear), std::nullopt, out, in};
    if (bias) s.bias = tensor(prefix + ".bias", {out}, TensorRole::kBias);
    return s;
  }
  NormSpec norm(const std::string& prefix, int64_t width, bool bias) const {
    NormSpec s{tensor(prefix + ".weight", {width}, TensorRole::kNormWeight), std::nullopt};
    if (bias) s.bias = tensor(prefix + ".bias", {width}, TensorRole::kNormBias);
    return s;
  }
};

MergerTensors merger_tensors(const SpecMaker& make, const std::string& prefix, int64_t norm_width,
                             int64_t merged, int64_t out) {
  return {make.norm(prefix + ".norm", norm_width, true), make.linear(prefix + ".linear_fc1", merged, merged, true),
          make.linear(prefix + ".linear_fc2", out, merged, true)};
}

struct Flattener {
  std::vector<TensorSpec>& out;

  void add(const TensorSpec& s) { out.push_back(s); }
  void add(const std::optional<TensorSpec>& s) {
    if (s) out.push_back(*s);
  }
  void add(const LinearSpec& s) {
    add(s.weight);
    add(s.bias);
  }
  void add(const NormSpec& s) {
    add(s.weight);
    add(s.bias);
  }
  void add(const MergerTensors& m) {
    add(m.norm);
    add(m.fc1);
    add(m.fc2);
  }
};

}  // namespace

VisionTensors vision_tensors(const VisionConfig& v) {
  const int64_t dv = v.hidden_size;
  const int64_t merged = dv * v.spatial_merge_size * v.spatial_merge_size;
  SpecMaker make{Tower::kVision};
  VisionTensors t;
  const int64_t patch_dim = v.in_channels * v.temporal_patch_size * v.patch_size * v.patch_size;
  t.patch_embed = {make.tensor("model.visual.patch_embed.proj.weight",
                               {dv, v.in_channels, v.temporal_patch_size, v.patch_size, v.patch_size},
                               TensorRole::kPatchEmbed),
                   make.tensor("model.visual.patch_embed.proj.bias", {dv}, TensorRole::kBias), dv, patch_dim};
  t.pos_embed = make.tensor("model.visual.pos_embed.weight", {v.num_position_embeddings, dv}, TensorRole::kPosEmbed);
  for (int64_t i = 0; i < v.depth; ++i) {
    const std::string p = "model.visual.blocks." + std::to_string(i);
    make.layer = i;
    t.blocks.push_back({make.norm(p + ".norm1", dv, true), make.norm(p + ".norm2", dv, true),
                        make.linear(p + ".attn.qkv", 3 * dv, dv, true), make.linear(p + ".attn.proj", dv, dv, true),
                        make.linear(p + ".mlp.linear_fc1", v.intermediate_size, dv, true),
                        make.linear(p + ".mlp.linear_fc2", dv, v.intermediate_size, true)});
  }
  make.layer = -1;
  t.merger = merger_tensors(make, "model.visual.merger", dv, merged, v.out_hidden_size);
  for (size_t j = 0; j < v.deepstack_visual_indexes.size(); ++j) {
    t.deepstack_mergers.push_back(merger_tensors(make, "model.visual.deepstack_merger_list." + std::to_string(j),
                                                 merged, merged, v.out_hidden_size));
  }
  return t;
}

TextTensors text_tensors(const TextConfig& c) {
  const int64_t d = c.hidden_size;
  const int64_t q = c.num_attention_heads * c.head_dim;
  const int64_t kv = c.num_key_value_heads * c.head_dim;
  SpecMaker make{Tower::kText};
  TextTensors t;
  t.embed_tokens = make.tensor("model.language_model.embed_tokens.weight", {c.vocab_size, d}, TensorRole::kEmbedding);
  for (int64_t i = 0; i < c.num_hidden_layers; ++i) {
    const std::string p = "model.language_model.layers." + std::to_string(i);
    make.layer = i;
    TextLayerTensors l;
    l.input_norm = make.norm(p + ".input_layernorm", d, false);
    l.q_proj = make.linear(p + ".self_attn.q_proj", q, d, c.attention_bias);
    l.k_proj = make.linear(p + ".self_attn.k_proj", kv, d, c.attention_bias);
    l.v_proj = make.linear(p + ".self_attn.v_proj", kv, d, c.attention_bias);
    l.o_proj = make.linear(p + ".self_attn.o_proj", d, q, c.attention_bias);
    l.q_norm = make.norm(p + ".self_attn.q_norm", c.head_dim, false);
    l.k_norm = make.norm(p + ".self_attn.k_norm", c.head_dim, false);
    l.post_norm = make.norm(p + ".post_attention_layernorm", d, false);
    l.gate_proj = make.linear(p + ".mlp.gate_proj", c.intermediate_size, d, false);
    l.up_proj = make.linear(p + ".mlp.up_proj", c.intermediate_size, d, false);
    l.down_proj = make.linear(p + ".mlp.down_proj", d, c.intermediate_size, false);
    t.layers.push_back(std::move(l));
  }
  make.layer = -1;
  t.norm = make.norm("model.language_model.norm", d, false);
  t.lm_head = {make.tensor("lm_head.weight", {c.vocab_size, d}, TensorRole::kLmHead), std::nullopt, c.vocab_size, d};
  return t;
}

std::vector<TensorSpec> expected_tensors(const ModelConfig& config) {
  std::vector<TensorSpec> out;
  Flattener file{out};
  const VisionTensors v = vision_tensors(config.vision);
  file.add(v.patch_embed);
  file.add(v.pos_embed);
  for (const VisionBlockTensors& b : v.blocks) {
    for (const NormSpec* n : {&b.norm1, &b.norm2}) file.add(*n);
    for (const LinearSpec* l : {&b.qkv, &b.proj, &b.fc1, &b.fc2}) file.add(*l);
  }
  file.add(v.merger);
  for (const MergerTensors& m : v.deepstack_mergers) file.add(m);

  const TextTensors t = text_tensors(config.text);
  file.add(t.embed_tokens);
  for (const TextLayerTensors& l : t.layers) {
    file.add(l.input_norm);
    // q, k and v weights precede their biases: the order the converter has always written.
    for (const LinearSpec* p : {&l.q_proj, &l.k_proj, &l.v_proj}) file.add(p->weight);
    for (const LinearSpec* p : {&l.q_proj, &l.k_proj, &l.v_proj}) file.add(p->bias);
    file.add(l.o_proj);
    for (const NormSpec* n : {&l.q_norm, &l.k_norm, &l.post_norm}) file.add(*n);
    for (const LinearSpec* p : {&l.gate_proj, &l.up_proj, &l.down_proj}) file.add(*p);
  }
  file.add(t.norm);
  if (!config.text.tie_word_embeddings) file.add(t.lm_head);
  return out;
}

}  // namespace taihri
