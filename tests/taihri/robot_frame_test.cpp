// Extrinsics validation, task affordances and the result JSON's robot-frame keys.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "taihri/error.h"
#include "taihri/geometry.h"
#include "taihri/result_json.h"
#include "taihri/robot_frame.h"

namespace taihri {
namespace {

// Camera looking along the base's x axis from 1.2 m up: camera z -> base x, x -> -y, y -> -z.
const char kExtrinsics[] =
    R"({"camera_to_base": [[0, 0, 1, 0.1], [-1, 0, 0, 0.0], [0, -1, 0, 1.2], [0, 0, 0, 1]]})";

TEST(RobotFrame, ParsesAndAppliesExtrinsics) {
  const RigidTransform t = parse_extrinsics(kExtrinsics, "cam.json");
  EXPECT_EQ(t.apply({0.5, 0.2, 2.0}), (std::array<double, 3>{2.1, -0.5, 1.0}));
  const RigidTransform bare = parse_extrinsics(
      "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]", "bare.json");
  EXPECT_EQ(bare.apply({1, 2, 3}), (std::array<double, 3>{1, 2, 3}));
}

TEST(RobotFrame, RefusesTransformsThatAreNotRigid) {
  const char* bad[] = {
      "[[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",        // scaled
      "[[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",       // reflection
      "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]",        // bad last row
      "[[1, 0, 0, 1500], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",     // millimetres
      "[[1, 0, 0], [0, 1, 0], [0, 0, 1]]",                               // 3x3
      "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, \"0\"], [0, 0, 0, 1]]",    // a string
      "{\"cam_to_base\": []}",                                           // wrong key
      "[[1, 0, 0, 0], [0, 1, 0, 0]",                                     // malformed JSON
  };
  for (const char* text : bad) EXPECT_THROW(parse_extrinsics(text, "x.json"), Error) << text;
  EXPECT_THROW(load_extrinsics("/nonexistent/cam.json"), Error);
  // Within tolerance: a rotation rounded to 6 decimals.
  EXPECT_NO_THROW(parse_extrinsics(
      "[[0.707107, -0.707107, 0, 0], [0.707107, 0.707107, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]",
      "ok.json"));
}

// Found by fuzz/extrinsics_fuzzer (corpus: number-overflow-crash.json): a number beyond double's
// range is nlohmann's out_of_range, not a parse_error, and escaped as an uncaught exception.
TEST(RobotFrame, ANumberBeyondDoubleRangeIsAnError) {
  try {
    parse_extrinsics("[[-1e3081, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]", "cam.json");
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cam.json: malformed JSON"), std::string::npos) << e.what();
  }
}

TEST(RobotFrame, TaskAffordances) {
  EXPECT_EQ(find_task("hand_shake").joints, (std::vector<int>{21}));
  EXPECT_EQ(find_task("shoulder_massage").joints, (std::vector<int>{16, 17}));
  EXPECT_EQ(find_task("hug").joints, (std::vector<int>{16, 17, 9}));
  EXPECT_EQ(find_task("lift_from_wheelchair").joints, (std::vector<int>{16, 17, 6}));
  EXPECT_THROW(find_task("dance"), Error);
}

TEST(ResultJson, WritesTheDocumentedKeys) {
  const InputGeometry g = plan_input_geometry(1280, 720, {600, 600, 640, 360}, {1000.0, 1400});
  const KeypointResult r = decode_text(
      "<|kpt2d_start|> <|right_wrist|> <500>, <250> <|left_shoulder|> <1> <|kpt2d_end|> "
      "<|kpt3d_start|> <|right_wrist|> <500>, <500>, <500> <|left_shoulder|> <0>, <0>, <0> "
      "<|kpt3d_end|>",
      g, InteractionVolume{}, {});
  ResultJsonOptions options;
  options.image = "frame.png";
  options.extrinsics = parse_extrinsics(kExtrinsics, "cam.json");
  options.task = &find_task("shoulder_massage");
  options.timings_ms = {{"total", 12.5}};
  options.full_precision = true;  // the decoding formulas, checked to the last digit
  const nlohmann::json j = nlohmann::json::parse(result_to_json(r, g, options));
  EXPECT_EQ(j["image"], "frame.png");
  EXPECT_TRUE(j["bbox"].is_null());
  EXPECT_DOUBLE_EQ(j["keypoints_2d"]["right_wrist"][0].get<double>(),
                   (500.0 / 999 * 1400 + 366) * 0.6);
  EXPECT_TRUE(j["keypoints_2d"]["left_shoulder"].is_null());
  EXPECT_DOUBLE_EQ(j["keypoints_3d"]["left_shoulder"][2].get<double>(), 0.0);
  const double mid = 500.0 / 999 * 5 - 2.5, z = 500.0 / 999 * 4;
  EXPECT_DOUBLE_EQ(j["keypoints_robot"]["right_wrist"][0].get<double>(), z + 0.1);
  // mid is 2.5e-3 after cancelling two terms near 2.5: a fused or a separately rounded
  // multiply-add moves it by up to 2.2e-16, far more than a few of its own ulps
  // (geometry_test.cpp, ThreeDimensionalBinEdges).
  EXPECT_NEAR(j["keypoints_robot"]["right_wrist"][1].get<double>(), -mid, 1e-15);
  EXPECT_EQ(j["task"]["frame"], "robot");
  EXPECT_EQ(j["task"]["missing"], nlohmann::json::array({"right_shoulder"}));
  EXPECT_DOUBLE_EQ(j["task"]["targets"]["left_shoulder"][2].get<double>(), 1.2 + 2.5);
  EXPECT_EQ(j["input"]["width"], 1280);
  EXPECT_EQ(j["input"]["crop"], nlohmann::json::array({366, 0, 1400, 1200}));
  EXPECT_FALSE(j["input"].contains("scale_y"));
  EXPECT_DOUBLE_EQ(j["timings_ms"]["total"].get<double>(), 12.5);
  // The malformed 2D entry, then left_shoulder's 3D bins 0: at the border, and at z = 0 not
  // projecting into the image; last the task's target the answer lacks.
  ASSERT_EQ(j["problems"].size(), 4u);
  EXPECT_EQ(j["problems"][1], (nlohmann::json{{"code", "at_border"}, {"joint", "left_shoulder"},
                                              {"message", "left_shoulder: a written bin is 0 or 999; the joint may "
                                                          "lie beyond the image or the volume"}}));
  EXPECT_EQ(j["problems"][2], (nlohmann::json{{"code", "out_of_frame"}, {"joint", "left_shoulder"},
                                              {"message", "left_shoulder: not inside the 1280x720 image"}}));
  EXPECT_EQ(j["problems"][3]["code"], "task_target_missing");
  EXPECT_EQ(j["problems"][3]["joint"], "right_shoulder");
  EXPECT_EQ(j["confidence"]["right_wrist"]["at_border"], false);
  EXPECT_EQ(j["confidence"]["right_wrist"]["in_frame"], true);
  EXPECT_TRUE(j["confidence"]["right_wrist"]["std_px"].is_null());

  options.indent = -1;
  EXPECT_EQ(result_to_json(r, g, options).find('\n'), std::string::npos);
}

}  // namespace
}  // namespace taihri
