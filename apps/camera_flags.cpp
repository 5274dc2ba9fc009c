#include "apps/camera_flags.h"

#include "taihri/error.h"

namespace taihri::app {

std::optional<CameraFlags> CameraFlags::read(const Flags& flags) {
  const bool any_intrinsic = flags.has("fx") || flags.has("fy") || flags.has("cx") || flags.has("cy");
  CameraFlags camera;
  if (const auto path = flags.get("camera-info")) {
    if (any_intrinsic) throw Error("give --camera-info or --fx/--fy/--cx/--cy, not both");
    camera.file_ = load_camera_info(*path);
    return camera;
  }
  if (!any_intrinsic) return std::nullopt;
  if (!flags.has("fx") || !flags.has("cx") || !flags.has("cy")) {
    throw Error("--fx, --cx and --cy go together (--fy defaults to --fx), or give --camera-info FILE");
  }
  const double fx = parse_double("fx", flags.require("fx"));
  camera.flags_ = {fx, flags.has("fy") ? parse_double("fy", flags.require("fy")) : fx,
                   parse_double("cx", flags.require("cx")), parse_double("cy", flags.require("cy"))};
  validate_intrinsics(camera.flags_);
  return camera;
}

Intrinsics CameraFlags::for_image(int width, int height, std::vector<std::string>& problems) const {
  return file_ ? intrinsics_for_image(*file_, width, height, problems) : flags_;
}

}  // namespace taihri::app
