// `taihri preprocess`: writes the image the resampler produces, so users can see what the model
// sees. With --size it is a plain Pillow-exact resize; without, the Qwen3-VL processor's own
// smart_resize decides the size and the patch grid is reported.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "apps/command.h"
#include "apps/flags.h"
#include "apps/image_file.h"
#include "runtime/image/image.h"
#include "runtime/image/preprocess.h"
#include "runtime/image/resample.h"
#include "taihri/error.h"

namespace {

const taihri::app::CommandSpec kPreprocessSpec{
    "--image IN --out OUT [--size WxH] [--filter bicubic|lanczos] [--min-pixels N] [--max-pixels N]",
    {
        {"image", "FILE", "the image to resize"},
        {"out", "FILE", "write the resized image there (PNG keeps it exact); never the input"},
        {"size", "WxH",
         "resize to exactly W x H pixels; without it, smart_resize to multiples of 32 within the pixel\n"
         "limits, as the Qwen3-VL processor does"},
        {"filter", "bicubic|lanczos", "bicubic (the processor's, default) or lanczos (TAIHRI's focal unification)"},
        {"min-pixels", "N", "smart_resize lower limit in pixels (default 65536; TAIHRI uses 12544)"},
        {"max-pixels", "N", "smart_resize upper limit in pixels (default 16777216; TAIHRI uses 2007040)"},
    },
    {},
    0,
    "A developer tool: it shows the Pillow-exact resampling the model's preprocessing applies.\n"};

struct Size {
  int width;
  int height;
};

Size parse_size(const std::string& text) {
  const size_t x = text.find('x');
  if (x == std::string::npos) throw taihri::Error("--size '" + text + "' is not WxH");
  const long long width = taihri::app::parse_int("size", text.substr(0, x));
  const long long height = taihri::app::parse_int("size", text.substr(x + 1));
  if (width <= 0 || height <= 0 || width > 1 << 20 || height > 1 << 20) {
    throw taihri::Error("--size " + text + " must have positive sides of at most 1048576");
  }
  return Size{static_cast<int>(width), static_cast<int>(height)};
}

}  // namespace

TAIHRI_COMMAND(preprocess, kDeveloper, "resize an image exactly as the model's preprocessing does", kPreprocessSpec) {
  const std::string in_path = flags.require("image");
  const std::string out_path = flags.require("out");
  taihri::PreprocessConfig config;
  const taihri::ResampleFilter filter =
      taihri::parse_resample_filter(flags.get_or("filter", config.resample));

  if (!cv::haveImageWriter(out_path)) {
    throw taihri::Error("no image format for the file name " + out_path + " (use .png)");
  }
  std::error_code same_error;
  if (std::filesystem::equivalent(in_path, out_path, same_error)) {
    throw taihri::Error("--out '" + out_path + "' is the input image; it would be overwritten");
  }
  // Read as every command reads images: the declared size is bounded before OpenCV decodes.
  const taihri::RgbImage image = taihri::app::load_image_file(in_path);

  taihri::RgbImage resized;
  std::string detail;
  if (auto size = flags.get("size")) {
    if (flags.has("min-pixels") || flags.has("max-pixels")) {
      throw taihri::Error("--min-pixels and --max-pixels apply only without --size");
    }
    const Size target = parse_size(*size);
    resized = taihri::resize(image, target.width, target.height, filter);
  } else {
    config = taihri::with_pixel_limits(config, flags.get_int("min-pixels", config.min_pixels),
                                       flags.get_int("max-pixels", config.max_pixels));
    config.resample = std::string(taihri::resample_filter_name(filter));
    resized = taihri::resize_for_model(image, config);
    const int64_t grid_h = resized.height / config.patch_size;
    const int64_t grid_w = resized.width / config.patch_size;
    detail = ", grid 1x" + std::to_string(grid_h) + "x" + std::to_string(grid_w) + ", " +
             std::to_string(grid_h * grid_w / (config.merge_size * config.merge_size)) +
             " image tokens";
  }
  if (!cv::imwrite(out_path, taihri::to_bgr_mat(resized))) {
    throw taihri::Error("cannot write " + out_path);
  }
  std::printf("%s %dx%d -> %dx%d (%s)%s\n", in_path.c_str(), image.width, image.height,
              resized.width, resized.height,
              std::string(taihri::resample_filter_name(filter)).c_str(), detail.c_str());
  return 0;
}
