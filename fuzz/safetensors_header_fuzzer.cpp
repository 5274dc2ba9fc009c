// A model.safetensors as `taihri convert` opens it from a checkpoint folder: the 8-byte header
// length, the JSON header and every tensor's dtype, shape and data offsets against the file.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "fuzz/scratch_dir.h"
#include "taihri/error.h"
#include "weights_tools/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto& dir = taihri::fuzz::scratch_dir();
  dir.write("model.safetensors", data, size);
  try {
    const taihri::Checkpoint checkpoint = taihri::Checkpoint::open_dir(dir.path());
    for (const auto& [name, tensor] : checkpoint.tensors()) {
      uint64_t numel = 1;
      for (int64_t d : tensor.shape) {
        if (d < 0) std::abort();
        numel *= uint64_t(d);
      }
      if (tensor.bytes.size() != numel * taihri::st_dtype_size(tensor.dtype)) std::abort();
      if (tensor.bytes.size() > size) std::abort();
    }
  } catch (const taihri::Error&) {
  }
  return 0;
}
