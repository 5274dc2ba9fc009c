// The overlay's labels stay apart and inside the picture, its legend names the labels' frame, and
// overlay files never replace an input or each other.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "apps/overlay.h"
#include "taihri/error.h"

namespace taihri::app {
namespace {

namespace fs = std::filesystem;

TEST(OverlayLabels, JointsAtOneHeightGetSeparateLabelsInsideTheImage) {
  // Five joints on one row, the last two at the right edge, and a legend in the top-left corner.
  const cv::Size image(640, 480);
  const std::vector<cv::Point> anchors = {{100, 200}, {110, 200}, {120, 200}, {630, 200}, {639, 200}, {5, 5}};
  const std::vector<cv::Size> sizes(anchors.size(), cv::Size(180, 14));
  const cv::Rect legend(0, 0, 200, 60);
  const std::vector<cv::Rect> boxes = place_labels(anchors, sizes, image, {legend});
  ASSERT_EQ(boxes.size(), anchors.size());
  const cv::Rect frame(0, 0, image.width, image.height);
  for (size_t i = 0; i < boxes.size(); ++i) {
    EXPECT_EQ(boxes[i] & frame, boxes[i]) << i;
    EXPECT_EQ(boxes[i].size(), sizes[i]) << i;
    EXPECT_EQ((boxes[i] & legend).area(), 0) << i;
    for (size_t j = 0; j < i; ++j) EXPECT_EQ((boxes[i] & boxes[j]).area(), 0) << i << " " << j;
    // Near its joint: within a few label heights.
    const cv::Point centre(boxes[i].x + boxes[i].width / 2, boxes[i].y + boxes[i].height / 2);
    EXPECT_LT(std::abs(centre.y - anchors[i].y), 8 * sizes[i].height) << i;
  }
  // The first label has the whole row to itself: right of its joint, at its height.
  EXPECT_GT(boxes[0].x, anchors[0].x);
  EXPECT_LE(boxes[0].y, anchors[0].y);
  EXPECT_GE(boxes[0].y + boxes[0].height, anchors[0].y);
  // The edge joints' labels go to the left of them.
  EXPECT_LT(boxes[3].x + boxes[3].width, anchors[3].x);

  // Crowded beyond room: every label still lies inside the image.
  const std::vector<cv::Point> crowd(60, cv::Point(320, 240));
  const std::vector<cv::Size> crowd_sizes(crowd.size(), cv::Size(300, 20));
  for (const cv::Rect& box : place_labels(crowd, crowd_sizes, image, {})) EXPECT_EQ(box & frame, box);
  EXPECT_THROW(place_labels(crowd, sizes, image, {}), Error);
}

TEST(OverlayLegend, SaysTheFrameOfTheLabelsAndWhatTheMarksMean) {
  Result result;
  const std::vector<std::string> camera = overlay_legend({&result, 1}, false);
  ASSERT_FALSE(camera.empty());
  EXPECT_NE(camera[0].find("camera frame"), std::string::npos) << camera[0];
  EXPECT_NE(camera[0].find(" m"), std::string::npos) << camera[0];
  EXPECT_NE(overlay_legend({&result, 1}, true)[0].find("robot base frame"), std::string::npos);
  const auto mentions = [](const std::vector<std::string>& lines, const std::string& what) {
    for (const std::string& l : lines) {
      if (l.find(what) != std::string::npos) return true;
    }
    return false;
  };
  EXPECT_FALSE(mentions(camera, "border"));
  EXPECT_FALSE(mentions(camera, "ellipse"));
  JointConfidence c;
  c.at_border = true;
  c.has_distributions = true;
  result.keypoints.confidence.push_back(c);
  const std::vector<std::string> marked = overlay_legend({&result, 1}, false);
  EXPECT_TRUE(mentions(marked, "border"));
  EXPECT_TRUE(mentions(marked, "ellipse"));
}

class OverlayPaths : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("overlay_paths_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "in");
    for (const char* name : {"a.png", "a.jpg"}) std::ofstream(dir_ / "in" / name) << "input";
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string at(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST_F(OverlayPaths, KeepTheSourceExtensionSoNamesNeverCollide) {
  const std::vector<std::string> images = {at("in/a.png"), at("in/a.jpg")};
  const std::vector<std::string> paths = overlay_paths("", at("out"), images, at("in"));
  EXPECT_EQ(paths, (std::vector<std::string>{at("out/a.png.overlay.png"), at("out/a.jpg.overlay.png")}));
  EXPECT_TRUE(fs::is_directory(at("out")));
  // A single image honours --overlay-dir too.
  EXPECT_EQ(overlay_paths("", at("out"), {at("in/a.png")}, ""), std::vector<std::string>{at("out/a.png.overlay.png")});
  EXPECT_EQ(overlay_paths(at("single.jpg"), "", {at("in/a.png")}, ""), std::vector<std::string>{at("single.jpg")});
  EXPECT_TRUE(overlay_paths("", "", images, "").empty());
  // Two images of one name in different folders would share an overlay.
  fs::create_directories(dir_ / "other");
  std::ofstream(dir_ / "other" / "a.png") << "input";
  EXPECT_THROW(overlay_paths("", at("out"), {at("in/a.png"), at("other/a.png")}, ""), Error);
}

TEST_F(OverlayPaths, RefuseToReplaceAnInput) {
  const std::string image = at("in/a.png");
  EXPECT_THROW(overlay_paths(image, "", {image}, ""), Error);
  // The same file by another spelling, a symbolic link or a hard link.
  EXPECT_THROW(overlay_paths(at("in/../in/./a.png"), "", {image}, ""), Error);
  fs::create_symlink(image, at("link.png"));
  EXPECT_THROW(overlay_paths(at("link.png"), "", {image}, ""), Error);
  fs::create_hard_link(image, at("hard.png"));
  EXPECT_THROW(overlay_paths(at("hard.png"), "", {image}, ""), Error);
  // --overlay-dir is the input folder of --image-dir, or its overlay name is an input's.
  EXPECT_THROW(overlay_paths("", at("in"), {image}, at("in/.")), Error);
  EXPECT_THROW(overlay_paths("", at("out"), {image, at("out/a.png.overlay.png")}, ""), Error);
  EXPECT_EQ(std::ifstream(image).rdbuf()->sgetc(), 'i');
}

TEST_F(OverlayPaths, RefuseWhatCannotBeWrittenBeforeAnyRun) {
  const std::vector<std::string> one = {at("in/a.png")};
  EXPECT_THROW(overlay_paths(at("overlay.txt"), "", one, ""), Error);
  EXPECT_THROW(overlay_paths(at("overlay"), "", one, ""), Error);
  EXPECT_THROW(overlay_paths(at("missing/overlay.png"), "", one, ""), Error);
  EXPECT_THROW(overlay_paths(at("in/a.png/overlay.png"), "", one, ""), Error);
  EXPECT_THROW(overlay_paths(at("overlay.png"), at("out"), one, ""), Error);
  EXPECT_THROW(overlay_paths(at("overlay.png"), "", {at("in/a.png"), at("in/a.jpg")}, ""), Error);
  // A file where the folder should be.
  EXPECT_THROW(overlay_paths("", at("in/a.png"), one, ""), Error);
}

}  // namespace
}  // namespace taihri::app
