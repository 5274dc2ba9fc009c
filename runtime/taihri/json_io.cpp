#include "runtime/taihri/json_io.h"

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
  } catch (const nlohmann::json::exception& e) {
    // Not only parse_error: a number beyond double's range (1e999) is an out_of_range.
    throw Error(std::string(source) + ": malformed JSON (" + e.what() + ")");
  }
}

}  // namespace taihri::json_io
