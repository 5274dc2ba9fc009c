// Qwen3-VL image preprocessing as transformers' slow Qwen2VLImageProcessor does it (the processor
// TAIHRI runs with use_fast=False; spec/qwen3vl.md §1): smart_resize to multiples of
// patch_size * merge_size, Pillow bicubic resize, rescale and normalise, temporal duplication and
// patch flattening with each merge_size × merge_size block of patches contiguous.
#pragma once

#include <cstdint>
#include <vector>

#include "runtime/image/image.h"
#include "runtime/model/model_config.h"
#include "runtime/image/resample.h"

namespace taihri {

struct ImageSize {
  int64_t height = 0;
  int64_t width = 0;
};

// transformers' smart_resize (Python semantics: round half to even on the quotient, then the
// max_pixels / min_pixels branches in double precision). Throws taihri::Error on a non-positive
// size or factor, an aspect ratio above 200, min_pixels > max_pixels, or a zero-sized result.
ImageSize smart_resize(int64_t height, int64_t width, int64_t factor, int64_t min_pixels,
                       int64_t max_pixels);

// The config with other pixel limits, e.g. TAIHRI's task_min_pixels / task_max_pixels.
PreprocessConfig with_pixel_limits(const PreprocessConfig& config, int64_t min_pixels,
                                   int64_t max_pixels);

// The size the processor resizes an image of width × height to.
ImageSize model_input_size(int width, int height, const PreprocessConfig& config);

// The resized image the model sees (the config's filter, Pillow-exact).
RgbImage resize_for_model(const RgbImage& image, const PreprocessConfig& config);

// The processor output for one image.
struct PixelValues {
  int64_t grid_t = 0;       // in temporal patches
  int64_t grid_h = 0;       // in patch_size rows
  int64_t grid_w = 0;       // in patch_size columns
  int64_t num_patches = 0;  // grid_t * grid_h * grid_w rows
  int64_t patch_dim = 0;    // 3 * temporal_patch_size * patch_size² columns, (c, t, y, x) order
  std::vector<float> data;  // [num_patches, patch_dim], rows (t, block row, block col, y, x)
};

// Normalises and flattens an image already of model size (both sides multiples of
// patch_size * merge_size): rescale in double then float32, (v - mean) / std in float32, the frame
// repeated temporal_patch_size times. Throws taihri::Error on a size that is not such a multiple
// or an inconsistent config.
PixelValues patchify(const RgbImage& resized, const PreprocessConfig& config);

// resize_for_model then patchify.
PixelValues preprocess_image(const RgbImage& image, const PreprocessConfig& config);

}  // namespace taihri
