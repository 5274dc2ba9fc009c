// Camera calibration files in each format parse_camera_info tells apart (JSON, OpenCV YAML/XML,
// ROS camera_info YAML), and the intrinsics scaled to another image size from what was read.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "taihri/camera_info.h"
#include "taihri/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const taihri::CameraInfo camera =
        taihri::parse_camera_info(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz-camera");
    std::vector<taihri::Problem> problems;
    const int width = camera.width > 0 ? camera.width : 640;
    const int height = camera.height > 0 ? camera.height : 480;
    taihri::intrinsics_for_image(camera, width, height, problems);
    taihri::intrinsics_for_image(camera, width / 2 + 1, height / 2 + 1, problems);
  } catch (const taihri::Error&) {
  }
  return 0;
}
