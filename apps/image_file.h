// Camera images as the CLI reads them: PNG, JPEG, BMP or WebP bytes, whose size is read from the
// format's own header and bounded before OpenCV decodes (and allocates) anything.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "runtime/image/image.h"

namespace taihri::app {

// 8192 x 8192: far beyond a robot camera, and what an RGB copy of it needs (192 MiB) stays
// affordable. OpenCV's own bound (2^30 pixels) lets a 100-byte header ask for gigabytes.
inline constexpr uint64_t kMaxImagePixels = uint64_t(8192) * 8192;

struct ImageHeader {
  const char* format = "";  // "PNG", "JPEG", "BMP", "WebP"
  uint64_t width = 0, height = 0;
};

// The format and size a file's first bytes declare. Throws taihri::Error naming `label` when the
// bytes are none of the four formats or their header is cut short.
ImageHeader read_image_header(std::span<const uint8_t> bytes, const std::string& label);

// Decodes the bytes to RGB8 (image.h's from_cv_mat). Throws taihri::Error naming `label` for an
// unknown format, a size of zero or over kMaxImagePixels, or bytes OpenCV cannot decode.
RgbImage decode_image(std::span<const uint8_t> bytes, const std::string& label);

// decode_image of a file's bytes ("-": standard input's); throws taihri::Error when it does not
// exist, is a folder or cannot be read.
RgbImage load_image_file(const std::string& path);

}  // namespace taihri::app
