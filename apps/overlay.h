// The picture `taihri run --overlay` writes: the box, the joints, the skeleton between joints
// present in the answer and each joint's 3D position as a label, placed so that labels neither
// overlap nor leave the image; with distributions, each joint's 2-standard-deviation ellipse, and
// a red square around joints at a border bin; a legend names the colours and the labels' frame.
// Also where the overlays go, checked before the model loads.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "taihri/robot_frame.h"
#include "taihri/session.h"

namespace taihri::app {

// Draws the answers of one frame onto `bgr` (the original image, 8-bit BGR). With extrinsics the
// labels are robot-base-frame positions (keypoints_robot), else camera-frame ones.
void draw_overlay(cv::Mat& bgr, std::span<const Result> results, const std::optional<RigidTransform>& extrinsics);

// The legend's lines for these answers: the labels' frame and unit, then what the marks mean.
std::vector<std::string> overlay_legend(std::span<const Result> results, bool robot_frame);

// Where each label goes: label i (of sizes[i]) near anchors[i], at the first of a ring of
// offsets beside, above and below the point, widening outwards, that lies inside `image` and
// overlaps neither an earlier label nor a `reserved` box; when none is free, the candidate that
// overlaps least, moved inside the image.
std::vector<cv::Rect> place_labels(std::span<const cv::Point> anchors, std::span<const cv::Size> sizes,
                                   cv::Size image, std::vector<cv::Rect> reserved);

// The overlay file of each image, in order: `overlay` (--overlay, one image), or in
// `overlay_dir` (created) the image's file name with ".overlay.png" added, so a.png and a.jpg
// never share one; empty when both are empty. `image_dir` is --image-dir, or empty. Throws
// taihri::Error when both are given, the folder is not a writable folder, OpenCV cannot write the
// extension, an overlay would replace an input image or another image's overlay, or
// `overlay_dir` is `image_dir` (its overlays would become the next run's frames).
std::vector<std::string> overlay_paths(const std::string& overlay, const std::string& overlay_dir,
                                       const std::vector<std::string>& images, const std::string& image_dir);

}  // namespace taihri::app
