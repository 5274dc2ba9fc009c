// Image resizing that reproduces Pillow 9.4's Image.resize (libImaging/Resample.c) bit for bit:
// separable passes (horizontal first, then vertical), filter support widened by the scale when
// shrinking (antialiasing), coefficients normalised to sum 1 then rounded to 22-bit fixed point,
// and each pass rounded and clipped to uint8. The slow Qwen3-VL processor (bicubic) and TAIHRI's
// focal unification (Lanczos) both resize with Pillow, so their pixels can only be matched this
// way; OpenCV's resize differs by several levels near edges.
#pragma once

#include <string_view>

#include "runtime/image/image.h"

namespace taihri {

enum class ResampleFilter {
  Bicubic,  // PIL.Image.BICUBIC: Keys cubic with a = -0.5, support 2
  Lanczos,  // PIL.Image.LANCZOS: Lanczos-windowed sinc, support 3
};

// "bicubic" or "lanczos" (as in the CLI and preprocessor settings); throws taihri::Error on
// anything else.
ResampleFilter parse_resample_filter(std::string_view name);
std::string_view resample_filter_name(ResampleFilter filter);

// PIL.Image.resize((width, height), filter) of the whole image. Same size returns a copy, as
// Pillow does. Throws taihri::Error on a non-positive or oversized target.
RgbImage resize(const RgbImage& image, int width, int height, ResampleFilter filter);

}  // namespace taihri
