// Sessions on the tiny random models (stock and TAIHRI vocabularies) and a small request on the
// fixture image, shared by the session tests.
#pragma once

#include <string>

#include "runtime/image/image.h"
#include "taihri/session.h"

namespace taihri {

inline const std::string kImage = std::string(TAIHRI_SHARED_DIR) + "/fixtures/qwen3vl-tiny/image.png";

Session& stock_session();
Session& taihri_vocab_session();
const RgbImage& image();
// The fixture image at f = 500 becomes 640x448 after focal unification, and the pixel limit
// keeps the vision encoder cheap.
Request small_request();

}  // namespace taihri
