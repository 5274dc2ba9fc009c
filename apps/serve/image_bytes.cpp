#include "apps/serve/image_bytes.h"

#include <span>
#include <string>

#include "apps/request_json.h"

namespace taihri::app {

namespace {

std::span<const uint8_t> as_bytes(std::string_view bytes) {
  return {reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()};
}

}  // namespace

ImageHeader check_image_header(std::string_view bytes, const ImageLimits& limits) {
  ImageHeader header;
  try {
    header = read_image_header(as_bytes(bytes), "the image");
  } catch (const Error& e) {
    throw RequestError("invalid_image", e.what());
  }
  if (header.width == 0 || header.height == 0) {
    throw RequestError("invalid_image", std::string("the ") + header.format + " image declares a size of zero");
  }
  if (int64_t(header.width) > limits.max_side || int64_t(header.height) > limits.max_side ||
      int64_t(header.width * header.height) > limits.max_pixels) {
    throw RequestError("image_too_large", std::string("the ") + header.format + " image declares " +
                                              std::to_string(header.width) + "x" + std::to_string(header.height) +
                                              " pixels; this server decodes at most " +
                                              std::to_string(limits.max_side) + " a side and " +
                                              std::to_string(limits.max_pixels) + " in all");
  }
  return header;
}

RgbImage decode_image(std::string_view bytes, const ImageLimits& limits) {
  check_image_header(bytes, limits);
  try {
    return decode_image(as_bytes(bytes), "the image");
  } catch (const Error& e) {
    throw RequestError("invalid_image", e.what());
  }
}

}  // namespace taihri::app
