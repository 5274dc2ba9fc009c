// The model configuration: everything the runtime needs besides tensors and the tokenizer.
// It is serialised into the .taihri file as named fields (docs/model-format.md), so fields can be
// added in later versions without breaking older files.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace taihri {

// Qwen3VLTextConfig (configuration_qwen3_vl.py).
struct TextConfig {
  int64_t hidden_size = 0;
  int64_t num_hidden_layers = 0;
  int64_t num_attention_heads = 0;
  int64_t num_key_value_heads = 0;
  int64_t head_dim = 0;
  int64_t intermediate_size = 0;
  int64_t vocab_size = 0;  // embedding rows == logits per position
  int64_t max_position_embeddings = 0;
  double rms_norm_eps = 1e-6;
  double rope_theta = 5e6;
  std::vector<int64_t> mrope_section;  // pairs per (t, h, w) axis, sums to head_dim / 2
  bool mrope_interleaved = true;
  bool attention_bias = false;
  std::string hidden_act = "silu";
  bool tie_word_embeddings = true;  // lm_head reads embed_tokens when true
};

// Qwen3VLVisionConfig.
struct VisionConfig {
  int64_t depth = 0;
  int64_t hidden_size = 0;
  int64_t num_heads = 0;
  int64_t intermediate_size = 0;
  int64_t patch_size = 16;
  int64_t temporal_patch_size = 2;
  int64_t spatial_merge_size = 2;
  int64_t in_channels = 3;
  int64_t num_position_embeddings = 0;  // a square grid: sqrt of it per side
  int64_t out_hidden_size = 0;
  std::vector<int64_t> deepstack_visual_indexes;
  std::string hidden_act = "gelu_pytorch_tanh";
  double layer_norm_eps = 1e-6;
  // Qwen3VLVisionRotaryEmbedding's theta, which Hugging Face configs leave at its default.
  // Files written before this field existed read as 10000.
  double rope_theta = 10000.0;
};

// preprocessor_config.json of Qwen2VLImageProcessor(Fast).
struct PreprocessConfig {
  int64_t min_pixels = 65536;
  int64_t max_pixels = 16777216;
  int64_t patch_size = 16;
  int64_t temporal_patch_size = 2;
  int64_t merge_size = 2;
  double rescale_factor = 1.0 / 255.0;
  std::vector<double> image_mean = {0.5, 0.5, 0.5};
  std::vector<double> image_std = {0.5, 0.5, 0.5};
  std::string resample = "bicubic";
};

// generation_config.json plus TAIHRI's inference defaults.
struct GenerationConfig {
  std::vector<int64_t> eos_token_ids = {151645, 151643};
  int64_t bos_token_id = 151643;
  int64_t pad_token_id = 151643;
  double repetition_penalty = 1.05;
  int64_t max_new_tokens = 2048;
};

// Special token ids of the Qwen3-VL chat format.
struct SpecialTokens {
  int64_t image_token_id = 151655;
  int64_t video_token_id = 151656;
  int64_t vision_start_token_id = 151652;
  int64_t vision_end_token_id = 151653;
};

// TAIHRI's task settings: the metric interaction volume its 3D bins span, focal unification and
// the pixel limits of its wrapper (spec/taihri.md).
struct TaskConfig {
  double volume_x_min = -2.5, volume_x_max = 2.5;
  double volume_y_min = -2.5, volume_y_max = 2.5;
  double volume_z_min = 0.0, volume_z_max = 4.0;
  double unified_focal = 1000.0;
  int64_t task_min_pixels = 12544;
  int64_t task_max_pixels = 2007040;
  std::string system_prompt = "You are a helpful assistant";
  // "argmax" or "median": the default of RequestOptions::bin_decoding. Files written before
  // this field existed read as "argmax".
  std::string bin_decoding = "argmax";
};

struct ModelConfig {
  std::string architecture = "Qwen3VLForConditionalGeneration";
  TextConfig text;
  VisionConfig vision;
  PreprocessConfig preprocess;
  GenerationConfig generation;
  SpecialTokens tokens;
  TaskConfig task;
};

// Named-field binary encoding (see docs/model-format.md, "config section").
std::vector<uint8_t> serialize_config(const ModelConfig& config);
// Throws taihri::Error on a malformed section or a missing required field.
ModelConfig parse_config(std::span<const uint8_t> bytes);

// Checks the internal consistency the forward pass relies on (head_dim * heads, mrope sections,
// DeepStack indexes within depth, ...). Throws taihri::Error naming the first problem.
void validate_config(const ModelConfig& config);

// Human-readable "key = value" lines, for `taihri inspect`.
std::vector<std::pair<std::string, std::string>> describe_config(const ModelConfig& config);

}  // namespace taihri
