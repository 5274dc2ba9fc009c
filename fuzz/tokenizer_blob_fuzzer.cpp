// The tokenizer section of a .taihri file on its own (its own version, sizes and checksum), and
// decoding every id of whatever loads.
#include <cstddef>
#include <cstdint>
#include <span>

#include "taihri/error.h"
#include "tokenizer/tokenizer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const auto tokenizer = taihri::tok::Tokenizer::from_blob(std::span<const uint8_t>(data, size));
    for (int32_t id = 0; id < tokenizer.size() && id < 4096; ++id) {
      if (tokenizer.is_token(id)) tokenizer.token_bytes(id);
    }
  } catch (const taihri::Error&) {
  }
  return 0;
}
