// The image half of a TAIHRI request before the Qwen3-VL processor (spec/taihri.md §2): focal
// unification with Pillow's Lanczos and the optional centre crop, planned by
// plan_input_geometry (taihri/geometry.h) so the answer can be mapped back with the same numbers.
// One request: unify_focal_and_crop → Qwen3-VL processor on .image → model text →
// decode_text(text, .geometry, interaction_volume(config.task), requested joints) →
// result_to_json (taihri/result_json.h).
#pragma once

#include "runtime/image/image.h"
#include "runtime/model/model_config.h"
#include "taihri/geometry.h"

namespace taihri {

struct ModelInput {
  RgbImage image;  // crop.width × crop.height, what the Qwen3-VL processor receives
  InputGeometry geometry;
};

// Resizes to the planned scaled size with Pillow-exact Lanczos (skipped when the size is
// unchanged, as Pillow returns a copy) and crops. Throws taihri::Error as plan_input_geometry.
ModelInput unify_focal_and_crop(const RgbImage& image, const Intrinsics& intrinsics,
                                const GeometryOptions& options);

// The geometry options and 3D volume a model file's task settings imply.
GeometryOptions geometry_options(const TaskConfig& task, int crop);
InteractionVolume interaction_volume(const TaskConfig& task);

}  // namespace taihri
