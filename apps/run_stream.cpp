#include "apps/run_stream.h"

#include <fstream>
#include <iterator>
#include <string>

#include "apps/request_json.h"
#include "apps/serve/image_bytes.h"

namespace taihri::app {

namespace {

std::string read_image_file(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw RequestError("invalid_image", "image '" + path + "' cannot be read (missing or unreadable)");
  return std::string(std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>());
}

std::string answer_line(Session& session, const std::string& line, Json& id) {
  Json body = parse_json_bounded(line);
  id = request_id(body);
  ParsedRequest parsed = parse_request(body, ImageSource::kBytesOrPath);
  if (parsed.image_path.has_value() == parsed.image_bytes.has_value()) {
    throw RequestError("invalid_request", "give exactly one of image (a path) or image_base64");
  }
  std::string bytes;
  if (parsed.image_path) {
    bytes = read_image_file(*parsed.image_path);
    parsed.result_options.image = *parsed.image_path;
  }
  RgbImage image;
  try {
    image = decode_image(parsed.image_path ? bytes : *parsed.image_bytes);
  } catch (const RequestError& e) {
    if (!parsed.image_path) throw;
    throw RequestError(e.code(), "image '" + *parsed.image_path + "': " + e.what());
  }
  parsed.request.image = {image.pixels.data(), image.width, image.height, image.stride, ImageLayout::kRgb8};
  return answer_json(session.run(parsed.request), parsed, -1);
}

}  // namespace

int run_stream(Session& session, std::istream& in, std::FILE* out) {
  int failures = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    Json id = nullptr;
    std::string answer;
    try {
      answer = answer_line(session, line, id);
    } catch (const RequestError& e) {
      answer = error_json(e.code(), e.what(), id).dump(-1, ' ', false, Json::error_handler_t::replace);
      ++failures;
    } catch (const Error& e) {
      answer = error_json("invalid_request", e.what(), id).dump(-1, ' ', false, Json::error_handler_t::replace);
      ++failures;
    }
    std::fprintf(out, "%s\n", answer.c_str());
    std::fflush(out);
  }
  return failures;
}

}  // namespace taihri::app
