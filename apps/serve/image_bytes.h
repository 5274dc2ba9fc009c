// Encoded images received as bytes (an upload, or base64 in a request), checked against the
// server's bounds before anything is decoded, so that a small file declaring 60000x60000 pixels
// (a decompression bomb) is refused instead of allocating gigabytes. The header reading and the
// decode are the CLI's (apps/image_file.h); this adds the limits and the request error codes.
#pragma once

#include <cstdint>
#include <string_view>

#include "apps/image_file.h"
#include "runtime/image/image.h"

namespace taihri::app {

// Bounds on what will be decoded: a camera frame of a robot is a few megapixels; these leave room
// for 8K frames while capping one decode at about 120 MB of pixels.
struct ImageLimits {
  int64_t max_side = 16384;
  int64_t max_pixels = 40'000'000;
};

// The format and size the header declares, against `limits`: RequestError "invalid_image" for
// bytes that are no PNG, JPEG, BMP or WebP (or a header cut short), "image_too_large" past the
// limits.
ImageHeader check_image_header(std::string_view bytes, const ImageLimits& limits = {});

// check_image_header, then decodes as `taihri run` reads files. Throws RequestError
// "invalid_image" when the bytes do not decode (truncated or corrupt).
RgbImage decode_image(std::string_view bytes, const ImageLimits& limits = {});

}  // namespace taihri::app
