#include "apps/run_frames.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <set>

#include "runtime/taihri/json_io.h"
#include "taihri/error.h"
#include "taihri/keypoints.h"

namespace taihri::app {

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

std::vector<std::string> joint_names(const std::vector<int>& ids) {
  std::vector<std::string> names;
  for (int id : ids) names.emplace_back(kJointNames[size_t(id)]);
  return names;
}

RunQuestion prompt_question(const std::string& prompt) {
  RunQuestion q;
  q.question.instruction = prompt;
  return q;
}

RunQuestion keypoints_question(const std::string& list) {
  RunQuestion q;
  q.question.joints = joint_names(parse_joint_list(list));
  return q;
}

RunQuestion task_question(const std::string& name) {
  RunQuestion q;
  q.task = &find_task(name);
  q.question.joints = joint_names(q.task->joints);
  return q;
}

// The questions and camera of one JSON object of an image list or a NAME.json; `where` names
// its file and line for messages, `folder` is what its relative paths are relative to.
struct FrameFields {
  std::optional<std::string> image;
  std::optional<CameraSource> camera;
  std::vector<RunQuestion> questions;
  Json id;
};

FrameFields parse_frame_fields(const Json& j, const std::string& where, const fs::path& folder) {
  auto fail = [&](const std::string& what) -> Error { return Error(where + ": " + what); };
  if (!j.is_object()) throw fail("expected a JSON object");
  static const std::set<std::string> kKeys = {"image", "fx", "fy", "cx", "cy", "camera_info",
                                              "prompt", "keypoints", "task", "id"};
  for (const auto& [key, value] : j.items()) {
    if (!kKeys.count(key)) {
      throw fail("unknown field '" + key + "' (expected image, fx, fy, cx, cy, camera_info, prompt, keypoints, task, id)");
    }
  }
  auto text = [&](const char* key) {
    if (!j[key].is_string()) throw fail(std::string("'") + key + "' must be a string");
    return j[key].get<std::string>();
  };
  auto number = [&](const char* key) {
    if (!j[key].is_number()) throw fail(std::string("'") + key + "' must be a number");
    return j[key].get<double>();
  };
  FrameFields f;
  if (j.contains("image")) f.image = text("image");
  const bool inline_camera = j.contains("fx") || j.contains("fy") || j.contains("cx") || j.contains("cy");
  if (inline_camera && j.contains("camera_info")) throw fail("give fx, fy, cx, cy or camera_info, not both");
  try {
    if (inline_camera) {
      if (!j.contains("fx") || !j.contains("cx") || !j.contains("cy")) throw fail("fx, cx and cy go together");
      const double fx = number("fx");
      f.camera = CameraSource::fixed({fx, j.contains("fy") ? number("fy") : fx, number("cx"), number("cy")});
    } else if (j.contains("camera_info")) {
      const Json& c = j["camera_info"];
      if (c.is_string()) {
        f.camera = CameraSource::calibration(load_camera_info((folder / c.get<std::string>()).string()));
      } else if (c.is_object()) {
        f.camera = CameraSource::calibration(parse_camera_info(c.dump(), where + " camera_info"));
      } else {
        throw fail("'camera_info' must be a file name or a JSON camera {fx, fy, cx, cy[, width, height]}");
      }
    }
  } catch (const Error& e) {
    const std::string message = e.what();
    throw message.rfind(where, 0) == 0 ? Error(message) : fail(message);
  }
  const int asked = int(j.contains("prompt")) + int(j.contains("keypoints")) + int(j.contains("task"));
  if (asked > 1) throw fail("give at most one of prompt, keypoints and task");
  try {
    if (j.contains("prompt")) f.questions.push_back(prompt_question(text("prompt")));
    if (j.contains("task")) f.questions.push_back(task_question(text("task")));
    if (j.contains("keypoints")) {
      const Json& k = j["keypoints"];
      if (k.is_string()) {
        f.questions.push_back(keypoints_question(k.get<std::string>()));
      } else if (k.is_array() && std::all_of(k.begin(), k.end(), [](const Json& v) { return v.is_string(); })) {
        std::string list;
        for (const Json& v : k) {
          if (!list.empty()) list += ',';
          list += v.get<std::string>();
        }
        f.questions.push_back(keypoints_question(list));
      } else {
        throw fail("'keypoints' must be a list of joint names or \"a,b,c\"");
      }
    }
  } catch (const Error& e) {
    const std::string message = e.what();
    throw message.rfind(where, 0) == 0 ? Error(message) : fail(message);
  }
  if (j.contains("id")) {
    if (!j["id"].is_string() && !j["id"].is_number()) throw fail("'id' must be a string or a number");
    f.id = j["id"];
  }
  return f;
}

Json parse_json_text(const std::string& text, const std::string& where) {
  try {
    return Json::parse(text);
  } catch (const Json::parse_error& e) {
    throw Error(where + ": malformed JSON (" + json_io::parser_detail(e) + "); expected a path or an object {image, ...}");
  }
}

bool is_image_file(const fs::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".webp";
}

std::vector<FrameJob> folder_frames(const std::string& dir) {
  if (!fs::is_directory(dir)) throw Error("--image-dir '" + dir + "' is not a folder");
  std::vector<fs::path> images;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && is_image_file(e.path())) images.push_back(e.path());
  }
  std::sort(images.begin(), images.end());
  if (images.empty()) throw Error("--image-dir '" + dir + "' holds no .png/.jpg/.bmp/.webp images");
  std::optional<CameraSource> folder_camera;
  const fs::path folder_info = fs::path(dir) / "camera_info.yaml";
  if (fs::exists(folder_info)) folder_camera = CameraSource::calibration(load_camera_info(folder_info.string()));
  std::vector<FrameJob> jobs;
  for (const fs::path& image : images) {
    FrameJob job;
    job.image = image.string();
    job.camera = folder_camera;
    const fs::path sidecar = fs::path(image).replace_extension(".json");
    if (fs::exists(sidecar)) {
      std::ifstream in(sidecar);
      const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      FrameFields f = parse_frame_fields(parse_json_text(text, sidecar.string()), sidecar.string(), sidecar.parent_path());
      if (f.image && *f.image != image.filename().string()) {
        throw Error(sidecar.string() + ": its image is '" + *f.image + "', not '" + image.filename().string() + "'");
      }
      if (f.camera) job.camera = f.camera;
      job.questions = std::move(f.questions);
      job.id = f.id;
    }
    jobs.push_back(std::move(job));
  }
  return jobs;
}

std::vector<FrameJob> list_frames(const std::string& list) {
  std::ifstream in(list);
  if (!in) throw Error("cannot read --image-list '" + list + "'");
  const fs::path folder = fs::path(list).parent_path();
  std::vector<FrameJob> jobs;
  int number = 0;
  for (std::string line; std::getline(in, line);) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t start = line.find_first_not_of(" \t");
    if (start == std::string::npos || line[start] == '#') continue;
    FrameJob job;
    if (line[start] != '{') {
      job.image = line;  // a plain path, relative to where the command runs, as it always was
    } else {
      const std::string where = list + ":" + std::to_string(number);
      FrameFields f = parse_frame_fields(parse_json_text(line, where), where, folder);
      if (!f.image) throw Error(where + ": 'image' is missing");
      job.image = fs::path(*f.image).is_absolute() ? *f.image : (folder / *f.image).string();
      job.camera = f.camera;
      job.questions = std::move(f.questions);
      job.id = f.id;
    }
    jobs.push_back(std::move(job));
  }
  if (jobs.empty()) throw Error("--image-list '" + list + "' names no images");
  return jobs;
}

}  // namespace

std::vector<RunQuestion> questions_from_flags(const Flags& flags) {
  const auto given = flags.in_order({"prompt", "keypoints", "task"});
  const auto count = [&](const char* name) {
    return std::count_if(given.begin(), given.end(), [&](const auto& g) { return g.first == name; });
  };
  std::vector<RunQuestion> questions;
  if (given.size() == 2 && count("task") == 1) {
    // The task's targets read from the other question's answer.
    const auto& task = given[0].first == "task" ? given[0] : given[1];
    const auto& other = given[0].first == "task" ? given[1] : given[0];
    RunQuestion q = other.first == "prompt" ? prompt_question(other.second) : keypoints_question(other.second);
    q.task = &find_task(task.second);
    for (int joint : q.task->joints) {
      const std::string name(kJointNames[size_t(joint)]);
      if (other.first == "keypoints" &&
          std::find(q.question.joints.begin(), q.question.joints.end(), name) == q.question.joints.end()) {
        throw Error("--task " + task.second + " targets " + name + ", which --keypoints " + other.second +
                    " does not ask for (--task alone asks for its joints)");
      }
    }
    questions.push_back(std::move(q));
    return questions;
  }
  for (const auto& [name, value] : given) {
    questions.push_back(name == "prompt" ? prompt_question(value)
                        : name == "task" ? task_question(value)
                                         : keypoints_question(value));
  }
  return questions;
}

std::vector<FrameJob> frames_from_flags(const Flags& flags) {
  if (const auto dir = flags.get("image-dir")) return folder_frames(*dir);
  if (const auto list = flags.get("image-list")) return list_frames(*list);
  FrameJob job;
  job.image = flags.require("image");
  return {job};
}

}  // namespace taihri::app
