// Hugging Face Qwen3-VL checkpoint folder -> .taihri model file.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "runtime/model/model_file.h"
#include "tokenizer/tokenizer.h"
#include "weights_tools/storage_policy.h"

namespace taihri {

struct ConvertOptions {
  // How matrices are stored (per-tensor policy: weights_tools/storage_policy.h).
  WeightScheme weights = WeightScheme::kF32;
  // tokenizer.json to embed; empty: the folder's own, else `fallback_tokenizer`.
  std::string tokenizer;
  std::string fallback_tokenizer;
  // A tokenizer already loaded (takes precedence over the paths); lets callers that convert
  // many folders parse tokenizer.json once.
  std::shared_ptr<const tok::Tokenizer> loaded_tokenizer;
  // Called after each tensor with (done, total) tensor counts, for a progress bar.
  std::function<void(size_t, size_t)> progress;
};

struct ConvertSummary {
  size_t tensors = 0;
  uint64_t bytes = 0;
  double seconds = 0;
  std::vector<std::string> notes;  // things the user should know (fallback tokenizer, ignored tensors)
};

// Streams the checkpoint in `hf_dir` into `out_path` tensor by tensor (bounded memory).
// Throws taihri::Error on unsupported architectures, missing/unexpected tensors, shape
// mismatches with the config or unreadable files.
ConvertSummary convert_hf_to_file(const std::string& hf_dir, const std::string& out_path,
                                  const ConvertOptions& options);

// The same conversion into memory (verify-fixture, tests).
ModelFile convert_hf_in_memory(const std::string& hf_dir, const ConvertOptions& options,
                               ConvertSummary* summary = nullptr);

// The Hugging Face name of a tensor in the names this runtime uses: legacy `visual.*` and
// `model.layers.*` spellings map to `model.visual.*` and `model.language_model.*`.
std::string normalize_tensor_name(const std::string& name);

}  // namespace taihri
