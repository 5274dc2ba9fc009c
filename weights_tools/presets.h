// Model configurations with the exact shapes of released checkpoints (spec/qwen3vl.md §0, §5),
// for random full-size models and load/speed benchmarks.
#pragma once

#include <string>
#include <vector>

#include "runtime/model/model_config.h"

namespace taihri {

// "qwen3vl-2b", "qwen3vl-4b" or "tiny" (the shapes of ../shared/fixtures/qwen3vl-tiny).
// Throws taihri::Error for other names.
ModelConfig preset_config(const std::string& name);
std::vector<std::string> preset_names();

}  // namespace taihri
