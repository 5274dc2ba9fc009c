// Camera calibration files (`--camera-info`, `camera_info` in stream and serve requests): a JSON
// object, an OpenCV calibration file (YAML or XML as cv::FileStorage writes it) or a ROS
// camera_info YAML, told apart by their content. TAIHRI assumes a pinhole camera: distortion is
// read only to be reported.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "taihri/geometry.h"
#include "taihri/problem.h"

namespace taihri {

enum class CameraInfoFormat { kJson, kOpenCv, kRos };

struct CameraInfo {
  CameraInfoFormat format = CameraInfoFormat::kJson;
  std::string source;     // the file (or "camera_info" of a request), for messages
  Intrinsics intrinsics;  // at the calibrated size
  int width = 0, height = 0;  // the calibrated image size; 0 when the file gives none
  std::string distortion_model;     // as the file names it; empty when it names none
  std::vector<double> distortion;   // the coefficients as given
};

const char* camera_info_format_name(CameraInfoFormat format);  // "json", "opencv", "ros"

// Parses one calibration. JSON: {"fx", "fy" (default fx), "cx", "cy"[, "width", "height"]
// [, "distortion": [...]]}. OpenCV: camera_matrix (3x3 !!opencv-matrix), image_width,
// image_height, distortion_coefficients. ROS: K or P (ROS 2: k, p), width, height,
// distortion_model, D (d); or the calibrator's YAML (camera_matrix/projection_matrix with rows,
// cols, data; image_width, image_height; distortion_coefficients). Throws taihri::Error
// "<source>:<line>: <what was expected>" on a malformed or incomplete file.
CameraInfo parse_camera_info(std::string_view text, std::string_view source);
// parse_camera_info of a file; throws taihri::Error naming it when it cannot be read.
CameraInfo load_camera_info(const std::string& path);

// The intrinsics of an image of width x height taken with this camera: scaled by the ratio of
// the sizes when the calibrated size differs (fx and cx by the widths' ratio, fy and cy by the
// heights', as a resize scales pixel coordinates), with an intrinsics_scaled problem saying so,
// and a distortion_ignored problem for non-zero distortion. Throws taihri::Error when the aspect ratios differ by more than
// a pixel's rounding.
Intrinsics intrinsics_for_image(const CameraInfo& camera, int width, int height,
                                std::vector<Problem>& problems);

}  // namespace taihri
