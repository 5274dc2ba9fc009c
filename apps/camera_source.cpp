#include "apps/camera_source.h"

#include "taihri/error.h"

namespace taihri::app {

CameraSource CameraSource::fixed(const Intrinsics& intrinsics) {
  validate_intrinsics(intrinsics);
  CameraSource camera;
  camera.fixed_ = intrinsics;
  return camera;
}

CameraSource CameraSource::calibration(CameraInfo file) {
  CameraSource camera;
  camera.file_ = std::move(file);
  return camera;
}

std::optional<CameraSource> CameraSource::from_flags(const Flags& flags) {
  const bool any_intrinsic = flags.has("fx") || flags.has("fy") || flags.has("cx") || flags.has("cy");
  if (const auto path = flags.get("camera-info")) {
    if (any_intrinsic) throw Error("give --camera-info or --fx/--fy/--cx/--cy, not both");
    return calibration(load_camera_info(*path));
  }
  if (!any_intrinsic) return std::nullopt;
  if (!flags.has("fx") || !flags.has("cx") || !flags.has("cy")) {
    throw Error("--fx, --cx and --cy go together (--fy defaults to --fx), or give --camera-info FILE");
  }
  const double fx = parse_double("fx", flags.require("fx"));
  return fixed({fx, flags.has("fy") ? parse_double("fy", flags.require("fy")) : fx,
                parse_double("cx", flags.require("cx")), parse_double("cy", flags.require("cy"))});
}

Intrinsics CameraSource::for_image(int width, int height, std::vector<Problem>& problems) const {
  return file_ ? intrinsics_for_image(*file_, width, height, problems) : fixed_;
}

}  // namespace taihri::app
