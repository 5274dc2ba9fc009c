// The image geometry of a TAIHRI request (spec/taihri.md §2, §5): focal unification, the
// optional centre crop, and the decoding of coordinate bins back to original-image pixels and
// camera-frame metres.
//
// Non-square pixels (fx != fy): the image is resized by s_x = F / fx horizontally and
// s_y = F / fy vertically (F = the unified focal, 1000), so the model sees square pixels of focal
// F on both axes, the camera it was trained on. Each axis is un-projected with its own scale.
// With fx == fy this is exactly TAIHRI's single s = F / f. The principal point maps with the same
// scales: cx' = cx * s_x - left, cy' = cy * s_y - top.
#pragma once

#include <array>
#include <span>
#include <string>

#include "taihri/keypoints.h"

namespace taihri {

struct Intrinsics {
  double fx = 0, fy = 0;  // focal lengths in pixels
  double cx = 0, cy = 0;  // principal point in pixels
};

// Throws taihri::Error unless fx, fy are finite and positive and cx, cy finite.
void validate_intrinsics(const Intrinsics& intrinsics);

struct GeometryOptions {
  double unified_focal = 1000.0;  // TaskConfig::unified_focal
  int crop = 0;  // centre crop to at most crop × crop in the scaled image; 0: no crop (the demo)
};

struct PixelRect {
  int left = 0, top = 0, width = 0, height = 0;
};

// Where the model input comes from: original image → resize by (scale_x, scale_y) to
// scaled_width × scaled_height → crop. The model input (before the Qwen3-VL processor's own
// smart_resize) is crop.width × crop.height.
struct InputGeometry {
  int original_width = 0, original_height = 0;
  Intrinsics intrinsics;  // of the original image
  double scale_x = 1, scale_y = 1;
  int scaled_width = 0, scaled_height = 0;
  PixelRect crop;  // in the scaled image
  Intrinsics model_intrinsics;  // of the model input: fx = fy = F, principal point moved
};

// TAIHRI's resize (int(W * s_x), int(H * s_y)) and crop (left = (W' - cw) // 2, top =
// (H' - ch) // 2, cw = min(crop, W'), ch = min(crop, H')). Throws taihri::Error on a
// non-positive or oversized image, bad intrinsics, a principal point outside the image, a non-positive unified focal, a negative crop,
// or a scaled image of zero pixels.
InputGeometry plan_input_geometry(int width, int height, const Intrinsics& intrinsics,
                                  const GeometryOptions& options);

inline constexpr int kBinCount = 1000;  // bins 0..999
// A principal point farther than this fraction of the image's side from its centre is reported
// (principal_point_off_centre); real lenses sit within a few percent.
inline constexpr double kPrincipalPointOffCentre = 0.25;

// A 2D bin pair (x, y) as original-image pixels: u' = N / 999 * W_in in the model input, then
// u = (u' + left) / s_x (and likewise v). Throws taihri::Error on a bin outside 0..999.
std::array<double, 2> bins_to_pixel(std::array<int, 2> bins, const InputGeometry& geometry);
// The inverse, for making ground truth and tests: the nearest bins of an original-image pixel,
// clamped to 0..999 (a pixel outside the model input lands on the edge bin).
std::array<int, 2> pixel_to_bins(std::array<double, 2> pixel, const InputGeometry& geometry);

// The metric box the 3D bins span (TaskConfig: x, y in [-2.5, 2.5] m, z in [0, 4] m by default).
struct InteractionVolume {
  double x_min = -2.5, x_max = 2.5;
  double y_min = -2.5, y_max = 2.5;
  double z_min = 0.0, z_max = 4.0;
};

// Throws taihri::Error unless every bound is finite and min < max on each axis.
void validate_volume(const InteractionVolume& volume);

// x = N / 999 * (x_max - x_min) + x_min per axis, in metres. Throws taihri::Error on a bin outside
// 0..999.
std::array<double, 3> bins_to_metres(std::array<int, 3> bins, const InteractionVolume& volume);
// The nearest bins of a camera-frame point, clamped to 0..999.
std::array<int, 3> metres_to_bins(std::array<double, 3> point, const InteractionVolume& volume);

// Decodes a parsed answer into pixels and metres. `requested` (joint ids, may be empty) puts
// those joints first and reports each one the answer lacks as a problem and not visible.
KeypointResult decode_answer(const ParsedAnswer& answer, std::string raw_text,
                             const InputGeometry& geometry, const InteractionVolume& volume,
                             std::span<const int> requested);

// parse_answer then decode_answer: model text to the result.
KeypointResult decode_text(std::string_view raw_text, const InputGeometry& geometry,
                           const InteractionVolume& volume, std::span<const int> requested);

}  // namespace taihri
