// Image bytes through the CLI's decoding (apps/image_file.h): the header sniffing and size bound,
// OpenCV's PNG/JPEG/BMP/WebP decoders and the conversion to RGB8.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "apps/image_file.h"
#include "taihri/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const taihri::RgbImage image = taihri::app::decode_image(std::span<const uint8_t>(data, size), "fuzz-image");
    if (image.width <= 0 || image.height <= 0 ||
        uint64_t(image.width) * uint64_t(image.height) > taihri::app::kMaxImagePixels) {
      std::abort();
    }
  } catch (const taihri::Error&) {
  }
  return 0;
}
