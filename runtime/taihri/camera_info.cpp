#include "taihri/camera_info.h"

#include <algorithm>
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <exception>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>

#include "runtime/taihri/json_io.h"
#include "runtime/taihri/watchdog.h"
#include "taihri/error.h"

namespace taihri {

namespace {

// How long OpenCV's reader may take on a calibration file before it counts as never returning:
// OpenCV 4.6's YAML reader loops on malformed inputs of more kinds than checks of the text can
// enumerate (docs/fuzzing.md). A real calibration file reads in well under a millisecond; 2 s
// leaves room for a loaded machine and a sanitizer build and is still a wait, not a hang.
constexpr std::chrono::milliseconds kReaderDeadline{2000};

std::string_view trim_front(std::string_view text) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // a UTF-8 byte-order mark
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.front()))) text.remove_prefix(1);
  return text;
}

// The 1-based line where `key` is first given (YAML "key:", JSON "\"key\"", XML "<key"), 0 when
// it is not there: semantic errors point at the line a user has to fix.
int line_of(std::string_view text, const std::string& key) {
  int line = 1;
  for (size_t start = 0; start <= text.size();) {
    size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view l = trim_front(text.substr(start, end - start));
    if (l.substr(0, key.size() + 1) == key + ":" || l.find("\"" + key + "\"") != std::string_view::npos ||
        l.find("<" + key) != std::string_view::npos) {
      return line;
    }
    start = end + 1;
    ++line;
  }
  return 0;
}

class Reader {
 public:
  Reader(std::string_view text, std::string_view source) : text_(text), source_(source) {}

  [[noreturn]] void fail_at(int line, const std::string& what) const {
    throw Error(source_ + (line > 0 ? ":" + std::to_string(line) : "") + ": " + what);
  }
  [[noreturn]] void fail(const std::string& key, const std::string& what) const { fail_at(line_of(text_, key), what); }

 private:
  std::string_view text_;
  std::string source_;
};

bool is_number(const cv::FileNode& node) { return node.isInt() || node.isReal(); }

// A list of numbers under `key`: a sequence, or a matrix map ({rows, cols, data}: OpenCV's
// !!opencv-matrix and the ROS calibrator's) whose data has rows * cols entries.
std::optional<std::vector<double>> numbers(const cv::FileNode& root, const std::string& key, const Reader& r) {
  cv::FileNode node = root[key];
  if (node.empty() || node.isNone()) return std::nullopt;
  cv::FileNode data = node;
  if (node.isMap()) {
    data = node["data"];
    if (!data.isSeq()) r.fail(key, "'" + key + "' is a map without a 'data' list of numbers");
    const cv::FileNode rows = node["rows"], cols = node["cols"];
    if (is_number(rows) && is_number(cols) && double(rows) * double(cols) != double(data.size())) {
      r.fail(key, "'" + key + "' declares " + std::to_string(int(rows)) + "x" + std::to_string(int(cols)) +
                      " but its data has " + std::to_string(data.size()) + " numbers");
    }
  } else if (!node.isSeq()) {
    r.fail(key, "'" + key + "' must be a list of numbers");
  }
  std::vector<double> out;
  for (auto it = data.begin(); it != data.end(); ++it) {
    if (!is_number(*it)) r.fail(key, "'" + key + "' holds a value that is not a number");
    out.push_back(double(*it));
  }
  return out;
}

std::optional<std::vector<double>> first_numbers(const cv::FileNode& root, std::initializer_list<const char*> keys,
                                                 const Reader& r, std::string* found = nullptr) {
  for (const char* key : keys) {
    if (auto v = numbers(root, key, r)) {
      if (found) *found = key;
      return v;
    }
  }
  return std::nullopt;
}

int size_field(const cv::FileNode& root, std::initializer_list<const char*> keys, const Reader& r) {
  for (const char* key : keys) {
    cv::FileNode node = root[key];
    if (node.empty() || node.isNone()) continue;
    if (!node.isInt() || int(node) < 0) r.fail(key, std::string("'") + key + "' must be a non-negative whole number");
    return int(node);
  }
  return 0;
}

// K [fx 0 cx; 0 fy cy; 0 0 1] or P [fx 0 cx Tx; 0 fy cy Ty; 0 0 1 0]; all zeros: uncalibrated.
std::optional<Intrinsics> from_matrix(const std::vector<double>& m, const std::string& key, const Reader& r) {
  const bool projection = m.size() == 12;
  if (m.size() != 9 && !projection) {
    r.fail(key, "'" + key + "' must hold 9 numbers (3x3 camera matrix) or 12 (3x4 projection), not " +
                    std::to_string(m.size()));
  }
  if (std::all_of(m.begin(), m.end(), [](double v) { return v == 0; })) return std::nullopt;
  const int row = projection ? 4 : 3;
  const Intrinsics k{m[0], m[size_t(row + 1)], m[2], m[size_t(row + 2)]};
  if (m[1] != 0) r.fail(key, "'" + key + "' has a skew term; TAIHRI's pinhole camera has none");
  if (m[size_t(row)] != 0 || m[size_t(2 * row)] != 0 || m[size_t(2 * row + 1)] != 0 || m[size_t(2 * row + 2)] != 1) {
    r.fail(key, "'" + key + "' is not a camera matrix: its rows must read [fx 0 cx], [0 fy cy], [0 0 1]");
  }
  return k;
}

// What cv::FileStorage makes of the text, in the reader's child process (run_with_deadline):
// everything that touches OpenCV's reader, the fields' reading included.
CameraInfo read_file_storage(const std::string& storage_text, int line_shift, CameraInfoFormat format,
                             const Reader& r) {
  cv::FileStorage fs;
  try {
    fs.open(storage_text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  } catch (const cv::Exception& e) {
    // OpenCV puts "(line): message" of a parse error in the exception's func field.
    int line = 0;
    char message[256] = {};
    if (std::sscanf(e.func.c_str(), "(%d): %255[^\n]", &line, message) == 2) {
      r.fail_at(line - line_shift, std::string("not a readable calibration file: ") + message);
    }
    r.fail_at(0, "not a readable calibration file: " + e.err);
  } catch (const std::exception& e) {
    // OpenCV 4.6's YAML reader lets std::length_error out for an empty key in a nested map
    // ("roi:\n  : 0", found by fuzz/camera_info_fuzzer).
    r.fail_at(0, std::string("not a readable calibration file: ") + e.what());
  }
  if (!fs.isOpened() || !fs.root().isMap()) r.fail_at(0, "not a calibration file (expected a YAML or XML map)");
  const cv::FileNode root = fs.root();

  CameraInfo info;
  info.format = format;
  std::string key;
  std::optional<Intrinsics> k;
  if (auto m = first_numbers(root, {"camera_matrix", "K", "k"}, r, &key)) k = from_matrix(*m, key, r);
  if (!k) {
    if (auto p = first_numbers(root, {"projection_matrix", "P", "p"}, r, &key)) k = from_matrix(*p, key, r);
  }
  if (!k) {
    r.fail_at(0, "no calibrated camera matrix: expected camera_matrix (OpenCV, ROS calibrator) or K/P (ROS "
                 "camera_info) with non-zero entries");
  }
  info.intrinsics = *k;
  info.width = size_field(root, {"image_width", "width"}, r);
  info.height = size_field(root, {"image_height", "height"}, r);
  if (auto d = first_numbers(root, {"distortion_coefficients", "D", "d"}, r)) info.distortion = *d;
  const cv::FileNode model = root["distortion_model"];
  if (model.isString()) info.distortion_model = std::string(model);
  return info;
}

// A CameraInfo on its way out of the child; its source is the parent's to set.
nlohmann::json to_wire(const CameraInfo& c) {
  const Intrinsics& k = c.intrinsics;
  return {{"format", int(c.format)}, {"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy},
          {"width", c.width}, {"height", c.height}, {"distortion_model", c.distortion_model},
          {"distortion", c.distortion}};
}

CameraInfo from_wire(const nlohmann::json& j, std::string_view source) {
  CameraInfo c;
  c.format = CameraInfoFormat(j.at("format").get<int>());
  c.source = std::string(source);
  c.intrinsics = {j.at("fx").get<double>(), j.at("fy").get<double>(), j.at("cx").get<double>(),
                  j.at("cy").get<double>()};
  c.width = j.at("width").get<int>();
  c.height = j.at("height").get<int>();
  c.distortion_model = j.at("distortion_model").get<std::string>();
  c.distortion = j.at("distortion").get<std::vector<double>>();
  return c;
}

CameraInfo parse_file_storage(std::string_view text, std::string_view source, CameraInfoFormat format) {
  // cv::FileStorage reads YAML only after its "%YAML:1.0" line; ROS files have none, and echoed
  // messages end in a "---" document marker it does not take.
  std::string storage_text(text);
  int line_shift = 0;
  if (format == CameraInfoFormat::kRos) {
    // The first document: "---" lines before any content are blanked (keeping line numbers),
    // the first one after content ends it.
    storage_text = "%YAML:1.0\n";
    line_shift = 1;
    bool content = false;
    for (size_t start = 0; start < text.size();) {
      size_t end = text.find('\n', start);
      if (end == std::string_view::npos) end = text.size();
      const std::string_view line = text.substr(start, end - start);
      const bool marker = line.substr(0, 3) == "---" && trim_front(line.substr(3)).empty();
      if (marker && content) break;
      if (!marker) {
        storage_text.append(line);
        content = content || !trim_front(line).empty();
      }
      storage_text += '\n';
      start = end + 1;
    }
  }
  const Reader r(text, source);
  // cv::FileStorage takes the text as a C string, so a NUL byte would silently end the file
  // there. The checks after that one refuse inputs on which OpenCV 4.6's reader crashed or never
  // returned (found by fuzz/camera_info_fuzzer): the watchdog below ends those too, but these
  // name the line to fix. Control bytes and bytes that never occur in UTF-8 (0xC0, 0xC1,
  // 0xF5-0xFF) are no text; the YAML reader hung on some (corpus binary-bytes-hang.yml).
  const auto not_text = [](char c) {
    const auto b = static_cast<unsigned char>(c);
    return (b < 0x20 && b != '\t' && b != '\n' && b != '\r') || b == 0x7F || b == 0xC0 || b == 0xC1 || b >= 0xF5;
  };
  if (const auto bad = std::find_if(text.begin(), text.end(), not_text); bad != text.end()) {
    char byte[8];
    std::snprintf(byte, sizeof byte, "0x%02X", unsigned(static_cast<unsigned char>(*bad)));
    r.fail_at(int(std::count(text.begin(), bad, '\n')) + 1,
              std::string("holds the byte ") + byte + " (a calibration file is text)");
  }
  // OpenCV 4.6's XML reader dereferences a null pointer when the text ends just after an
  // attribute's '='.
  const size_t last = text.find_last_not_of(" \t\r\n");
  if (format == CameraInfoFormat::kOpenCv && last != std::string_view::npos && text[last] == '=') {
    r.fail_at(int(std::count(text.begin(), text.begin() + std::ptrdiff_t(last), '\n')) + 1,
              "not a readable calibration file: it ends inside a tag, after '='");
  }
  // OpenCV 4.6's YAML reader never returns when a "---" document marker carries text on its line
  // and a line starting "----" follows ("%YAML:1.0\n---%YAML:1.0\n----\n", "---ab:c\n----");
  // in a calibration file the marker stands alone.
  int line_number = 1 - line_shift;
  for (size_t start = 0; start < storage_text.size(); ++line_number) {
    size_t end = storage_text.find('\n', start);
    if (end == std::string::npos) end = storage_text.size();
    const std::string_view line = std::string_view(storage_text).substr(start, end - start);
    if (line.substr(0, 3) == "---" && !trim_front(line.substr(3)).empty()) {
      r.fail_at(line_number, "text after the '---' document marker; it stands alone on its line");
    }
    start = end + 1;
  }
  const WatchdogOutcome outcome = run_with_deadline(
      [&] { return to_wire(read_file_storage(storage_text, line_shift, format, r)); }, kReaderDeadline);
  const std::string reader_failed = std::string(source) + ": OpenCV's reader ";
  const std::string malformed = "; the calibration file is malformed (check its YAML or XML syntax)";
  switch (outcome.status) {
    case WatchdogOutcome::Status::kReturned: return from_wire(outcome.value, source);
    case WatchdogOutcome::Status::kThrew: throw Error(outcome.message);
    case WatchdogOutcome::Status::kTimedOut: {
      char seconds[32];
      std::snprintf(seconds, sizeof seconds, "%g s", std::chrono::duration<double>(kReaderDeadline).count());
      throw Error(reader_failed + "did not finish within " + seconds + malformed);
    }
    case WatchdogOutcome::Status::kCrashed: throw Error(reader_failed + "crashed (" + outcome.message + ")" + malformed);
    case WatchdogOutcome::Status::kNotStarted: break;
  }
  throw Error(std::string(source) + ": cannot read the calibration file: " + outcome.message +
              " (its reader runs in a child process)");
}

CameraInfo parse_json(std::string_view text, std::string_view source) {
  const Reader r(text, source);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    const size_t end = std::min(text.size(), size_t(e.byte));
    r.fail_at(int(std::count(text.begin(), text.begin() + std::ptrdiff_t(end), '\n')) + 1,
              "malformed JSON (" + json_io::parser_detail(e) + ")");
  } catch (const nlohmann::json::exception& e) {
    // A number beyond double's range (1e999) is an out_of_range, which carries no position.
    r.fail_at(0, "malformed JSON (" + json_io::parser_detail(e) + ")");
  }
  if (!j.is_object()) r.fail_at(1, "expected a JSON object {fx, fy, cx, cy[, width, height]}");
  static const char* const kFields[] = {"fx", "fy", "cx", "cy", "width", "height", "distortion"};
  for (const auto& [name, value] : j.items()) {
    if (std::find(std::begin(kFields), std::end(kFields), name) == std::end(kFields)) {
      r.fail(name, "unknown field '" + name + "' (expected fx, fy, cx, cy, width, height, distortion)");
    }
  }
  auto number = [&](const char* name) -> std::optional<double> {
    if (!j.contains(name)) return std::nullopt;
    if (!j[name].is_number()) r.fail(name, std::string("'") + name + "' must be a number");
    return j[name].get<double>();
  };
  auto required = [&](const char* name) {
    const std::optional<double> v = number(name);
    if (!v) r.fail_at(0, std::string("'") + name + "' is missing (expected fx, fy, cx, cy)");
    return *v;
  };
  CameraInfo info;
  info.format = CameraInfoFormat::kJson;
  info.source = std::string(source);
  info.intrinsics.fx = required("fx");
  info.intrinsics.fy = number("fy").value_or(info.intrinsics.fx);
  info.intrinsics.cx = required("cx");
  info.intrinsics.cy = required("cy");
  for (auto [name, field] : {std::pair{"width", &info.width}, std::pair{"height", &info.height}}) {
    if (!j.contains(name)) continue;
    if (!j[name].is_number_unsigned() || j[name].get<uint64_t>() > (1u << 20)) {
      r.fail(name, std::string("'") + name + "' must be a whole number of pixels");
    }
    *field = int(j[name].get<uint64_t>());
  }
  if (j.contains("distortion")) {
    if (!j["distortion"].is_array()) r.fail("distortion", "'distortion' must be a list of numbers");
    for (const auto& v : j["distortion"]) {
      if (!v.is_number()) r.fail("distortion", "'distortion' holds a value that is not a number");
      info.distortion.push_back(v.get<double>());
    }
  }
  return info;
}

}  // namespace

const char* camera_info_format_name(CameraInfoFormat format) {
  switch (format) {
    case CameraInfoFormat::kJson: return "json";
    case CameraInfoFormat::kOpenCv: return "opencv";
    case CameraInfoFormat::kRos: return "ros";
  }
  return "?";
}

CameraInfo parse_camera_info(std::string_view text, std::string_view source) {
  const std::string_view body = trim_front(text);
  CameraInfo info;
  if (body.empty()) {
    throw Error(std::string(source) + ": empty calibration file");
  } else if (body.front() == '{' || body.front() == '[') {
    info = parse_json(text, source);
  } else if (body.substr(0, 5) == "%YAML" || body.front() == '<') {
    info = parse_file_storage(text, source, CameraInfoFormat::kOpenCv);
  } else {
    info = parse_file_storage(text, source, CameraInfoFormat::kRos);
  }
  try {
    validate_intrinsics(info.intrinsics);
  } catch (const Error& e) {
    throw Error(std::string(source) + ": " + e.what());
  }
  return info;
}

CameraInfo load_camera_info(const std::string& path) {
  return parse_camera_info(json_io::read_text_file(path), path);
}

Intrinsics intrinsics_for_image(const CameraInfo& camera, int width, int height, std::vector<Problem>& problems) {
  Intrinsics k = camera.intrinsics;
  if (std::any_of(camera.distortion.begin(), camera.distortion.end(), [](double v) { return v != 0; })) {
    std::string coefficients;
    for (double v : camera.distortion) coefficients += (coefficients.empty() ? "" : ", ") + nlohmann::json(v).dump();
    problems.push_back({"distortion_ignored",
                        camera.source + " gives non-zero distortion" +
                            (camera.distortion_model.empty() ? "" : " (" + camera.distortion_model + ")") + " [" +
                            coefficients + "]; TAIHRI assumes a pinhole camera, so undistort the image for exact 3D"});
  }
  if (camera.width <= 0 || camera.height <= 0 || (camera.width == width && camera.height == height)) return k;
  const double sx = double(width) / camera.width, sy = double(height) / camera.height;
  // A resize rounds each side to whole pixels, so the two ratios agree to within a pixel.
  if (std::abs(camera.width * sy - width) > 1 && std::abs(camera.height * sx - height) > 1) {
    throw Error(camera.source + " calibrates a " + std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                " camera, but the image is " + std::to_string(width) + "x" + std::to_string(height) +
                ": a different aspect ratio (a crop?), so its intrinsics do not apply");
  }
  k.fx *= sx;
  k.cx *= sx;
  k.fy *= sy;
  k.cy *= sy;
  char scale[64];
  std::snprintf(scale, sizeof scale, "%.4g x %.4g", sx, sy);
  problems.push_back({"intrinsics_scaled", "intrinsics of " + camera.source + " scaled by " + scale + " from its " +
                                               std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                                               " to the image's " + std::to_string(width) + "x" +
                                               std::to_string(height)});
  return k;
}

}  // namespace taihri
