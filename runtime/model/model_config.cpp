#include "runtime/model/model_config.h"

#include <cmath>
#include <cstring>
#include <map>
#include <sstream>
#include <string_view>
#include <variant>

#include "runtime/model/model_file.h"
#include "taihri/error.h"

namespace taihri {
namespace {

// Field types of the config section.
enum FieldType : uint8_t { kInt = 1, kDouble = 2, kString = 3, kIntList = 4, kBool = 5, kDoubleList = 6 };

using FieldValue =
    std::variant<int64_t, double, std::string, std::vector<int64_t>, bool, std::vector<double>>;

class FieldWriter {
 public:
  void put(const std::string& key, int64_t v) { field(key, kInt, &v, 8); }
  void put(const std::string& key, double v) { field(key, kDouble, &v, 8); }
  void put(const std::string& key, bool v) {
    uint8_t b = v;
    field(key, kBool, &b, 1);
  }
  void put(const std::string& key, const std::string& v) { field(key, kString, v.data(), v.size()); }
  void put(const std::string& key, const std::vector<int64_t>& v) {
    field(key, kIntList, v.data(), v.size() * 8);
  }
  void put(const std::string& key, const std::vector<double>& v) {
    field(key, kDoubleList, v.data(), v.size() * 8);
  }
  std::vector<uint8_t> take() { return std::move(out_); }

 private:
  // The format is little-endian; the writer runs on little-endian hosts only (x86-64, aarch64).
  void field(const std::string& key, FieldType type, const void* payload, size_t n) {
    uint8_t head[2];
    head[0] = uint8_t(key.size());
    head[1] = uint8_t(key.size() >> 8);
    out_.insert(out_.end(), head, head + 2);
    out_.insert(out_.end(), key.begin(), key.end());
    out_.push_back(type);
    uint8_t len[4];
    le::put_u32(len, uint32_t(n));
    out_.insert(out_.end(), len, len + 4);
    const uint8_t* p = static_cast<const uint8_t*>(payload);
    out_.insert(out_.end(), p, p + n);
  }
  std::vector<uint8_t> out_;
};

std::map<std::string, FieldValue> read_fields(std::span<const uint8_t> bytes) {
  std::map<std::string, FieldValue> fields;
  size_t pos = 0;
  auto need = [&](size_t n, const char* what) {
    if (n > bytes.size() - pos) throw Error(std::string("config section truncated in ") + what);
  };
  while (pos < bytes.size()) {
    need(2, "a field key length");
    size_t key_len = bytes[pos] | (size_t(bytes[pos + 1]) << 8);
    pos += 2;
    need(key_len, "a field key");
    std::string key(reinterpret_cast<const char*>(bytes.data() + pos), key_len);
    pos += key_len;
    need(5, "a field header");
    uint8_t type = bytes[pos];
    uint32_t len = le::get_u32(bytes.data() + pos + 1);
    pos += 5;
    need(len, ("field '" + key + "'").c_str());
    const uint8_t* p = bytes.data() + pos;
    pos += len;
    auto fixed = [&](size_t n) {
      if (len != n) throw Error("config field '" + key + "' has a wrong size");
    };
    FieldValue value;
    switch (type) {
      case kInt: {
        fixed(8);
        int64_t v;
        std::memcpy(&v, p, 8);
        value = v;
        break;
      }
      case kDouble: {
        fixed(8);
        double v;
        std::memcpy(&v, p, 8);
        value = v;
        break;
      }
      case kBool:
        fixed(1);
        if (p[0] > 1) throw Error("config field '" + key + "' is not a boolean");
        value = p[0] == 1;
        break;
      case kString:
        value = std::string(reinterpret_cast<const char*>(p), len);
        break;
      case kIntList: {
        if (len % 8) throw Error("config field '" + key + "' has a wrong size");
        std::vector<int64_t> v(len / 8);
        std::memcpy(v.data(), p, len);
        value = std::move(v);
        break;
      }
      case kDoubleList: {
        if (len % 8) throw Error("config field '" + key + "' has a wrong size");
        std::vector<double> v(len / 8);
        std::memcpy(v.data(), p, len);
        value = std::move(v);
        break;
      }
      default:
        // Unknown types would come from a newer writer; the format version gate keeps them out.
        throw Error("config field '" + key + "' has unknown type " + std::to_string(type));
    }
    if (!fields.emplace(key, std::move(value)).second) {
      throw Error("config field '" + key + "' appears twice");
    }
  }
  return fields;
}

// One table lists every field once, so writing, reading and describing cannot drift apart.
template <typename Visitor>
void visit_fields(ModelConfig& c, Visitor&& v) {
  v("architecture", c.architecture);
  v("text.hidden_size", c.text.hidden_size);
  v("text.num_hidden_layers", c.text.num_hidden_layers);
  v("text.num_attention_heads", c.text.num_attention_heads);
  v("text.num_key_value_heads", c.text.num_key_value_heads);
  v("text.head_dim", c.text.head_dim);
  v("text.intermediate_size", c.text.intermediate_size);
  v("text.vocab_size", c.text.vocab_size);
  v("text.max_position_embeddings", c.text.max_position_embeddings);
  v("text.rms_norm_eps", c.text.rms_norm_eps);
  v("text.rope_theta", c.text.rope_theta);
  v("text.mrope_section", c.text.mrope_section);
  v("text.mrope_interleaved", c.text.mrope_interleaved);
  v("text.attention_bias", c.text.attention_bias);
  v("text.hidden_act", c.text.hidden_act);
  v("text.tie_word_embeddings", c.text.tie_word_embeddings);
  v("vision.depth", c.vision.depth);
  v("vision.hidden_size", c.vision.hidden_size);
  v("vision.num_heads", c.vision.num_heads);
  v("vision.intermediate_size", c.vision.intermediate_size);
  v("vision.patch_size", c.vision.patch_size);
  v("vision.temporal_patch_size", c.vision.temporal_patch_size);
  v("vision.spatial_merge_size", c.vision.spatial_merge_size);
  v("vision.in_channels", c.vision.in_channels);
  v("vision.num_position_embeddings", c.vision.num_position_embeddings);
  v("vision.out_hidden_size", c.vision.out_hidden_size);
  v("vision.deepstack_visual_indexes", c.vision.deepstack_visual_indexes);
  v("vision.hidden_act", c.vision.hidden_act);
  v("vision.layer_norm_eps", c.vision.layer_norm_eps);
  v("vision.rope_theta", c.vision.rope_theta);
  v("preprocess.min_pixels", c.preprocess.min_pixels);
  v("preprocess.max_pixels", c.preprocess.max_pixels);
  v("preprocess.patch_size", c.preprocess.patch_size);
  v("preprocess.temporal_patch_size", c.preprocess.temporal_patch_size);
  v("preprocess.merge_size", c.preprocess.merge_size);
  v("preprocess.rescale_factor", c.preprocess.rescale_factor);
  v("preprocess.image_mean", c.preprocess.image_mean);
  v("preprocess.image_std", c.preprocess.image_std);
  v("preprocess.resample", c.preprocess.resample);
  v("generation.eos_token_ids", c.generation.eos_token_ids);
  v("generation.bos_token_id", c.generation.bos_token_id);
  v("generation.pad_token_id", c.generation.pad_token_id);
  v("generation.repetition_penalty", c.generation.repetition_penalty);
  v("generation.max_new_tokens", c.generation.max_new_tokens);
  v("tokens.image_token_id", c.tokens.image_token_id);
  v("tokens.video_token_id", c.tokens.video_token_id);
  v("tokens.vision_start_token_id", c.tokens.vision_start_token_id);
  v("tokens.vision_end_token_id", c.tokens.vision_end_token_id);
  v("task.volume_x_min", c.task.volume_x_min);
  v("task.volume_x_max", c.task.volume_x_max);
  v("task.volume_y_min", c.task.volume_y_min);
  v("task.volume_y_max", c.task.volume_y_max);
  v("task.volume_z_min", c.task.volume_z_min);
  v("task.volume_z_max", c.task.volume_z_max);
  v("task.unified_focal", c.task.unified_focal);
  v("task.min_pixels", c.task.task_min_pixels);
  v("task.max_pixels", c.task.task_max_pixels);
  v("task.system_prompt", c.task.system_prompt);
  v("task.bin_decoding", c.task.bin_decoding);
}

template <typename T>
std::string to_text(const T& v) {
  std::ostringstream s;
  if constexpr (std::is_same_v<T, bool>) {
    s << (v ? "true" : "false");
  } else if constexpr (std::is_same_v<T, std::string>) {
    s << '"' << v << '"';
  } else if constexpr (std::is_same_v<T, std::vector<int64_t>> || std::is_same_v<T, std::vector<double>>) {
    s << '[';
    for (size_t i = 0; i < v.size(); ++i) s << (i ? ", " : "") << v[i];
    s << ']';
  } else {
    s << v;
  }
  return s.str();
}

}  // namespace

std::vector<uint8_t> serialize_config(const ModelConfig& config) {
  FieldWriter w;
  ModelConfig copy = config;
  visit_fields(copy, [&](const char* key, auto& value) { w.put(key, value); });
  return w.take();
}

ModelConfig parse_config(std::span<const uint8_t> bytes) {
  auto fields = read_fields(bytes);
  ModelConfig config;
  visit_fields(config, [&](const char* key, auto& value) {
    using T = std::decay_t<decltype(value)>;
    auto it = fields.find(key);
    // Fields added after the first files were written keep their default when absent.
    if (it == fields.end() && (std::string_view(key) == "task.bin_decoding" ||
                               std::string_view(key) == "vision.rope_theta")) {
      return;
    }
    if (it == fields.end()) throw Error(std::string("config section lacks field '") + key + "'");
    const T* stored = std::get_if<T>(&it->second);
    if (!stored) throw Error(std::string("config field '") + key + "' has the wrong type");
    value = *stored;
  });
  return config;
}

void validate_config(const ModelConfig& c) {
  auto fail = [](const std::string& m) { throw Error("invalid model config: " + m); };
  const auto& t = c.text;
  const auto& v = c.vision;
  auto positive = [&](int64_t x, const char* name, int64_t limit) {
    if (x <= 0 || x > limit) fail(std::string(name) + " = " + std::to_string(x) + " is out of range");
  };
  positive(t.hidden_size, "text.hidden_size", 1 << 16);
  positive(t.num_hidden_layers, "text.num_hidden_layers", 1024);
  positive(t.num_attention_heads, "text.num_attention_heads", 1024);
  positive(t.num_key_value_heads, "text.num_key_value_heads", 1024);
  positive(t.head_dim, "text.head_dim", 1024);
  positive(t.intermediate_size, "text.intermediate_size", 1 << 18);
  positive(t.vocab_size, "text.vocab_size", 1 << 24);
  if (t.num_attention_heads % t.num_key_value_heads) {
    fail("num_attention_heads must be a multiple of num_key_value_heads");
  }
  if (t.head_dim % 2) fail("text.head_dim must be even");
  int64_t sections = 0;
  for (int64_t s : t.mrope_section) {
    if (s < 0) fail("negative mrope_section entry");
    sections += s;
  }
  if (t.mrope_section.size() != 3 || sections != t.head_dim / 2) {
    fail("mrope_section must have 3 entries summing to head_dim / 2 = " + std::to_string(t.head_dim / 2));
  }
  if (!(t.rms_norm_eps > 0) || !(t.rope_theta > 0)) fail("rms_norm_eps and rope_theta must be positive");
  if (t.hidden_act != "silu") fail("text.hidden_act '" + t.hidden_act + "' is not supported (silu only)");
  if (!t.mrope_interleaved) fail("text.mrope_interleaved = false (chunked MRoPE) is not supported");
  positive(v.depth, "vision.depth", 1024);
  positive(v.hidden_size, "vision.hidden_size", 1 << 16);
  positive(v.num_heads, "vision.num_heads", 1024);
  positive(v.intermediate_size, "vision.intermediate_size", 1 << 18);
  positive(v.patch_size, "vision.patch_size", 1024);
  positive(v.temporal_patch_size, "vision.temporal_patch_size", 64);
  positive(v.spatial_merge_size, "vision.spatial_merge_size", 64);
  positive(v.out_hidden_size, "vision.out_hidden_size", 1 << 16);
  positive(v.num_position_embeddings, "vision.num_position_embeddings", 1 << 24);
  if (v.in_channels != 3) fail("vision.in_channels must be 3");
  if (v.hidden_size % v.num_heads) fail("vision.hidden_size must be a multiple of vision.num_heads");
  if ((v.hidden_size / v.num_heads) % 4) fail("vision head_dim must be a multiple of 4 (2D rotary)");
  int64_t side = int64_t(std::llround(std::sqrt(double(v.num_position_embeddings))));
  if (side * side != v.num_position_embeddings) fail("vision.num_position_embeddings must be a square");
  if (v.out_hidden_size != t.hidden_size) fail("vision.out_hidden_size must equal text.hidden_size");
  for (int64_t idx : v.deepstack_visual_indexes) {
    if (idx < 0 || idx >= v.depth) fail("deepstack index " + std::to_string(idx) + " is outside the vision depth");
  }
  if (int64_t(v.deepstack_visual_indexes.size()) > t.num_hidden_layers) {
    fail("more DeepStack features than text layers");
  }
  if (v.hidden_act != "gelu_pytorch_tanh") fail("vision.hidden_act '" + v.hidden_act + "' is not supported");
  if (!(v.rope_theta > 0) || !std::isfinite(v.rope_theta)) fail("vision.rope_theta must be positive");
  const auto& p = c.preprocess;
  if (p.patch_size != v.patch_size || p.merge_size != v.spatial_merge_size ||
      p.temporal_patch_size != v.temporal_patch_size) {
    fail("preprocessor patch/merge/temporal sizes disagree with the vision config");
  }
  if (p.min_pixels <= 0 || p.max_pixels < p.min_pixels) fail("preprocess pixel limits are inconsistent");
  if (p.image_mean.size() != 3 || p.image_std.size() != 3) fail("image_mean/image_std need 3 values");
  for (double s : p.image_std) {
    if (!(s > 0)) fail("image_std must be positive");
  }
  auto in_vocab = [&](int64_t id, const char* name) {
    if (id < 0 || id >= t.vocab_size) fail(std::string(name) + " is outside the vocabulary");
  };
  in_vocab(c.tokens.image_token_id, "image_token_id");
  in_vocab(c.tokens.vision_start_token_id, "vision_start_token_id");
  in_vocab(c.tokens.vision_end_token_id, "vision_end_token_id");
  for (int64_t id : c.generation.eos_token_ids) in_vocab(id, "eos_token_id");
  if (!(c.task.volume_x_max > c.task.volume_x_min) || !(c.task.volume_y_max > c.task.volume_y_min) ||
      !(c.task.volume_z_max > c.task.volume_z_min)) {
    fail("the interaction volume must have positive extent on every axis");
  }
  if (!(c.task.unified_focal > 0) || !std::isfinite(c.task.unified_focal)) fail("task.unified_focal must be positive");
  if (c.task.task_min_pixels <= 0 || c.task.task_max_pixels < c.task.task_min_pixels) {
    fail("task pixel limits are inconsistent");
  }
  if (c.task.bin_decoding != "argmax" && c.task.bin_decoding != "median") {
    fail("task.bin_decoding must be \"argmax\" or \"median\", got \"" + c.task.bin_decoding + "\"");
  }
}

std::vector<std::pair<std::string, std::string>> describe_config(const ModelConfig& config) {
  std::vector<std::pair<std::string, std::string>> out;
  ModelConfig copy = config;
  visit_fields(copy, [&](const char* key, auto& value) { out.emplace_back(key, to_text(value)); });
  return out;
}

}  // namespace taihri
