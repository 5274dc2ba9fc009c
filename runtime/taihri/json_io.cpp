#include "runtime/taihri/json_io.h"

#include <algorithm>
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

std::string parser_detail(const nlohmann::json::exception& e) {
  std::string detail = e.what();
  if (const size_t bracket = detail.find("] "); detail.rfind("[json.exception.", 0) == 0 && bracket != std::string::npos) {
    detail = detail.substr(bracket + 2);
  }
  if (detail.rfind("parse error", 0) == 0) {
    if (const size_t colon = detail.find(": "); colon != std::string::npos) detail = detail.substr(colon + 2);
  }
  return detail;
}

nlohmann::json parse(std::string_view text, std::string_view source, std::string_view expected) {
  const std::string expecting = expected.empty() ? "" : "; expected " + std::string(expected);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte counts from 1 and points at the last byte read.
    const size_t end = std::min(text.size(), e.byte > 0 ? size_t(e.byte - 1) : size_t(0));
    size_t line = 1, column = 1;
    for (size_t i = 0; i < end; ++i) {
      if (text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    throw Error(std::string(source) + ":" + std::to_string(line) + ":" + std::to_string(column) +
                ": malformed JSON (" + parser_detail(e) + ")" + expecting);
  } catch (const nlohmann::json::exception& e) {
    // A number beyond double's range (1e999) is an out_of_range, not a parse_error.
    throw Error(std::string(source) + ": malformed JSON (" + parser_detail(e) + ")" + expecting);
  }
}

}  // namespace taihri::json_io
