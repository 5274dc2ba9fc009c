// `taihri parse`: the decoding and geometry of `taihri run` applied to TAIHRI text produced
// elsewhere (e.g. by the reference model on a GPU), writing the same result JSON.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "apps/camera_source.h"
#include "apps/command.h"
#include "apps/flags.h"
#include "runtime/model/model_config.h"
#include "runtime/model/model_file.h"
#include "runtime/taihri/input.h"
#include "taihri/error.h"
#include "taihri/geometry.h"
#include "taihri/keypoints.h"
#include "taihri/result_json.h"
#include "taihri/robot_frame.h"

namespace {

const taihri::app::CommandSpec kParseSpec{
    "(--text \"<raw TAIHRI output>\" | --text-file F) --image-size WxH\n"
    "    (--fx F [--fy F] --cx C --cy C | --camera-info FILE) [--model M | --unified-focal F] [flags]",
    taihri::app::with_flags(
        {
            {"text", "TEXT", "the model's answer text (what TAIHRI wrote, special tokens included)"},
            {"text-file", "FILE", "read the answer text from FILE instead (- : standard input)"},
            {"image-size", "WxH", "the original image's size, in pixels"},
        },
        taihri::app::with_flags(
            taihri::app::camera_flag_specs(),
            {
                {"model", "FILE",
                 "take the unified focal and the interaction volume from this model file, as taihri run\n"
                 "does: the answer then decodes to run's pixels and metres exactly (for a model that\n"
                 "reads bins by their distributions' median, to run --bin-decoding argmax's)",
                 false, 'm'},
                {"unified-focal", "PX",
                 "the focal length the image was unified to (default 1000, TAIHRI's; --model gives the\n"
                 "model's)"},
                {"crop", "PX",
                 "the centre crop the model input had, at most PX x PX pixels of the focal-unified image\n"
                 "(default 0: none)"},
                {"keypoints", "LIST", "the joints that were requested; any the text lacks are reported"},
                {"extrinsics", "FILE", "camera-to-robot-base transform (docs/robot-frame.md): adds keypoints_robot"},
                {"task", "T", "hand_shake, shoulder_massage, hug or lift_from_wheelchair: adds the task's targets"},
                {"image", "NAME", "written as \"image\" (for taihri eval)"},
                {"json", "OUT", "write the JSON there (- or absent: standard output)"},
                {"compact", "", "one line (JSON lines) instead of indented JSON"},
                {"full-precision", "", "write every digit of the numbers (default: 0.1 mm and 0.01 px)"},
            })),
    {},
    0,
    "No model runs: the decoding and geometry of taihri run are applied to text produced elsewhere (e.g.\n"
    "by the reference model on a GPU), and the same result JSON is written (docs/json-schema.md).\n"};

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
  if (path == "-") return std::string(std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>());
  std::ifstream in(path, std::ios::binary);
  if (!in) throw taihri::Error("cannot open --text-file '" + path + "'");
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace

TAIHRI_COMMAND(parse, kUser, "decode TAIHRI output text into pixels and metres (no model runs)", kParseSpec) {
  if (flags.has("text") == flags.has("text-file")) {
    throw taihri::Error("give the answer with exactly one of --text and --text-file");
  }
  if (flags.has("model") && flags.has("unified-focal")) {
    throw taihri::Error("give --model or --unified-focal, not both: the model file holds its unified focal");
  }
  const std::string text =
      flags.has("text") ? flags.require("text") : read_file(flags.require("text-file"));
  const ImageSize size = parse_image_size(flags.require("image-size"));
  const std::optional<taihri::app::CameraSource> camera = taihri::app::CameraSource::from_flags(flags);
  if (!camera) throw taihri::Error("give the camera with --fx, --cx, --cy (--fy) or --camera-info FILE");
  std::vector<taihri::Problem> camera_problems;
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
  options.full_precision = flags.has("full-precision");

  // Without a model file, TAIHRI's own task settings (unified focal 1000, its volume) apply.
  taihri::TaskConfig task_config;
  if (auto model = flags.get("model")) task_config = taihri::ModelFile::open(*model).config().task;
  task_config.unified_focal = flags.get_double("unified-focal", task_config.unified_focal);
  const taihri::InputGeometry geometry = taihri::plan_input_geometry(
      size.width, size.height, intrinsics,
      taihri::geometry_options(task_config, static_cast<int>(crop)));
  taihri::KeypointResult result = taihri::decode_text(
      text, geometry, taihri::interaction_volume(task_config), requested);
  result.problems.insert(result.problems.begin(), camera_problems.begin(), camera_problems.end());
  const std::string json = taihri::result_to_json(result, geometry, options) + "\n";
  taihri::app::write_output(flags.get_or("json", "-"), json);
  return 0;
}
