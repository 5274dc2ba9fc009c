// The config.json of a Hugging Face checkpoint folder as `taihri convert` reads it: required keys,
// both rope spellings, TAIHRI's task keys, then the model config's own validation.
#include <cstddef>
#include <cstdint>

#include "fuzz/scratch_dir.h"
#include "taihri/error.h"
#include "weights_tools/hf_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto& dir = taihri::fuzz::scratch_dir();
  dir.write("config.json", data, size);
  try {
    taihri::read_hf_config(dir.path());
  } catch (const taihri::Error&) {
  }
  return 0;
}
