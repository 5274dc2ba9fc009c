// Calibration files: the JSON object, OpenCV's YAML and XML (written here by cv::FileStorage),
// ROS camera_info (ROS 1 and 2 spellings, echoed with a header and "---") and the ROS
// calibrator's YAML give the same camera; scaling, distortion and every kind of bad file.
#include "taihri/camera_info.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>

#include "taihri/error.h"

namespace taihri {
namespace {

constexpr double kFx = 612.5, kFy = 610.25, kCx = 318.75, kCy = 242.5;

std::string opencv_file(const std::string& extension, bool with_distortion) {
  cv::FileStorage fs(extension, cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs << "image_width" << 640 << "image_height" << 480;
  fs << "camera_matrix" << (cv::Mat_<double>(3, 3) << kFx, 0, kCx, 0, kFy, kCy, 0, 0, 1);
  fs << "distortion_coefficients"
     << (cv::Mat_<double>(1, 5) << (with_distortion ? 0.12 : 0.0), 0, 0, 0, 0);
  return fs.releaseAndGetString();
}

const char kRos1Echo[] = R"(header:
  seq: 17
  stamp:
    secs: 1700000000
    nsecs: 5000
  frame_id: "camera_color_optical_frame"
height: 480
width: 640
distortion_model: "plumb_bob"
D: [0.0, 0.0, 0.0, 0.0, 0.0]
K: [612.5, 0.0, 318.75, 0.0, 610.25, 242.5, 0.0, 0.0, 1.0]
R: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
P: [612.5, 0.0, 318.75, 0.0, 0.0, 610.25, 242.5, 0.0, 0.0, 0.0, 1.0, 0.0]
binning_x: 0
binning_y: 0
roi:
  x_offset: 0
  y_offset: 0
  height: 0
  width: 0
  do_rectify: False
---
)";

const char kRos2ProjectionOnly[] = R"(---
height: 480
width: 640
distortion_model: plumb_bob
d: []
k: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
p: [612.5, 0.0, 318.75, 0.0, 0.0, 610.25, 242.5, 0.0, 0.0, 0.0, 1.0, 0.0]
)";

const char kRosCalibrator[] = R"(image_width: 640
image_height: 480
camera_name: head_camera
camera_matrix:
  rows: 3
  cols: 3
  data: [612.5, 0, 318.75, 0, 610.25, 242.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0, 0, 0, 0, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [612.5, 0, 318.75, 0, 0, 610.25, 242.5, 0, 0, 0, 1, 0]
)";

const char kJson[] = R"({"fx": 612.5, "fy": 610.25, "cx": 318.75, "cy": 242.5, "width": 640, "height": 480})";

void expect_camera(const CameraInfo& c, CameraInfoFormat format) {
  EXPECT_EQ(c.format, format) << c.source;
  EXPECT_EQ(c.intrinsics.fx, kFx) << c.source;
  EXPECT_EQ(c.intrinsics.fy, kFy) << c.source;
  EXPECT_EQ(c.intrinsics.cx, kCx) << c.source;
  EXPECT_EQ(c.intrinsics.cy, kCy) << c.source;
  EXPECT_EQ(c.width, 640) << c.source;
  EXPECT_EQ(c.height, 480) << c.source;
}

TEST(CameraInfo, EveryFormatGivesTheSameCamera) {
  expect_camera(parse_camera_info(kJson, "cam.json"), CameraInfoFormat::kJson);
  expect_camera(parse_camera_info(opencv_file(".yml", false), "cam.yml"), CameraInfoFormat::kOpenCv);
  expect_camera(parse_camera_info(opencv_file(".xml", false), "cam.xml"), CameraInfoFormat::kOpenCv);
  expect_camera(parse_camera_info(kRos1Echo, "ros1.yaml"), CameraInfoFormat::kRos);
  expect_camera(parse_camera_info(kRos2ProjectionOnly, "ros2.yaml"), CameraInfoFormat::kRos);
  expect_camera(parse_camera_info(kRosCalibrator, "calib.yaml"), CameraInfoFormat::kRos);
  const CameraInfo ros = parse_camera_info(kRos1Echo, "ros1.yaml");
  EXPECT_EQ(ros.distortion_model, "plumb_bob");
  EXPECT_EQ(ros.distortion.size(), 5u);
  // fy defaults to fx; a JSON camera need not give its size.
  const CameraInfo bare = parse_camera_info(R"({"fx": 500, "cx": 320, "cy": 240})", "bare.json");
  EXPECT_EQ(bare.intrinsics.fy, 500);
  EXPECT_EQ(bare.width, 0);
}

TEST(CameraInfo, LoadsAFileAndNamesAMissingOne) {
  const std::filesystem::path path = std::filesystem::path(testing::TempDir()) / "camera_info_test.yaml";
  std::ofstream(path) << kRosCalibrator;
  expect_camera(load_camera_info(path.string()), CameraInfoFormat::kRos);
  try {
    load_camera_info("/nonexistent/cam.yaml");
    FAIL() << "a missing file was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/cam.yaml"), std::string::npos) << e.what();
  }
}

TEST(CameraInfo, ScalesToTheImageAndSaysSo) {
  const CameraInfo c = parse_camera_info(kJson, "cam.json");
  std::vector<Problem> problems;
  Intrinsics same = intrinsics_for_image(c, 640, 480, problems);
  EXPECT_EQ(same.fx, kFx);
  EXPECT_TRUE(problems.empty());
  const Intrinsics half = intrinsics_for_image(c, 320, 240, problems);
  EXPECT_EQ(half.fx, kFx / 2);
  EXPECT_EQ(half.fy, kFy / 2);
  EXPECT_EQ(half.cx, kCx / 2);
  EXPECT_EQ(half.cy, kCy / 2);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].code, "intrinsics_scaled");
  EXPECT_NE(problems[0].message.find("scaled by 0.5 x 0.5"), std::string::npos) << problems[0].message;
  EXPECT_NE(problems[0].message.find("cam.json"), std::string::npos) << problems[0].message;
  // 640x480 to 427x320 rounds the width: still the same aspect ratio.
  EXPECT_NO_THROW(intrinsics_for_image(c, 427, 320, problems));
  try {
    intrinsics_for_image(c, 640, 360, problems);
    FAIL() << "a 16:9 image was given a 4:3 camera";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("aspect ratio"), std::string::npos) << e.what();
  }
}

TEST(CameraInfo, ReportsNonZeroDistortion) {
  std::vector<Problem> problems;
  intrinsics_for_image(parse_camera_info(opencv_file(".yml", false), "cam.yml"), 640, 480, problems);
  EXPECT_TRUE(problems.empty());
  intrinsics_for_image(parse_camera_info(opencv_file(".yml", true), "cam.yml"), 640, 480, problems);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].code, "distortion_ignored");
  EXPECT_NE(problems[0].message.find("0.12"), std::string::npos) << problems[0].message;
}

// Each bad file's message names the file, the line (where there is one) and what was expected.
TEST(CameraInfo, BadFilesNameTheFileTheLineAndWhatWasExpected) {
  struct Case {
    std::string text, fragment;
  };
  const std::string k8 = "height: 480\nwidth: 640\nK: [1, 0, 2, 0, 1, 2, 0, 0]\n";
  const std::vector<Case> cases = {
      {"", "cam: empty"},
      {"{\"fx\": 500,\n \"cx\": 320,\n \"cy\": }", "cam:3: malformed JSON"},
      {"[1, 2, 3]", "cam:1: expected a JSON object"},
      // Found by fuzz/camera_info_fuzzer (corpus: number-overflow-crash.json): nlohmann reports a
      // number beyond double's range as out_of_range, which escaped as an uncaught exception.
      {"{\"fx\": 612.5, \"cx\": -1e308981.75, \"cy\": 242.5}", "cam: malformed JSON"},
      {"{\"fx\": 500, \"cx\": 320}", "'cy' is missing"},
      // Found by fuzz/camera_info_fuzzer (corpus: marker-with-text-hang*.yml): OpenCV's YAML reader
      // looped for ever on a "---" line carrying text followed by a "----" line.
      {"%YAML:1.0\n---%YAML:1.0\n----\nimage_width: 640\n", "cam:2: text after the '---' document marker"},
      {"%YAML:1.0\n---ab:c\n----\na: 1\n", "cam:2: text after the '---' document marker"},
      {"image_width: 640\n---ab:c\n----\n", "cam:2: text after the '---' document marker"},
      {"{\"fx\": 500,\n \"fz\": 1, \"cx\": 320, \"cy\": 240}", "cam:2: unknown field 'fz'"},
      {"{\"fx\": \"500\", \"cx\": 320, \"cy\": 240}", "'fx' must be a number"},
      {"{\"fx\": -500, \"cx\": 320, \"cy\": 240}", "cam: "},
      {"{\"fx\": 500, \"cx\": 320, \"cy\": 240, \"width\": 64.5}", "'width' must be a whole number"},
      {k8, "cam:3: 'K' must hold 9 numbers"},
      {"width: 640\nK: [1, 0, 2, 0, 1, 2, 0, 1, 1]\n", "cam:2: 'K' is not a camera matrix"},
      {"width: 640\nK: [1, 0.5, 2, 0, 1, 2, 0, 0, 1]\n", "cam:2: 'K' has a skew term"},
      {"width: 640\nK: [1, 0, 2, 0, one, 2, 0, 0, 1]\n", "cam:2: 'K' holds a value that is not a number"},
      {"width: 640\nheight: 480\n", "no calibrated camera matrix"},
      {"width: 640\nK: [0, 0, 0, 0, 0, 0, 0, 0, 0]\n", "no calibrated camera matrix"},
      {"width: -640\nK: [1, 0, 2, 0, 1, 2, 0, 0, 1]\n", "cam:1: 'width' must be a non-negative whole number"},
      {"width: 640\nheight: 480\nK: [1, 0, 2,\n  0, 1, 2\nD: [0]\n", "cam:"},
      {"camera_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 2, 0, 1, 2, 0, 0]\n", "cam:1: 'camera_matrix' declares 3x3"},
      {"%YAML:1.0\nimage_width: 640\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: [3\n", "cam:"},
      {"<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n", "cam:"},
      // Found by fuzz/camera_info_fuzzer (corpus: xml-ends-after-equals-crash.xml): OpenCV's XML
      // reader crashed on a text ending after an attribute's '=', which NUL bytes produced by
      // cutting the C string OpenCV reads short.
      {"<?xml version=", "cam:1: not a readable calibration file: it ends inside a tag"},
      {"<?xml version=\"1.0\"?>\n<opencv_storage>\n<a b=\n\n", "cam:3: not a readable"},
      {std::string("<?xml version=\0\0<opencv_storage>\n", 33), "cam:1: holds the byte 0x00"},
      {std::string("width: 640\nK: [1, 0, 2, 0, 1, 2, 0, 0, 1]\0\n", 43), "cam:2: holds the byte 0x00"},
      {"%YAML:1.0\nimage_width: 640\n   --v-\xff\xffmatrix\n", "cam:3: holds the byte 0xFF"},
      {"width: 640\nK: [1, 0, 2, 0, 1, 2, 0, 0, 1]\x01\n", "cam:2: holds the byte 0x01"},
      // Found by fuzz/camera_info_fuzzer (corpus: yaml-empty-nested-key-crash.yaml): OpenCV's YAML
      // reader threw std::length_error, not cv::Exception, for an empty key in a nested map.
      {"K: [1, 0, 2, 0, 1, 2, 0, 0, 1]\nroi:\n  x: 0\n  : 0\n", "cam: not a readable calibration file"},
  };
  for (const Case& c : cases) {
    try {
      const CameraInfo info = parse_camera_info(c.text, "cam");
      ADD_FAILURE() << "accepted:\n" << c.text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(c.fragment), std::string::npos) << c.text << "\n -> " << e.what();
    }
  }
}

}  // namespace
}  // namespace taihri
