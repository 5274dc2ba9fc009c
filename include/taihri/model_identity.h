// Which model file produced an answer, so that logs and results from several robots can be told
// apart (the result JSON's runtime.model).
#pragma once

#include <string>

namespace taihri {

struct ModelIdentity {
  std::string file;          // the model file's name, without its folder
  std::string content_hash;  // 16 hex digits of a 64-bit hash of the whole file (not cryptographic)
};

}  // namespace taihri
