// Hugging Face config files of a Qwen3-VL folder -> ModelConfig.
#pragma once

#include <string>

#include "runtime/model/model_config.h"

namespace taihri {

// Reads config.json (transformers 4.57 `rope_scaling` and 5.x `rope_parameters` spellings),
// preprocessor_config.json and generation_config.json when present. Throws taihri::Error for
// unsupported architectures or missing required keys.
ModelConfig read_hf_config(const std::string& dir);

}  // namespace taihri
