#include "runtime/taihri/json_io.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "taihri/error.h"

namespace taihri::json_io {

std::string read_text_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open " + path);
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error("cannot read " + path);
  return text.str();
}

nlohmann::json parse(std::string_view text, std::string_view source) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(std::string(source) + ": malformed JSON (" + e.what() + ")");
  }
}

std::array<double, 3> point3(const nlohmann::json& value, const std::string& what) {
  if (!value.is_array() || value.size() != 3) throw Error(what + " is not an [x, y, z] array");
  std::array<double, 3> p{};
  for (size_t i = 0; i < 3; ++i) {
    if (!value[i].is_number() || !std::isfinite(value[i].get<double>())) {
      throw Error(what + " has a non-finite or non-numeric coordinate");
    }
    p[i] = value[i].get<double>();
  }
  return p;
}

}  // namespace taihri::json_io
