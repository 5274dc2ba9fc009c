// `taihri parse`: the decoding and geometry of `taihri run` applied to TAIHRI text produced
// elsewhere (e.g. by the reference model on a GPU), writing the same result JSON.
#include <cstdio>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "apps/camera_source.h"
#include "apps/command.h"
#include "apps/flags.h"
#include "runtime/model/model_config.h"
#include "runtime/taihri/input.h"
#include "taihri/error.h"
#include "taihri/geometry.h"
#include "taihri/keypoints.h"
#include "taihri/result_json.h"
#include "taihri/robot_frame.h"

namespace {

const char kUsage[] =
    "usage: taihri parse (--text \"<raw TAIHRI output>\" | --text-file F) --image-size WxH\n"
    "                    (--fx F [--fy F] --cx C --cy C | --camera-info FILE) [--crop N] [--keypoints a,b,c]\n"
    "                    [--extrinsics cam_to_base.json] [--task T] [--image NAME]\n"
    "                    [--json OUT] [--compact]\n"
    "  --image-size WxH  the original image's size, in pixels\n"
    "%s"
    "  --crop N          the centre crop the model input had (at most N x N after focal\n"
    "                    unification; default none)\n"
    "  --keypoints LIST  the joints that were requested; any the text lacks are reported\n"
    "  --extrinsics F    4x4 camera-to-base transform (docs/robot-frame.md): adds keypoints_robot\n"
    "  --task T          hand_shake, shoulder_massage, hug or lift_from_wheelchair: adds targets\n"
    "  --image NAME      written as \"image\" (for taihri eval)\n"
    "  --json OUT        write the JSON there instead of standard output\n"
    "  --compact         one line (JSON lines)\n";

struct ImageSize {
  int width;
  int height;
};

ImageSize parse_image_size(const std::string& text) {
  const size_t x = text.find('x');
  if (x == std::string::npos) throw taihri::Error("--image-size '" + text + "' is not WxH");
  const long long width = taihri::app::parse_int("image-size", text.substr(0, x));
  const long long height = taihri::app::parse_int("image-size", text.substr(x + 1));
  if (width <= 0 || height <= 0 || width > 65536 || height > 65536) {
    throw taihri::Error("--image-size " + text + " must have sides of 1..65536");
  }
  return ImageSize{static_cast<int>(width), static_cast<int>(height)};
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw taihri::Error("cannot open " + path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace

TAIHRI_COMMAND(parse, "decode TAIHRI output text into pixels and metres (no model)") {
  const taihri::app::Flags flags(args,
                                 {"text", "text-file", "image-size", "fx", "fy", "cx", "cy", "camera-info",
                                  "crop", "keypoints", "extrinsics", "task", "image", "json"},
                                 {"help", "compact"});
  if (flags.has("help")) {
    std::printf(kUsage, taihri::app::kCameraFlagsUsage);
    return 0;
  }
  if (!flags.positionals().empty()) {
    throw taihri::Error("unexpected argument '" + flags.positionals().front() + "'");
  }
  if (flags.has("text") == flags.has("text-file")) {
    throw taihri::Error("give the answer with exactly one of --text and --text-file");
  }
  const std::string text =
      flags.has("text") ? flags.require("text") : read_file(flags.require("text-file"));
  const ImageSize size = parse_image_size(flags.require("image-size"));
  const std::optional<taihri::app::CameraSource> camera = taihri::app::CameraSource::from_flags(flags);
  if (!camera) throw taihri::Error("give the camera with --fx, --cx, --cy (--fy) or --camera-info FILE");
  std::vector<std::string> camera_problems;
  const taihri::Intrinsics intrinsics = camera->for_image(size.width, size.height, camera_problems);
  const long long crop = flags.get_int("crop", 0);
  if (flags.has("crop") && (crop <= 0 || crop > 65536)) {
    throw taihri::Error("--crop must be 1..65536 pixels");
  }
  std::vector<int> requested;
  if (auto list = flags.get("keypoints")) requested = taihri::parse_joint_list(*list);

  taihri::ResultJsonOptions options;
  options.image = flags.get_or("image", "");
  if (auto path = flags.get("extrinsics")) options.extrinsics = taihri::load_extrinsics(*path);
  if (auto task = flags.get("task")) options.task = &taihri::find_task(*task);
  options.indent = flags.has("compact") ? -1 : 2;

  // Without a model file, TAIHRI's own task settings (unified focal 1000, its volume) apply.
  const taihri::TaskConfig task_config;
  const taihri::InputGeometry geometry = taihri::plan_input_geometry(
      size.width, size.height, intrinsics,
      taihri::geometry_options(task_config, static_cast<int>(crop)));
  taihri::KeypointResult result = taihri::decode_text(
      text, geometry, taihri::interaction_volume(task_config), requested);
  result.problems.insert(result.problems.begin(), camera_problems.begin(), camera_problems.end());
  const std::string json = taihri::result_to_json(result, geometry, options) + "\n";
  if (auto out_path = flags.get("json")) {
    std::ofstream out(*out_path, std::ios::binary);
    if (!(out << json)) throw taihri::Error("cannot write " + *out_path);
  } else {
    std::fputs(json.c_str(), stdout);
  }
  return 0;
}
