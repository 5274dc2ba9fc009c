#include "runtime/taihri/input.h"

#include <utility>

#include "runtime/image/resample.h"

namespace taihri {

ModelInput unify_focal_and_crop(const RgbImage& image, const Intrinsics& intrinsics,
                                const GeometryOptions& options) {
  ModelInput input;
  input.geometry = plan_input_geometry(image.width, image.height, intrinsics, options);
  const InputGeometry& g = input.geometry;
  RgbImage scaled = resize(image, g.scaled_width, g.scaled_height, ResampleFilter::Lanczos);
  if (g.crop.width == scaled.width && g.crop.height == scaled.height) {
    input.image = std::move(scaled);
  } else {
    input.image = crop(scaled, CropRect{g.crop.left, g.crop.top, g.crop.width, g.crop.height});
  }
  return input;
}

GeometryOptions geometry_options(const TaskConfig& task, int crop) {
  return GeometryOptions{task.unified_focal, crop};
}

InteractionVolume interaction_volume(const TaskConfig& task) {
  return InteractionVolume{task.volume_x_min, task.volume_x_max, task.volume_y_min,
                           task.volume_y_max, task.volume_z_min, task.volume_z_max};
}

}  // namespace taihri
