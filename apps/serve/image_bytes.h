// Encoded images received as bytes (an upload, or base64 in a request): the size their header
// declares, read before anything is decoded, so that a small file declaring 60000x60000 pixels (a
// decompression bomb) is refused instead of allocating gigabytes; then the decode itself.
#pragma once

#include <cstdint>
#include <string_view>

#include "runtime/image/image.h"

namespace taihri::app {

enum class ImageFormat { kPng, kJpeg, kWebp };

struct ImageHeader {
  ImageFormat format = ImageFormat::kPng;
  int64_t width = 0;
  int64_t height = 0;
};

// The format and declared size of PNG (IHDR), JPEG (the first SOFn frame header) or WebP (VP8,
// VP8L or VP8X) bytes. Throws RequestError "invalid_image" for any other format or a header that
// is cut short or declares a zero size.
ImageHeader read_image_header(std::string_view bytes);

// Bounds on what will be decoded: a camera frame of a robot is a few megapixels; these leave room
// for 8K frames while capping one decode at about 120 MB of pixels.
struct ImageLimits {
  int64_t max_side = 16384;
  int64_t max_pixels = 40'000'000;
};

// read_image_header, then the declared size against `limits`: RequestError "image_too_large".
ImageHeader check_image_header(std::string_view bytes, const ImageLimits& limits = {});

// check_image_header, then decodes as
// `taihri run` reads files (cv::IMREAD_UNCHANGED, then taihri::from_cv_mat). Throws RequestError
// "invalid_image" when the bytes do not decode (truncated or corrupt).
RgbImage decode_image(std::string_view bytes, const ImageLimits& limits = {});

}  // namespace taihri::app
