// A request body of `taihri serve` (POST /v1/keypoints as application/json) and a line of
// `taihri run --stream`, up to the model: the bounded JSON parse and every field's checks either
// give a request or throw taihri::Error (the server's 400); nothing else may escape.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "apps/request_json.h"
#include "taihri/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using taihri::app::ImageSource;
  try {
    const taihri::app::Json body =
        taihri::app::parse_json_bounded(std::string_view(reinterpret_cast<const char*>(data), size));
    for (ImageSource images : {ImageSource::kBytesOnly, ImageSource::kBytesOrPath}) {
      try {
        taihri::app::parse_request(body, images);
      } catch (const taihri::Error&) {
      }
    }
  } catch (const taihri::Error&) {
  }
  return 0;
}
