// Where a frame's intrinsics come from: --fx [--fy] --cx --cy, a calibration file
// (--camera-info, a NAME.json or camera_info.yaml beside the images, a list line's camera_info;
// include/taihri/camera_info.h), or a list line's own fx, fy, cx, cy.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "apps/flags.h"
#include "taihri/camera_info.h"
#include "taihri/geometry.h"

namespace taihri::app {

class CameraSource {
 public:
  static CameraSource fixed(const Intrinsics& intrinsics);  // validated
  static CameraSource calibration(CameraInfo camera);
  // The camera --fx/--fy/--cx/--cy or --camera-info give; nullopt when they give none. Throws
  // taihri::Error when both ways are mixed, when --fx, --cx and --cy are not all given, or when
  // the file is bad.
  static std::optional<CameraSource> from_flags(const Flags& flags);

  // The intrinsics of an image of this size; a calibration's notes (scaling, distortion) are
  // appended to `problems`.
  Intrinsics for_image(int width, int height, std::vector<Problem>& problems) const;
  // The calibration file, when the camera came from one.
  const std::optional<CameraInfo>& file() const { return file_; }

 private:
  Intrinsics fixed_;
  std::optional<CameraInfo> file_;
};

}  // namespace taihri::app
