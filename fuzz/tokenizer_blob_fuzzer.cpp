// The tokenizer section of a .taihri file on its own (its own version, sizes and checksum), and
// decoding every id of whatever loads. The size field and checksum are repaired first
// (checksum_repair.h).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "fuzz/checksum_repair.h"
#include "taihri/error.h"
#include "tokenizer/tokenizer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    std::vector<uint8_t> blob(data, data + size);
    taihri::fuzz::repair_tokenizer_blob(blob);
    const auto tokenizer = taihri::tok::Tokenizer::from_blob(blob);
    for (int32_t id = 0; id < tokenizer.size() && id < 4096; ++id) {
      if (tokenizer.is_token(id)) tokenizer.token_bytes(id);
    }
  } catch (const taihri::Error&) {
  }
  return 0;
}
