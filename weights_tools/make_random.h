// Full-size models with random weights, for speed and memory measurements where the real
// checkpoint cannot be had. Shapes come from a preset; values have the scale of trained weights.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "weights_tools/storage_policy.h"

namespace taihri {

struct RandomModelOptions {
  std::string preset = "tiny";  // weights_tools/presets.h
  WeightScheme weights = WeightScheme::kBF16;  // weights_tools/storage_policy.h
  std::string tokenizer;        // tokenizer.json to embed
  uint64_t seed = 1;
  std::function<void(size_t, size_t)> progress;
};

struct RandomModelSummary {
  size_t tensors = 0;
  uint64_t bytes = 0;
  double seconds = 0;
  int64_t vocab_size = 0;
};

// Writes the model to `out_path` in pieces of a few MiB, so memory stays bounded whatever the size.
RandomModelSummary make_random_model(const std::string& out_path, const RandomModelOptions& options);

}  // namespace taihri
