#include "apps/request_json.h"

#include <array>
#include <cmath>
#include <limits>
#include <set>

#include "runtime/taihri/json_io.h"
#include "taihri/geometry.h"
#include "taihri/keypoints.h"
#include "taihri/robot_frame.h"

namespace taihri::app {

namespace {

RequestError invalid(const std::string& message) { return RequestError("invalid_request", message); }

// The library's own checks (joint names, tasks, intrinsics, extrinsics) throw taihri::Error with a
// good message; this names the request field it came from and marks it a client mistake.
template <typename Fn>
decltype(auto) checked(const std::string& field, Fn&& fn) {
  try {
    return fn();
  } catch (const RequestError&) {
    throw;
  } catch (const Error& e) {
    throw invalid(field + ": " + e.what());
  }
}

void reject_unknown_keys(const Json& object, const std::string& where, const std::set<std::string>& known) {
  for (const auto& item : object.items()) {
    if (known.count(item.key())) continue;
    std::string list;
    for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
    throw invalid(where + ": unknown key '" + item.key() + "' (known: " + list + ")");
  }
}

double number_field(const Json& object, const std::string& key, const std::string& where) {
  const Json& v = object.at(key);
  if (!v.is_number()) throw invalid(where + "." + key + " must be a number, not " + v.type_name());
  return v.get<double>();
}

int64_t count_field(const Json& object, const std::string& key, int64_t max) {
  const Json& v = object.at(key);
  if (!v.is_number_integer()) throw invalid("options." + key + " must be an integer, not " + std::string(v.type_name()));
  if (v.is_number_unsigned() ? v.get<uint64_t>() > uint64_t(max) : (v.get<int64_t>() < 0 || v.get<int64_t>() > max)) {
    throw invalid("options." + key + " must be between 0 and " + std::to_string(max));
  }
  return v.get<int64_t>();
}

std::string string_field(const Json& object, const std::string& key, const std::string& where) {
  const Json& v = object.at(key);
  if (!v.is_string()) throw invalid(where + key + " must be a string, not " + v.type_name());
  return v.get<std::string>();
}

Intrinsics parse_intrinsics(const Json& j) {
  if (!j.is_object()) throw invalid("intrinsics must be an object {fx, fy, cx, cy}, not " + std::string(j.type_name()));
  reject_unknown_keys(j, "intrinsics", {"fx", "fy", "cx", "cy"});
  for (const char* key : {"fx", "cx", "cy"}) {
    if (!j.contains(key)) throw invalid(std::string("intrinsics.") + key + " is missing");
  }
  Intrinsics k;
  k.fx = number_field(j, "fx", "intrinsics");
  k.fy = j.contains("fy") ? number_field(j, "fy", "intrinsics") : k.fx;
  k.cx = number_field(j, "cx", "intrinsics");
  k.cy = number_field(j, "cy", "intrinsics");
  checked("intrinsics", [&] { validate_intrinsics(k); });
  return k;
}

std::vector<std::string> parse_keypoints(const Json& j) {
  if (!j.is_array() || j.empty()) throw invalid("keypoints must be a non-empty list of joint names");
  std::vector<std::string> names;
  std::set<int> seen;
  for (const Json& item : j) {
    if (!item.is_string()) throw invalid("keypoints must list joint names (strings), found " + std::string(item.type_name()));
    int id = checked("keypoints", [&] { return joint_index(item.get<std::string>()); });
    if (!seen.insert(id).second) throw invalid("keypoints: '" + item.get<std::string>() + "' is listed twice");
    names.emplace_back(kJointNames[size_t(id)]);
  }
  return names;
}

void parse_options(const Json& j, RequestOptions& o) {
  if (!j.is_object()) throw invalid("options must be an object, not " + std::string(j.type_name()));
  reject_unknown_keys(j, "options", {"box", "max_new_tokens", "repetition_penalty", "crop", "bin_decoding", "any_order"});
  if (j.contains("box")) {
    std::string box = string_field(j, "box", "options.");
    if (box == "on") o.box = BoxMode::kOn;
    else if (box == "off") o.box = BoxMode::kOff;
    else if (box == "optional") o.box = BoxMode::kOptional;
    else throw invalid("options.box must be \"on\", \"off\" or \"optional\", not \"" + box + "\"");
  }
  // Bounded so that a request cannot ask for more work than any real answer needs.
  if (j.contains("max_new_tokens")) o.max_new_tokens = count_field(j, "max_new_tokens", 8192);
  if (j.contains("crop")) o.crop = int(count_field(j, "crop", 1 << 16));
  if (j.contains("repetition_penalty")) {
    double p = number_field(j, "repetition_penalty", "options");
    if (!(p > 0) || !std::isfinite(p)) throw invalid("options.repetition_penalty must be a positive number");
    o.repetition_penalty = p;
  }
  if (j.contains("bin_decoding")) {
    std::string b = string_field(j, "bin_decoding", "options.");
    if (b == "argmax") o.bin_decoding = BinDecoding::kArgmax;
    else if (b == "median") o.bin_decoding = BinDecoding::kMedian;
    else throw invalid("options.bin_decoding must be \"argmax\" or \"median\", not \"" + b + "\"");
  }
  if (j.contains("any_order")) {
    if (!j["any_order"].is_boolean()) throw invalid("options.any_order must be true or false");
    o.any_order = j["any_order"].get<bool>();
  }
}

}  // namespace

Json parse_json_bounded(std::string_view text, int max_depth) {
  auto depth_guard = [max_depth](int depth, Json::parse_event_t event, Json&) {
    if ((event == Json::parse_event_t::object_start || event == Json::parse_event_t::array_start) &&
        depth >= max_depth) {
      throw RequestError("invalid_json", "the JSON is nested deeper than " + std::to_string(max_depth) + " levels");
    }
    return true;
  };
  try {
    return Json::parse(text.begin(), text.end(), depth_guard);
  } catch (const Json::exception& e) {
    // Not only parse_error: a number beyond double's range (1e999) is an out_of_range, which
    // escaped here and ended a --stream process (request_json_fuzzer).
    throw RequestError("invalid_json", "the request is not valid JSON: " + json_io::parser_detail(e));
  }
}

Json request_id(const Json& body) {
  if (body.is_object() && body.contains("id") && (body["id"].is_string() || body["id"].is_number())) return body["id"];
  return nullptr;
}

// prompt, keypoints or task (exactly one) of a request or of one of its questions.
ParsedQuestion parse_question(const Json& body, const std::string& where) {
  int instructions = int(body.contains("prompt")) + int(body.contains("keypoints")) + int(body.contains("task"));
  if (instructions != 1) {
    throw invalid(where + "give exactly one of prompt, keypoints or task (found " + std::to_string(instructions) + ")");
  }
  ParsedQuestion q;
  if (body.contains("prompt")) {
    q.question.instruction = string_field(body, "prompt", where);
    if (q.question.instruction.find_first_not_of(" \t\r\n") == std::string::npos) throw invalid(where + "prompt is empty");
  } else if (body.contains("keypoints")) {
    q.question.joints = parse_keypoints(body["keypoints"]);
  } else {
    std::string task = string_field(body, "task", where);
    q.task = &checked(where + "task", [&]() -> const TaskAffordance& { return find_task(task); });
    for (int id : q.task->joints) q.question.joints.emplace_back(kJointNames[size_t(id)]);
  }
  return q;
}

// At most this many questions on one frame: each is a decoder run.
constexpr size_t kMaxQuestions = 16;

ParsedRequest parse_request(const Json& body, ImageSource images) {
  if (!body.is_object()) throw invalid("the request must be a JSON object, not " + std::string(body.type_name()));
  std::set<std::string> known = {"id", "image_base64", "intrinsics", "camera_info", "prompt", "keypoints", "task",
                                 "questions", "extrinsics", "options"};
  if (images == ImageSource::kBytesOrPath) known.insert({"image", "stream", "timestamp_ms"});
  reject_unknown_keys(body, "request", known);
  ParsedRequest parsed;
  if (body.contains("id")) {
    if (!body["id"].is_string() && !body["id"].is_number()) throw invalid("id must be a string or a number");
    parsed.id = body["id"];
  }
  if (body.contains("image")) parsed.image_path = string_field(body, "image", "");
  if (body.contains("image_base64")) {
    parsed.image_bytes = decode_base64(string_field(body, "image_base64", ""), "image_base64");
  }
  Request& request = parsed.request;
  if (body.contains("intrinsics") == body.contains("camera_info")) {
    throw invalid("give the camera as intrinsics {fx, fy, cx, cy} or as camera_info, exactly one of them");
  }
  if (body.contains("intrinsics")) {
    request.intrinsics = parse_intrinsics(body["intrinsics"]);
  } else {
    const Json& c = body["camera_info"];
    if (!c.is_object() && !c.is_string()) {
      throw invalid("camera_info must be a JSON camera {fx, fy, cx, cy[, width, height]} or a calibration file's text");
    }
    parsed.camera_info = checked("camera_info", [&] { return parse_camera_info(c.is_string() ? c.get<std::string>() : c.dump(), "camera_info"); });
  }
  if (body.contains("options")) parse_options(body["options"], request.options);
  if (body.contains("questions")) {
    if (body.contains("prompt") || body.contains("keypoints") || body.contains("task")) {
      throw invalid("give questions or one prompt, keypoints or task, not both");
    }
    const Json& list = body["questions"];
    if (!list.is_array() || list.empty() || list.size() > kMaxQuestions) {
      throw invalid("questions must be a list of 1 to " + std::to_string(kMaxQuestions) + " questions");
    }
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string where = "questions[" + std::to_string(i) + "].";
      if (!list[i].is_object()) throw invalid(where.substr(0, where.size() - 1) + " must be an object");
      reject_unknown_keys(list[i], where.substr(0, where.size() - 1), {"prompt", "keypoints", "task", "options"});
      ParsedQuestion q = parse_question(list[i], where);
      q.question.options = request.options;
      if (list[i].contains("options")) parse_options(list[i]["options"], q.question.options);
      parsed.questions.push_back(std::move(q));
    }
  } else {
    ParsedQuestion q = parse_question(body, "");
    request.instruction = q.question.instruction;
    request.joints = q.question.joints;
    parsed.result_options.task = q.task;
  }
  if (body.contains("extrinsics")) {
    parsed.result_options.extrinsics = checked("extrinsics", [&] { return parse_extrinsics(body["extrinsics"].dump(), "extrinsics"); });
  }
  if (body.contains("stream")) parsed.stream = string_field(body, "stream", "");
  if (body.contains("timestamp_ms")) {
    const double t = number_field(body, "timestamp_ms", "request");
    if (!std::isfinite(t)) throw invalid("timestamp_ms must be a finite number");
    parsed.timestamp_ms = t;
  }
  return parsed;
}

AnsweredRequest answer_request(Session& session, ParsedRequest& parsed, const RgbImage& image) {
  Request& request = parsed.request;
  request.image = {image.pixels.data(), image.width, image.height, image.stride, ImageLayout::kRgb8};
  std::vector<Problem> camera_notes;
  if (parsed.camera_info) {
    request.intrinsics = checked("camera_info", [&] {
      return intrinsics_for_image(*parsed.camera_info, image.width, image.height, camera_notes);
    });
  }
  AnsweredRequest answered;
  if (parsed.questions.empty()) {
    answered.results.push_back(session.run(request));
    answered.json.push_back(parsed.result_options);
  } else {
    const std::shared_ptr<EncodedFrame> frame = session.encode_frame(request);
    for (size_t i = 0; i < parsed.questions.size(); ++i) {
      answered.results.push_back(session.ask(*frame, parsed.questions[i].question));
      ResultJsonOptions json = parsed.result_options;
      json.task = parsed.questions[i].task;
      json.question = int(i);
      answered.json.push_back(json);
    }
  }
  for (Result& r : answered.results) {
    r.keypoints.problems.insert(r.keypoints.problems.begin(), camera_notes.begin(), camera_notes.end());
  }
  return answered;
}

std::string decode_base64(std::string_view text, std::string_view field) {
  static const std::array<int8_t, 256> values = [] {
    std::array<int8_t, 256> v{};
    v.fill(-1);
    const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    for (int i = 0; i < 64; ++i) v[static_cast<unsigned char>(alphabet[i])] = int8_t(i);
    return v;
  }();
  size_t end = text.size();
  for (int pad = 0; pad < 2 && end > 0 && text[end - 1] == '='; ++pad) --end;
  if (end % 4 == 1) throw invalid(std::string(field) + " is not base64 (a truncated group)");
  std::string out;
  out.reserve(end / 4 * 3 + 2);
  uint32_t bits = 0;
  int count = 0;
  for (size_t i = 0; i < end; ++i) {
    int8_t v = values[static_cast<unsigned char>(text[i])];
    if (v < 0) throw invalid(std::string(field) + " is not base64 (character " + std::to_string(i) + ")");
    bits = (bits << 6) | uint32_t(v);
    if (++count == 4) {
      out.push_back(char(bits >> 16));
      out.push_back(char(bits >> 8));
      out.push_back(char(bits));
      bits = 0;
      count = 0;
    }
  }
  if (count == 2) out.push_back(char(bits >> 4));
  if (count == 3) {
    out.push_back(char(bits >> 10));
    out.push_back(char(bits >> 2));
  }
  return out;
}

std::string answer_json(const Result& result, const ParsedRequest& parsed, const ResultJsonOptions& options,
                        int indent, const Json& last) {
  ResultJsonOptions with_indent = options;
  with_indent.indent = indent;
  Json first = Json::object();
  if (!parsed.id.is_null()) first["id"] = parsed.id;
  return with_fields(result_to_json(result, with_indent), first, last, indent);
}

std::string with_fields(const std::string& text, const Json& first, const Json& last, int indent) {
  if (first.empty() && last.empty()) return text;
  // result_to_json has replaced invalid UTF-8 already, so its text parses back exactly.
  Json own = Json::parse(text);
  Json answer = first;
  for (auto& [key, value] : own.items()) answer[key] = std::move(value);
  for (const auto& [key, value] : last.items()) answer[key] = value;
  return answer.dump(indent, ' ', false, Json::error_handler_t::replace);
}

Json error_json(const std::string& code, const std::string& message, const Json& id) {
  Json out = Json::object();
  if (!id.is_null()) out["id"] = id;
  out["error"] = {{"code", code}, {"message", message}};
  return out;
}

}  // namespace taihri::app
