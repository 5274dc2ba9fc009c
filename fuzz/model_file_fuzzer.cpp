// A .taihri file's bytes (header, config section, tensor index, tokenizer blob) through what
// Session::open does with them before the first request: ModelFile's checks, the typed tensor
// views, the decoder's and the vision encoder's tensor lookups and the embedded tokenizer. The
// checksums are repaired first (checksum_repair.h).
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "fuzz/checksum_repair.h"
#include "runtime/model/model_file.h"
#include "runtime/model/weights.h"
#include "runtime/qwen3vl/text.h"
#include "runtime/qwen3vl/vision.h"
#include "taihri/error.h"
#include "tokenizer/tokenizer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    auto repaired = std::make_shared<std::vector<uint8_t>>(data, data + size);
    taihri::fuzz::repair_model_file(*repaired);
    std::shared_ptr<const std::vector<uint8_t>> bytes = std::move(repaired);
    const taihri::ModelFile file = taihri::ModelFile::from_bytes(bytes, "fuzz.taihri");
    if (!file.tokenizer_section().empty()) taihri::tok::Tokenizer::from_blob(file.tokenizer_section());
    const taihri::Weights weights(file);
    const taihri::TextSession text(weights);
    const taihri::VisionEncoder vision(weights);
  } catch (const taihri::Error&) {
  }
  return 0;
}
