#include "weights_tools/presets.h"

#include "taihri/error.h"

namespace taihri {

std::vector<std::string> preset_names() { return {"qwen3vl-2b", "qwen3vl-4b", "tiny"}; }

ModelConfig preset_config(const std::string& name) {
  ModelConfig c;
  auto& t = c.text;
  auto& v = c.vision;
  t.vocab_size = 151936;
  t.max_position_embeddings = 262144;
  t.rope_theta = 5e6;
  t.tie_word_embeddings = true;
  v.patch_size = 16;
  v.temporal_patch_size = 2;
  v.spatial_merge_size = 2;
  if (name == "qwen3vl-2b" || name == "qwen3vl-4b") {
    bool big = name == "qwen3vl-4b";
    t.hidden_size = big ? 2560 : 2048;
    t.num_hidden_layers = big ? 36 : 28;
    t.num_attention_heads = big ? 32 : 16;
    t.num_key_value_heads = 8;
    t.head_dim = 128;
    t.intermediate_size = big ? 9728 : 6144;
    t.mrope_section = {24, 20, 20};
    v.depth = 24;
    v.hidden_size = 1024;
    v.num_heads = 16;
    v.intermediate_size = 4096;
    v.num_position_embeddings = 2304;
    v.out_hidden_size = t.hidden_size;
    v.deepstack_visual_indexes = {5, 11, 17};
  } else if (name == "tiny") {
    t.hidden_size = 64;
    t.num_hidden_layers = 3;
    t.num_attention_heads = 4;
    t.num_key_value_heads = 2;
    t.head_dim = 16;
    t.intermediate_size = 128;
    t.mrope_section = {4, 2, 2};
    v.depth = 4;
    v.hidden_size = 64;
    v.num_heads = 4;
    v.intermediate_size = 128;
    v.num_position_embeddings = 64;
    v.out_hidden_size = 64;
    v.deepstack_visual_indexes = {1, 2};
  } else {
    throw Error("unknown preset '" + name + "' (qwen3vl-2b, qwen3vl-4b, tiny)");
  }
  validate_config(c);
  return c;
}

}  // namespace taihri
