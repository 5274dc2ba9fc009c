// Arbitrary bytes through the demo model's tokenizer (TAIHRI's added tokens included): encoding
// (valid UTF-8 or a clear error), decoding the ids back to the same text, and the streaming
// decoder, which must emit exactly what decode does, whatever ids arrive.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "taihri/error.h"
#include "tokenizer/tokenizer.h"
#include "tokenizer/unicode.h"

namespace {

const taihri::tok::Tokenizer& demo_tokenizer() {
  static const auto tokenizer = taihri::tok::Tokenizer::from_json_file(TAIHRI_DEMO_TOKENIZER);
  return tokenizer;
}

// Ids from pairs of bytes, mostly tokens, some just beyond the vocabulary.
std::vector<int32_t> ids_of(std::string_view bytes, int32_t vocabulary) {
  std::vector<int32_t> ids;
  for (size_t i = 0; i + 1 < bytes.size(); i += 2) {
    const uint32_t value = uint32_t(uint8_t(bytes[i])) << 8 | uint8_t(bytes[i + 1]);
    ids.push_back(int32_t(value % uint32_t(vocabulary + 8)));
  }
  return ids;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto& tokenizer = demo_tokenizer();
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    // Byte-level BPE loses nothing but what NFC normalizes away.
    const std::string decoded = tokenizer.decode(tokenizer.encode(text));
    if (decoded != (tokenizer.normalizes_nfc() ? taihri::tok::unicode::nfc(text) : std::string(text))) std::abort();
  } catch (const taihri::Error&) {
  }
  const bool skip_special = size > 0 && (data[0] & 1);
  std::vector<int32_t> ids = ids_of(text, tokenizer.size());
  try {
    tokenizer.decode(ids, skip_special);
  } catch (const taihri::Error&) {
  }
  std::erase_if(ids, [&](int32_t id) { return !tokenizer.is_token(id); });
  taihri::tok::StreamingDecoder stream(tokenizer, skip_special);
  std::string streamed;
  for (int32_t id : ids) streamed += stream.push(id);
  streamed += stream.flush();
  if (streamed != tokenizer.decode(ids, skip_special)) std::abort();
  return 0;
}
