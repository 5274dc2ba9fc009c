#include "weights_tools/hf_config.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "taihri/error.h"

namespace taihri {
namespace {

using nlohmann::json;

json read_json(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw Error("cannot read '" + path.string() + "'");
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw Error("'" + path.string() + "' is not valid JSON: " + e.what());
  }
}

class Reader {
 public:
  Reader(const json& j, std::string where) : j_(j), where_(std::move(where)) {}
  bool has(const char* key) const { return j_.contains(key) && !j_[key].is_null(); }
  template <typename T>
  T get(const char* key) const {
    if (!has(key)) throw Error(where_ + " lacks '" + key + "'");
    try {
      return j_[key].get<T>();
    } catch (const json::exception&) {
      throw Error(where_ + ": '" + key + "' has the wrong type");
    }
  }
  template <typename T>
  T get_or(const char* key, T fallback) const {
    return has(key) ? get<T>(key) : fallback;
  }
  Reader sub(const char* key) const {
    if (!has(key) || !j_[key].is_object()) throw Error(where_ + " lacks the object '" + key + "'");
    return Reader(j_[key], where_ + "." + key);
  }
  const json& raw() const { return j_; }

 private:
  const json& j_;
  std::string where_;
};

std::vector<int64_t> int_or_list(const json& v, const std::string& what) {
  if (v.is_number_integer()) return {v.get<int64_t>()};
  if (v.is_array()) {
    std::vector<int64_t> out;
    for (auto& x : v) {
      if (!x.is_number_integer()) throw Error(what + " must be an integer or a list of integers");
      out.push_back(x.get<int64_t>());
    }
    return out;
  }
  throw Error(what + " must be an integer or a list of integers");
}

}  // namespace

ModelConfig read_hf_config(const std::string& dir) {
  namespace fs = std::filesystem;
  fs::path cfg_path = fs::path(dir) / "config.json";
  if (!fs::exists(cfg_path)) throw Error("'" + dir + "' has no config.json (not a Hugging Face model folder)");
  json cfg_json = read_json(cfg_path);
  Reader cfg(cfg_json, "config.json");
  ModelConfig c;

  std::string model_type = cfg.get_or<std::string>("model_type", "");
  bool arch_ok = model_type == "qwen3_vl";
  if (cfg.has("architectures") && cfg.raw()["architectures"].is_array()) {
    for (auto& a : cfg.raw()["architectures"]) {
      if (a == "Qwen3VLForConditionalGeneration") arch_ok = true;
    }
  }
  if (!arch_ok) {
    throw Error("unsupported architecture (model_type '" + model_type +
                "'): only Qwen3VLForConditionalGeneration (qwen3_vl) is supported");
  }
  if (!cfg.has("text_config") || !cfg.has("vision_config")) {
    throw Error("config.json lacks text_config or vision_config");
  }

  Reader t = cfg.sub("text_config");
  c.text.hidden_size = t.get<int64_t>("hidden_size");
  c.text.num_hidden_layers = t.get<int64_t>("num_hidden_layers");
  c.text.num_attention_heads = t.get<int64_t>("num_attention_heads");
  c.text.num_key_value_heads = t.get_or<int64_t>("num_key_value_heads", c.text.num_attention_heads);
  c.text.head_dim = t.get_or<int64_t>("head_dim", c.text.hidden_size / c.text.num_attention_heads);
  c.text.intermediate_size = t.get<int64_t>("intermediate_size");
  c.text.vocab_size = t.get<int64_t>("vocab_size");
  c.text.max_position_embeddings = t.get_or<int64_t>("max_position_embeddings", 262144);
  c.text.rms_norm_eps = t.get_or<double>("rms_norm_eps", 1e-6);
  c.text.attention_bias = t.get_or<bool>("attention_bias", false);
  c.text.hidden_act = t.get_or<std::string>("hidden_act", "silu");
  // transformers 4.57 writes rope_scaling with rope_theta beside it; 5.x nests both in rope_parameters.
  const char* rope_key = t.has("rope_parameters") ? "rope_parameters" : "rope_scaling";
  if (!t.has(rope_key)) throw Error("config.json text_config has neither rope_scaling nor rope_parameters");
  Reader rope = t.sub(rope_key);
  std::string rope_type = rope.get_or<std::string>("rope_type", rope.get_or<std::string>("type", "default"));
  if (rope_type != "default") throw Error("rope_type '" + rope_type + "' is not supported");
  c.text.mrope_section = rope.get<std::vector<int64_t>>("mrope_section");
  c.text.mrope_interleaved = rope.get_or<bool>("mrope_interleaved", true);
  if (!c.text.mrope_interleaved) throw Error("non-interleaved MRoPE is not supported (Qwen3-VL interleaves)");
  c.text.rope_theta = rope.has("rope_theta") ? rope.get<double>("rope_theta") : t.get<double>("rope_theta");
  c.text.tie_word_embeddings =
      cfg.has("tie_word_embeddings") ? cfg.get<bool>("tie_word_embeddings") : t.get_or<bool>("tie_word_embeddings", true);

  Reader v = cfg.sub("vision_config");
  c.vision.depth = v.get<int64_t>("depth");
  c.vision.hidden_size = v.get<int64_t>("hidden_size");
  c.vision.num_heads = v.get<int64_t>("num_heads");
  c.vision.intermediate_size = v.get<int64_t>("intermediate_size");
  c.vision.patch_size = v.get_or<int64_t>("patch_size", 16);
  c.vision.temporal_patch_size = v.get_or<int64_t>("temporal_patch_size", 2);
  c.vision.spatial_merge_size = v.get_or<int64_t>("spatial_merge_size", 2);
  c.vision.in_channels = v.get_or<int64_t>("in_channels", 3);
  c.vision.num_position_embeddings = v.get<int64_t>("num_position_embeddings");
  c.vision.out_hidden_size = v.get<int64_t>("out_hidden_size");
  c.vision.deepstack_visual_indexes = v.get<std::vector<int64_t>>("deepstack_visual_indexes");
  c.vision.hidden_act = v.get_or<std::string>("hidden_act", "gelu_pytorch_tanh");

  c.tokens.image_token_id = cfg.get_or<int64_t>("image_token_id", 151655);
  c.tokens.video_token_id = cfg.get_or<int64_t>("video_token_id", 151656);
  c.tokens.vision_start_token_id = cfg.get_or<int64_t>("vision_start_token_id", 151652);
  c.tokens.vision_end_token_id = cfg.get_or<int64_t>("vision_end_token_id", 151653);
  if (t.has("eos_token_id")) c.generation.eos_token_ids = int_or_list(t.raw()["eos_token_id"], "eos_token_id");
  c.generation.bos_token_id = t.get_or<int64_t>("bos_token_id", c.generation.bos_token_id);

  // TAIHRI's task settings are not Hugging Face keys: a checkpoint without them (the released one)
  // gets spec/taihri.md's values; a model trained for another volume or focal names its own.
  if (cfg.has("taihri_task")) {
    Reader task = cfg.sub("taihri_task");
    auto& k = c.task;
    k.volume_x_min = task.get_or<double>("volume_x_min", k.volume_x_min);
    k.volume_x_max = task.get_or<double>("volume_x_max", k.volume_x_max);
    k.volume_y_min = task.get_or<double>("volume_y_min", k.volume_y_min);
    k.volume_y_max = task.get_or<double>("volume_y_max", k.volume_y_max);
    k.volume_z_min = task.get_or<double>("volume_z_min", k.volume_z_min);
    k.volume_z_max = task.get_or<double>("volume_z_max", k.volume_z_max);
    k.unified_focal = task.get_or<double>("unified_focal", k.unified_focal);
    k.task_min_pixels = task.get_or<int64_t>("min_pixels", k.task_min_pixels);
    k.task_max_pixels = task.get_or<int64_t>("max_pixels", k.task_max_pixels);
    k.system_prompt = task.get_or<std::string>("system_prompt", k.system_prompt);
    k.bin_decoding = task.get_or<std::string>("bin_decoding", k.bin_decoding);
  }

  fs::path pre_path = fs::path(dir) / "preprocessor_config.json";
  if (fs::exists(pre_path)) {
    json pre_json = read_json(pre_path);
    Reader p(pre_json, "preprocessor_config.json");
    auto& pc = c.preprocess;
    if (p.has("size") && p.raw()["size"].is_object()) {
      Reader size = p.sub("size");
      pc.min_pixels = size.get_or<int64_t>("shortest_edge", pc.min_pixels);
      pc.max_pixels = size.get_or<int64_t>("longest_edge", pc.max_pixels);
    }
    pc.min_pixels = p.get_or<int64_t>("min_pixels", pc.min_pixels);
    pc.max_pixels = p.get_or<int64_t>("max_pixels", pc.max_pixels);
    pc.patch_size = p.get_or<int64_t>("patch_size", c.vision.patch_size);
    pc.temporal_patch_size = p.get_or<int64_t>("temporal_patch_size", c.vision.temporal_patch_size);
    pc.merge_size = p.get_or<int64_t>("merge_size", c.vision.spatial_merge_size);
    pc.rescale_factor = p.get_or<double>("rescale_factor", pc.rescale_factor);
    pc.image_mean = p.get_or<std::vector<double>>("image_mean", pc.image_mean);
    pc.image_std = p.get_or<std::vector<double>>("image_std", pc.image_std);
    int64_t resample = p.get_or<int64_t>("resample", 3);
    if (resample != 3) throw Error("preprocessor resample " + std::to_string(resample) + " is not supported (bicubic = 3)");
  } else {
    c.preprocess.patch_size = c.vision.patch_size;
    c.preprocess.temporal_patch_size = c.vision.temporal_patch_size;
    c.preprocess.merge_size = c.vision.spatial_merge_size;
  }

  fs::path gen_path = fs::path(dir) / "generation_config.json";
  if (fs::exists(gen_path)) {
    json gen_json = read_json(gen_path);
    Reader g(gen_json, "generation_config.json");
    if (g.has("eos_token_id")) c.generation.eos_token_ids = int_or_list(g.raw()["eos_token_id"], "eos_token_id");
    c.generation.bos_token_id = g.get_or<int64_t>("bos_token_id", c.generation.bos_token_id);
    if (g.has("pad_token_id")) c.generation.pad_token_id = g.get<int64_t>("pad_token_id");
    c.generation.repetition_penalty = g.get_or<double>("repetition_penalty", c.generation.repetition_penalty);
    c.generation.max_new_tokens = g.get_or<int64_t>("max_new_tokens", c.generation.max_new_tokens);
  }
  validate_config(c);
  return c;
}

}  // namespace taihri
