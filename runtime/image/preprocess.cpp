#include "runtime/image/preprocess.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>

#include "taihri/error.h"

namespace taihri {

namespace {

// Python's round() of a non-negative double: ties go to the even neighbour.
int64_t round_half_even(double x) {
  const double lower = std::floor(x);
  const double fraction = x - lower;
  int64_t result = static_cast<int64_t>(lower);
  if (fraction > 0.5 || (fraction == 0.5 && result % 2 != 0)) ++result;
  return result;
}

void validate(const PreprocessConfig& config) {
  if (config.patch_size <= 0 || config.merge_size <= 0 || config.temporal_patch_size <= 0) {
    throw Error("preprocessor settings: patch_size " + std::to_string(config.patch_size) +
                ", merge_size " + std::to_string(config.merge_size) + " and temporal_patch_size " +
                std::to_string(config.temporal_patch_size) + " must be positive");
  }
  if (config.image_mean.size() != 3 || config.image_std.size() != 3) {
    throw Error("preprocessor settings: image_mean and image_std need 3 values (RGB), got " +
                std::to_string(config.image_mean.size()) + " and " +
                std::to_string(config.image_std.size()));
  }
  for (double s : config.image_std) {
    if (s == 0.0 || !std::isfinite(s)) {
      throw Error("preprocessor settings: image_std has a zero or non-finite value");
    }
  }
  if (!std::isfinite(config.rescale_factor)) {
    throw Error("preprocessor settings: rescale_factor is not finite");
  }
}

}  // namespace

ImageSize smart_resize(int64_t height, int64_t width, int64_t factor, int64_t min_pixels,
                       int64_t max_pixels) {
  if (height <= 0 || width <= 0) {
    throw Error("image size " + std::to_string(width) + "x" + std::to_string(height) +
                " is not positive");
  }
  if (factor <= 0) throw Error("resize factor " + std::to_string(factor) + " is not positive");
  if (min_pixels < 0 || max_pixels <= 0 || min_pixels > max_pixels) {
    throw Error("pixel limits min " + std::to_string(min_pixels) + ", max " +
                std::to_string(max_pixels) + " are not 0 <= min <= max, max > 0");
  }
  const double h = static_cast<double>(height);
  const double w = static_cast<double>(width);
  const double f = static_cast<double>(factor);
  if (std::max(h, w) / std::min(h, w) > 200) {
    throw Error("image " + std::to_string(width) + "x" + std::to_string(height) +
                " has an aspect ratio above 200");
  }
  int64_t h_bar = round_half_even(h / f) * factor;
  int64_t w_bar = round_half_even(w / f) * factor;
  if (h_bar * w_bar > max_pixels) {
    const double beta = std::sqrt(h * w / static_cast<double>(max_pixels));
    h_bar = std::max(factor, static_cast<int64_t>(std::floor(h / beta / f)) * factor);
    w_bar = std::max(factor, static_cast<int64_t>(std::floor(w / beta / f)) * factor);
  } else if (h_bar * w_bar < min_pixels) {
    const double beta = std::sqrt(static_cast<double>(min_pixels) / (h * w));
    h_bar = static_cast<int64_t>(std::ceil(h * beta / f)) * factor;
    w_bar = static_cast<int64_t>(std::ceil(w * beta / f)) * factor;
  }
  if (h_bar <= 0 || w_bar <= 0) {
    throw Error("image " + std::to_string(width) + "x" + std::to_string(height) +
                " resizes to nothing with min_pixels " + std::to_string(min_pixels));
  }
  return ImageSize{h_bar, w_bar};
}

PreprocessConfig with_pixel_limits(const PreprocessConfig& config, int64_t min_pixels,
                                   int64_t max_pixels) {
  PreprocessConfig out = config;
  out.min_pixels = min_pixels;
  out.max_pixels = max_pixels;
  return out;
}

ImageSize model_input_size(int width, int height, const PreprocessConfig& config) {
  validate(config);
  return smart_resize(height, width, config.patch_size * config.merge_size, config.min_pixels,
                      config.max_pixels);
}

RgbImage resize_for_model(const RgbImage& image, const PreprocessConfig& config) {
  const ImageSize size = model_input_size(image.width, image.height, config);
  if (size.width > std::numeric_limits<int>::max() ||
      size.height > std::numeric_limits<int>::max()) {
    throw Error("model input size " + std::to_string(size.width) + "x" +
                std::to_string(size.height) + " is too large");
  }
  return resize(image, static_cast<int>(size.width), static_cast<int>(size.height),
                parse_resample_filter(config.resample));
}

PixelValues patchify(const RgbImage& resized, const PreprocessConfig& config) {
  validate(config);
  const int64_t patch = config.patch_size;
  const int64_t merge = config.merge_size;
  const int64_t temporal = config.temporal_patch_size;
  if (resized.width <= 0 || resized.height <= 0 || resized.width % (patch * merge) != 0 ||
      resized.height % (patch * merge) != 0) {
    throw Error("image " + std::to_string(resized.width) + "x" + std::to_string(resized.height) +
                " is not a positive multiple of " + std::to_string(patch * merge) +
                " (patch_size * merge_size) on each side");
  }
  // transformers rescales in float64 and stores float32, then normalises in float32 with float32
  // mean and std; one table per channel reproduces both roundings for all 256 levels.
  std::array<std::array<float, 256>, 3> level;
  for (int c = 0; c < 3; ++c) {
    const float mean = static_cast<float>(config.image_mean[c]);
    const float std_dev = static_cast<float>(config.image_std[c]);
    for (int p = 0; p < 256; ++p) {
      const float rescaled = static_cast<float>(static_cast<double>(p) * config.rescale_factor);
      level[c][p] = (rescaled - mean) / std_dev;
    }
  }
  PixelValues out;
  out.grid_t = 1;  // one image, repeated to fill a temporal patch
  out.grid_h = resized.height / patch;
  out.grid_w = resized.width / patch;
  out.num_patches = out.grid_t * out.grid_h * out.grid_w;
  out.patch_dim = 3 * temporal * patch * patch;
  out.data.resize(static_cast<size_t>(out.num_patches * out.patch_dim));
  const int64_t blocks_w = out.grid_w / merge;
  for (int64_t row_p = 0; row_p < out.grid_h; ++row_p) {
    for (int64_t col_p = 0; col_p < out.grid_w; ++col_p) {
      // Row index of (block row, block col, row within block, col within block), spec §1.5.
      const int64_t r =
          ((row_p / merge * blocks_w + col_p / merge) * merge + row_p % merge) * merge +
          col_p % merge;
      float* dst = out.data.data() + r * out.patch_dim;
      for (int c = 0; c < 3; ++c) {
        for (int64_t tp = 0; tp < temporal; ++tp) {
          for (int64_t py = 0; py < patch; ++py) {
            const uint8_t* src =
                resized.row(static_cast<int>(row_p * patch + py)) + col_p * patch * 3 + c;
            float* col = dst + ((c * temporal + tp) * patch + py) * patch;
            for (int64_t px = 0; px < patch; ++px) col[px] = level[c][src[3 * px]];
          }
        }
      }
    }
  }
  return out;
}

PixelValues preprocess_image(const RgbImage& image, const PreprocessConfig& config) {
  return patchify(resize_for_model(image, config), config);
}

}  // namespace taihri
