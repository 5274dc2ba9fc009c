#include "weights_tools/convert.h"

#include <chrono>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>

#include "kernels/matmul.h"
#include "kernels/ops.h"
#include "runtime/model/tensor_table.h"
#include "taihri/error.h"
#include "tokenizer/tokenizer.h"
#include "weights_tools/hf_config.h"
#include "weights_tools/model_writer.h"
#include "weights_tools/safetensors.h"
#include "weights_tools/storage_policy.h"

namespace taihri {

std::string normalize_tensor_name(const std::string& name) {
  auto starts = [&](const char* p) { return name.rfind(p, 0) == 0; };
  if (starts("model.visual.") || starts("model.language_model.") || name == "lm_head.weight") return name;
  if (starts("visual.")) return "model." + name;
  if (starts("model.")) return "model.language_model." + name.substr(6);
  return name;
}

namespace {

kernels::WeightFormat weight_format(DType dtype) {
  switch (dtype) {
    case DType::F32: return kernels::WeightFormat::F32;
    case DType::BF16: return kernels::WeightFormat::BF16;
    case DType::Q8_0: return kernels::WeightFormat::Q8_0;
    case DType::Q4_0: return kernels::WeightFormat::Q4_0;
    default: break;
  }
  throw Error(std::string("no packed format for ") + dtype_name(dtype));
}

// Converts one checkpoint tensor to `target` (F32 or BF16). bf16 -> f32 and f16 -> f32 are exact;
// narrowing rounds to nearest even.
std::vector<uint8_t> convert_tensor(const StTensor& t, DType target) {
  size_t n = t.bytes.size() / st_dtype_size(t.dtype);
  std::vector<uint8_t> out(n * dtype_element_size(target));
  const uint8_t* src = t.bytes.data();
  auto load = [&](size_t i) -> float {
    uint16_t h;
    switch (t.dtype) {
      case StDType::F32: {
        float f;
        std::memcpy(&f, src + 4 * i, 4);
        return f;
      }
      case StDType::BF16:
        std::memcpy(&h, src + 2 * i, 2);
        return kernels::bf16_to_f32(h);
      case StDType::F16:
        std::memcpy(&h, src + 2 * i, 2);
        return kernels::f16_to_f32(h);
    }
    return 0.f;
  };
  if (target == DType::BF16 && t.dtype == StDType::BF16) {
    std::memcpy(out.data(), src, out.size());
  } else if (target == DType::F32) {
    for (size_t i = 0; i < n; ++i) {
      float f = load(i);
      std::memcpy(out.data() + 4 * i, &f, 4);
    }
  } else if (target == DType::BF16) {
    for (size_t i = 0; i < n; ++i) {
      uint16_t h = kernels::f32_to_bf16(load(i));
      std::memcpy(out.data() + 2 * i, &h, 2);
    }
  } else {
    throw Error(std::string("conversion to ") + dtype_name(target) + " is not supported");
  }
  return out;
}

std::string shape_text(const std::vector<int64_t>& s) {
  std::string r = "[";
  for (size_t i = 0; i < s.size(); ++i) r += (i ? ", " : "") + std::to_string(s[i]);
  return r + "]";
}

ConvertSummary convert_into(const std::string& hf_dir, const ConvertOptions& options, ModelWriter& writer) {
  namespace fs = std::filesystem;
  auto start = std::chrono::steady_clock::now();
  if (!fs::is_directory(hf_dir)) throw Error("'" + hf_dir + "' is not a folder");
  ConvertSummary summary;
  ModelConfig config = read_hf_config(hf_dir);

  std::shared_ptr<const tok::Tokenizer> tokenizer = options.loaded_tokenizer;
  if (!tokenizer) {
    std::string tok_path = options.tokenizer;
    if (tok_path.empty()) {
      fs::path own = fs::path(hf_dir) / "tokenizer.json";
      if (fs::exists(own)) {
        tok_path = own.string();
      } else if (!options.fallback_tokenizer.empty() && fs::exists(options.fallback_tokenizer)) {
        tok_path = options.fallback_tokenizer;
        summary.notes.push_back("no tokenizer.json in '" + hf_dir + "': embedded " + tok_path);
      } else {
        throw Error("'" + hf_dir + "' has no tokenizer.json; pass --tokenizer <tokenizer.json>");
      }
    }
    tokenizer = std::make_shared<const tok::Tokenizer>(tok::Tokenizer::from_json_file(tok_path));
  }
  if (tokenizer->size() > config.text.vocab_size) {
    throw Error("the tokenizer defines ids up to " + std::to_string(tokenizer->size() - 1) + " but the model has only " +
                std::to_string(config.text.vocab_size) + " embedding rows");
  }

  Checkpoint ckpt = Checkpoint::open_dir(hf_dir);
  std::map<std::string, const StTensor*> by_name;
  for (const auto& [name, t] : ckpt.tensors()) {
    std::string norm = normalize_tensor_name(name);
    if (!by_name.emplace(norm, &t).second) {
      throw Error("tensor '" + norm + "' appears under two names in the checkpoint");
    }
  }
  std::vector<TensorSpec> specs = expected_tensors(config);
  std::set<std::string> expected_names;
  std::vector<std::string> missing, mismatched;
  for (const auto& s : specs) {
    expected_names.insert(s.name);
    auto it = by_name.find(s.name);
    if (it == by_name.end()) {
      missing.push_back(s.name);
    } else if (it->second->shape != s.shape) {
      mismatched.push_back(s.name + " is " + shape_text(it->second->shape) + ", the config needs " + shape_text(s.shape));
    }
  }
  std::vector<std::string> unexpected;
  for (const auto& [name, t] : by_name) {
    if (expected_names.count(name)) continue;
    if (name == "lm_head.weight" && config.text.tie_word_embeddings) {
      summary.notes.push_back("lm_head.weight ignored: the config ties it to embed_tokens");
      continue;
    }
    unexpected.push_back(name);
  }
  auto list = [](const std::vector<std::string>& v) {
    std::string r;
    for (size_t i = 0; i < v.size() && i < 8; ++i) r += (i ? "; " : "") + v[i];
    if (v.size() > 8) r += "; ... (" + std::to_string(v.size()) + " in all)";
    return r;
  };
  if (!missing.empty()) throw Error("checkpoint lacks tensors the config needs: " + list(missing));
  if (!mismatched.empty()) throw Error("tensor shapes disagree with config.json: " + list(mismatched));
  if (!unexpected.empty()) throw Error("checkpoint has tensors this architecture does not use: " + list(unexpected));

  std::vector<uint8_t> blob = tokenizer->to_blob();
  writer.begin(config, blob);
  for (size_t i = 0; i < specs.size(); ++i) {
    const TensorSpec& s = specs[i];
    const StTensor& t = *by_name.at(s.name);
    const TensorStorage storage = storage_for(s, options.weights);
    if (storage.packed()) {
      std::vector<uint8_t> values = convert_tensor(t, DType::F32);
      const int64_t rows = s.shape[0];
      const int64_t cols = rows ? int64_t(values.size() / sizeof(float)) / rows : 0;
      const kernels::PackedWeight packed = kernels::PackedWeight::quantize(
          weight_format(storage.dtype), reinterpret_cast<const float*>(values.data()), rows, cols);
      writer.add_tensor(s.name, storage.dtype, s.shape, {packed.data(), size_t(packed.bytes())},
                        storage.layout, storage.layout_param);
      summary.bytes += packed.bytes();
    } else {
      std::vector<uint8_t> bytes = convert_tensor(t, storage.dtype);
      writer.add_tensor(s.name, storage.dtype, s.shape, bytes);
      summary.bytes += bytes.size();
    }
    if (options.progress) options.progress(i + 1, specs.size());
  }
  summary.tensors = specs.size();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace

ConvertSummary convert_hf_to_file(const std::string& hf_dir, const std::string& out_path,
                                  const ConvertOptions& options) {
  ModelWriter writer = ModelWriter::to_file(out_path);
  ConvertSummary summary = convert_into(hf_dir, options, writer);
  writer.finish();
  return summary;
}

ModelFile convert_hf_in_memory(const std::string& hf_dir, const ConvertOptions& options, ConvertSummary* summary) {
  ModelWriter writer = ModelWriter::to_memory();
  ConvertSummary s = convert_into(hf_dir, options, writer);
  if (summary) *summary = s;
  return ModelFile::from_bytes(writer.finish(), hf_dir + " (converted in memory)");
}

}  // namespace taihri
