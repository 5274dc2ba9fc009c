// A command's camera: --fx [--fy] --cx --cy, or --camera-info FILE (a JSON, OpenCV or ROS
// calibration: include/taihri/camera_info.h), never both.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "apps/flags.h"
#include "taihri/camera_info.h"
#include "taihri/geometry.h"

namespace taihri::app {

inline constexpr const char* kCameraFlagsUsage =
    "  --fx/--fy/--cx/--cy  the image's intrinsics in pixels (--fy defaults to --fx)\n"
    "  --camera-info FILE   or a calibration file instead: JSON {fx, fy, cx, cy[, width, height]},\n"
    "                       OpenCV YAML/XML or ROS camera_info YAML; scaled to the image's size\n";

class CameraFlags {
 public:
  // The camera the flags give; nullopt when they give none. Throws taihri::Error when both ways
  // are mixed, when --fx, --cx and --cy are not all given, or when the file is bad.
  static std::optional<CameraFlags> read(const Flags& flags);

  // The intrinsics of an image of this size; the calibration file's notes (scaling, distortion)
  // are appended to `problems`.
  Intrinsics for_image(int width, int height, std::vector<std::string>& problems) const;
  // The calibration file, when the camera came from one.
  const std::optional<CameraInfo>& file() const { return file_; }

 private:
  Intrinsics flags_;
  std::optional<CameraInfo> file_;
};

}  // namespace taihri::app
