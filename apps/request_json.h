// The request JSON of `taihri serve` and `taihri run --stream` (docs/serving.md, "Request"), parsed
// in one place so both read the same fields with the same checks and messages, and the answer JSON
// they write: the object `taihri run --json` writes, plus the request's `id`.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "runtime/image/image.h"
#include "taihri/camera_info.h"
#include "taihri/error.h"
#include "taihri/result_json.h"
#include "taihri/session.h"

namespace taihri::app {

// A taihri::Error that also says which kind of client mistake it is, so that a server can answer
// with a stable machine-readable code ("invalid_json", "invalid_request", "invalid_image",
// "image_too_large") beside the message.
class RequestError : public Error {
 public:
  RequestError(std::string code, const std::string& message) : Error(message), code_(std::move(code)) {}
  const std::string& code() const { return code_; }

 private:
  std::string code_;
};

// Deeper nesting than any valid request needs (the extrinsics are two levels deep); the bound keeps
// a hostile "[[[[..." from costing memory and time out of proportion to its size.
inline constexpr int kMaxRequestJsonDepth = 8;

// Insertion-ordered, so that answers list their keys as `taihri run` does, with the id first.
using Json = nlohmann::ordered_json;

// Parses `text` as one JSON value, refusing nesting deeper than `max_depth`. Throws RequestError
// "invalid_json" naming the position of a syntax error.
Json parse_json_bounded(std::string_view text, int max_depth = kMaxRequestJsonDepth);

// Where a request's image comes from. The server takes uploaded bytes only; the stream mode may also
// name a file, since it runs with the caller's own rights.
enum class ImageSource { kBytesOnly, kBytesOrPath };

// One question of a request's "questions" list.
struct ParsedQuestion {
  Question question;
  const TaskAffordance* task = nullptr;  // adds "task" with its targets to the answer
};

struct ParsedRequest {
  Request request;                        // everything but the image view (and, with camera_info, the intrinsics)
  ResultJsonOptions result_options;       // task and extrinsics for the answer
  Json id;                                // echoed; null when the request had none
  std::optional<std::string> image_path;  // "image"
  std::optional<std::string> image_bytes; // "image_base64", decoded
  std::optional<CameraInfo> camera_info;  // "camera_info", scaled to the image once it is decoded
  std::vector<ParsedQuestion> questions;  // "questions"; empty: the request's own prompt, keypoints or task
  std::string stream;                     // "stream" (stream mode): whose frames are smoothed together
  std::optional<double> timestamp_ms;     // "timestamp_ms" (stream mode): the frame's time
};

// Reads intrinsics {fx, fy (default fx), cx, cy} or camera_info (a JSON camera {fx, fy, cx, cy[,
// width, height]} or the text of a calibration file: include/taihri/camera_info.h), exactly one
// of prompt / keypoints / task (a task alone supplies its joints) or a list "questions" of them
// (each with its own options, answered from one encoding of the frame), optional extrinsics,
// options {box, max_new_tokens, repetition_penalty, crop, bin_decoding, any_order} and id; the
// stream mode also reads stream and timestamp_ms (for --smooth). Unknown keys are errors, so a
// typo never runs with a silent default. Throws RequestError naming the field.
ParsedRequest parse_request(const Json& body, ImageSource images);

// Runs a parsed request on its decoded image: the camera resolved for the image's size (its
// notes in each answer's problems), then its question, or its questions from one encoding of
// the frame. The results come in question order, with the JSON options of each.
struct AnsweredRequest {
  std::vector<Result> results;
  std::vector<ResultJsonOptions> json;
};
AnsweredRequest answer_request(Session& session, ParsedRequest& parsed, const RgbImage& image);

// The request's id as found in a body that may be invalid otherwise (so an error answer can still
// name its request); null when there is none.
Json request_id(const Json& body);

// Standard base64 (RFC 4648, padding optional, no whitespace). Throws RequestError
// "invalid_request" on any other character or a truncated group.
std::string decode_base64(std::string_view text, std::string_view field);

// `text` (a result JSON object) with the keys of `first` before its own and those of `last` after
// them, dumped with `indent` (-1: one line).
std::string with_fields(const std::string& text, const Json& first, const Json& last, int indent);

// What `taihri run --json` writes for this result (with `image` when the options name it), with the
// request's id first when it has one and `last` after its keys. indent -1: one line.
std::string answer_json(const Result& result, const ParsedRequest& parsed, const ResultJsonOptions& options,
                        int indent, const Json& last = Json::object());

// {"error": {"code": ..., "message": ...}}, with the id first when it is not null.
Json error_json(const std::string& code, const std::string& message, const Json& id = nullptr);

}  // namespace taihri::app
