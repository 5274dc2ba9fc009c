#include "apps/run_stream.h"

#include <fstream>
#include <map>
#include <utility>
#include <vector>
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

// Each stream's smoothers, one per question index.
using Smoothers = std::map<std::pair<std::string, size_t>, KeypointSmoother>;

std::vector<std::string> answer_line(Session& session, const std::string& line, Json& id, const StreamOptions& options,
                                     Smoothers& smoothers) {
  Json body = parse_json_bounded(line);
  id = request_id(body);
  ParsedRequest parsed = parse_request(body, ImageSource::kBytesOrPath);
  parsed.result_options.full_precision = options.full_precision;
  if (parsed.image_path.has_value() == parsed.image_bytes.has_value()) {
    throw RequestError("invalid_request", "give exactly one of image (a path) or image_base64");
  }
  if (options.smoothing && !parsed.timestamp_ms) {
    throw RequestError("invalid_request", "timestamp_ms is missing: --smooth times each stream's frames by it");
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
  AnsweredRequest answered = answer_request(session, parsed, image);
  std::vector<std::string> lines;
  for (size_t i = 0; i < answered.results.size(); ++i) {
    Json last = Json::object();
    if (options.smoothing) {
      ResultJsonOptions raw_options = answered.json[i];
      raw_options.indent = -1;
      const Json raw = Json::parse(result_to_json(answered.results[i], raw_options));
      last["raw"] = {{"keypoints_2d", raw["keypoints_2d"]}, {"keypoints_3d", raw["keypoints_3d"]}};
      auto smoother = smoothers.try_emplace({parsed.stream, i}, *options.smoothing, options.smooth_reset).first;
      smoother->second.apply(answered.results[i].keypoints, *parsed.timestamp_ms);
    }
    lines.push_back(answer_json(answered.results[i], parsed, answered.json[i], -1, last));
  }
  return lines;
}

}  // namespace

int run_stream(Session& session, std::istream& in, std::FILE* out, const StreamOptions& options) {
  int failures = 0;
  Smoothers smoothers;
  for (std::string line; std::getline(in, line);) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    Json id = nullptr;
    std::vector<std::string> answers;
    try {
      answers = answer_line(session, line, id, options, smoothers);
    } catch (const RequestError& e) {
      answers = {error_json(e.code(), e.what(), id).dump(-1, ' ', false, Json::error_handler_t::replace)};
      ++failures;
    } catch (const Error& e) {
      answers = {error_json("invalid_request", e.what(), id).dump(-1, ' ', false, Json::error_handler_t::replace)};
      ++failures;
    }
    for (const std::string& answer : answers) std::fprintf(out, "%s\n", answer.c_str());
    std::fflush(out);
  }
  return failures;
}

}  // namespace taihri::app
