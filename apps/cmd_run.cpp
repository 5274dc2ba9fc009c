// taihri run: camera image + intrinsics + instruction -> metric 3D keypoints (JSON), optionally
// an overlay picture, robot-frame targets, and many images in one model load.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "apps/command.h"
#include "apps/flags.h"
#include "apps/image_file.h"
#include "apps/overlay.h"
#include "apps/progress.h"
#include "runtime/image/image.h"
#include "taihri/error.h"
#include "taihri/result_json.h"
#include "taihri/robot_frame.h"
#include "taihri/session.h"

namespace {

namespace fs = std::filesystem;
using taihri::Error;

constexpr const char* kUsage =
    "usage: taihri run --model M (--image I | --image-dir DIR | --image-list FILE)\n"
    "                  --fx F [--fy F] --cx C --cy C (--prompt \"...\" | --keypoints a,b,c | --task T)\n"
    "                  [--json out.json] [--overlay out.png | --overlay-dir DIR] [--extrinsics cam_to_base.json]\n"
    "                  [--task hand_shake|shoulder_massage|hug|lift_from_wheelchair] [--threads N] [--crop N]\n"
    "                  [--box on|off|optional] [--max-tokens N] [--repetition-penalty P] [--any-order]\n"
    "                  [--min-pixels N] [--max-pixels N] [--bin-decoding argmax|median] [--unconstrained]\n"
    "                  [--kv-cache f32|f16] [--no-jump-forward] [--verbose]\n"
    "  The JSON goes to stdout without --json; batch modes write one JSON line per image.\n";

std::vector<std::string> batch_images(const taihri::app::Flags& flags) {
  std::vector<std::string> images;
  if (auto dir = flags.get("image-dir")) {
    if (!fs::is_directory(*dir)) throw Error("--image-dir '" + *dir + "' is not a folder");
    for (const auto& e : fs::directory_iterator(*dir)) {
      std::string ext = e.path().extension().string();
      for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
      if (e.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp")) {
        images.push_back(e.path().string());
      }
    }
    std::sort(images.begin(), images.end());
    if (images.empty()) throw Error("--image-dir '" + *dir + "' holds no .png/.jpg/.bmp images");
  } else if (auto list = flags.get("image-list")) {
    std::ifstream in(*list);
    if (!in) throw Error("cannot read --image-list '" + *list + "'");
    for (std::string line; std::getline(in, line);) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (!line.empty() && line[0] != '#') images.push_back(line);
    }
    if (images.empty()) throw Error("--image-list '" + *list + "' names no images");
  }
  return images;
}

}  // namespace

TAIHRI_COMMAND(run, "image + intrinsics + instruction -> metric 3D keypoints (JSON, overlay)") {
  taihri::app::Flags flags(args,
                           {"model", "image", "image-dir", "image-list", "fx", "fy", "cx", "cy", "prompt", "keypoints",
                            "json", "overlay", "overlay-dir", "extrinsics", "task", "threads", "crop", "box",
                            "max-tokens", "repetition-penalty", "min-pixels", "max-pixels", "bin-decoding", "kv-cache"},
                           {"any-order", "unconstrained", "no-jump-forward", "verbose", "help"});
  if (flags.has("help") || !flags.positionals().empty()) {
    std::fprintf(stderr, "%s", kUsage);
    return flags.has("help") ? 0 : 2;
  }
  int sources = flags.has("image") + flags.has("image-dir") + flags.has("image-list");
  if (sources != 1) throw Error("give exactly one of --image, --image-dir, --image-list");
  bool batch = !flags.has("image");
  if (batch && flags.has("overlay")) throw Error("--overlay takes one image; use --overlay-dir in batch modes");

  taihri::Request request;
  request.intrinsics.fx = flags.get_double("fx", NAN);
  request.intrinsics.fy = flags.get_double("fy", request.intrinsics.fx);
  request.intrinsics.cx = flags.get_double("cx", NAN);
  request.intrinsics.cy = flags.get_double("cy", NAN);
  if (!flags.has("fx") || !flags.has("cx") || !flags.has("cy")) throw Error("--fx, --cx and --cy are required");
  taihri::validate_intrinsics(request.intrinsics);

  const taihri::TaskAffordance* task = nullptr;
  if (auto t = flags.get("task")) task = &taihri::find_task(*t);
  int prompts = flags.has("prompt") + flags.has("keypoints");
  if (prompts > 1) throw Error("give --prompt or --keypoints, not both");
  if (auto p = flags.get("prompt")) {
    request.instruction = *p;
  } else if (auto k = flags.get("keypoints")) {
    for (int id : taihri::parse_joint_list(*k)) request.joints.emplace_back(taihri::kJointNames[size_t(id)]);
  } else if (task) {
    for (int id : task->joints) request.joints.emplace_back(taihri::kJointNames[size_t(id)]);
  } else {
    throw Error("give --prompt, --keypoints or --task");
  }

  auto& o = request.options;
  std::string box = flags.get_or("box", "optional");
  if (box == "on") o.box = taihri::BoxMode::kOn;
  else if (box == "off") o.box = taihri::BoxMode::kOff;
  else if (box == "optional") o.box = taihri::BoxMode::kOptional;
  else throw Error("--box must be on, off or optional");
  o.crop = int(flags.get_int("crop", 0));
  o.max_new_tokens = flags.get_int("max-tokens", 0);
  o.repetition_penalty = flags.get_double("repetition-penalty", -1);
  o.min_pixels = flags.get_int("min-pixels", 0);
  o.max_pixels = flags.get_int("max-pixels", 0);
  o.any_order = flags.has("any-order");
  o.constrained = !flags.has("unconstrained");
  o.jump_forward = !flags.has("no-jump-forward");
  if (auto b = flags.get("bin-decoding")) {
    if (*b == "argmax") o.bin_decoding = taihri::BinDecoding::kArgmax;
    else if (*b == "median") o.bin_decoding = taihri::BinDecoding::kMedian;
    else throw Error("--bin-decoding must be argmax or median");
  }
  if (o.crop < 0 || o.max_new_tokens < 0 || o.min_pixels < 0 || o.max_pixels < 0) {
    throw Error("--crop, --max-tokens, --min-pixels and --max-pixels must not be negative");
  }

  taihri::ResultJsonOptions json;
  json.task = task;
  if (auto e = flags.get("extrinsics")) json.extrinsics = taihri::load_extrinsics(*e);

  long long threads = flags.get_int("threads", 0);
  if (threads < 0 || threads > 1024) throw Error("--threads must be between 0 (physical cores) and 1024");
  taihri::SessionOptions session_options;
  session_options.threads = int(threads);
  session_options.verbose = flags.has("verbose");
  if (auto kv = flags.get("kv-cache")) {
    if (*kv == "f32") session_options.kv_cache = taihri::KvCache::kF32;
    else if (*kv == "f16") session_options.kv_cache = taihri::KvCache::kF16;
    else throw Error("--kv-cache must be f32 or f16");
  }
  std::unique_ptr<taihri::Session> session = taihri::Session::open(flags.require("model"), session_options);

  std::FILE* out = stdout;
  std::string json_path = flags.get_or("json", "");
  if (!json_path.empty()) {
    out = std::fopen(json_path.c_str(), "w");
    if (!out) throw Error("cannot write --json '" + json_path + "'");
  }
  auto run_one = [&](const std::string& path, const std::string& overlay_path) {
    taihri::RgbImage image = taihri::app::load_image_file(path);
    request.image = {image.pixels.data(), image.width, image.height, image.stride, taihri::ImageLayout::kRgb8};
    taihri::Result r = session->run(request);
    json.image = path;
    json.indent = batch ? -1 : 2;
    std::string text = taihri::result_to_json(r, json);
    std::fprintf(out, "%s\n", text.c_str());
    std::fflush(out);
    if (!overlay_path.empty()) {
      cv::Mat bgr = taihri::to_bgr_mat(image);
      taihri::app::draw_overlay(bgr, r.keypoints);
      bool ok = false;
      try {
        ok = cv::imwrite(overlay_path, bgr);
      } catch (const cv::Exception&) {
        ok = false;
      }
      if (!ok) throw Error("cannot write overlay '" + overlay_path + "' (unwritable path or unknown extension)");
    }
  };
  int failures = 0;
  if (!batch) {
    run_one(flags.require("image"), flags.get_or("overlay", ""));
  } else {
    std::vector<std::string> images = batch_images(flags);
    std::string overlay_dir = flags.get_or("overlay-dir", "");
    if (!overlay_dir.empty()) fs::create_directories(overlay_dir);
    taihri::app::ProgressBar bar("images");
    for (size_t i = 0; i < images.size(); ++i) {
      std::string overlay;
      if (!overlay_dir.empty()) overlay = (fs::path(overlay_dir) / (fs::path(images[i]).stem().string() + ".png")).string();
      try {
        run_one(images[i], overlay);
      } catch (const Error& e) {
        // One bad frame must not stop a batch: it gets an error line and the exit code says so.
        nlohmann::json line = {{"image", images[i]}, {"error", e.what()}};
        std::fprintf(out, "%s\n", line.dump().c_str());
        ++failures;
      }
      bar.update(i + 1, images.size());
    }
    bar.finish();
  }
  if (out != stdout && std::fclose(out) != 0) throw Error("writing --json '" + json_path + "' failed");
  if (failures) {
    std::fprintf(stderr, "taihri run: %d image(s) failed\n", failures);
    return 1;
  }
  return 0;
}
