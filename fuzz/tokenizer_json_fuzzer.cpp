// tokenizer.json text (what `taihri convert` embeds and `--tokenizer` names): loading it, and the
// blob a loaded tokenizer writes must load back to the same vocabulary.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "taihri/error.h"
#include "tokenizer/tokenizer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto tokenizer = taihri::tok::Tokenizer::from_json_text(text, "fuzz-tokenizer.json");
    const auto reloaded = taihri::tok::Tokenizer::from_blob(tokenizer.to_blob());
    if (reloaded.size() != tokenizer.size() || reloaded.to_blob() != tokenizer.to_blob()) std::abort();
  } catch (const taihri::Error&) {
  }
  return 0;
}
