// Shared helpers of the tokenizer tests: the reference tokenizers, loaded once per process.
#pragma once

#include <string>

#include "tokenizer/tokenizer.h"

namespace taihri::tok::test {

inline std::string shared_path(const std::string& relative) {
  return std::string(TAIHRI_SHARED_DIR) + "/" + relative;
}

// tokenizer.json, tokenizer_legacy_merges.json and tokenizer_taihri.json of ../shared.
const Tokenizer& qwen3();
const Tokenizer& qwen3_legacy();
const Tokenizer& taihri();

std::string read_file(const std::string& path);

}  // namespace taihri::tok::test
