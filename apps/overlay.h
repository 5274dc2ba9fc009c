// The picture `taihri run --overlay` writes: the box, the joints, the skeleton between joints
// present in the answer and each joint's 3D position as a label; with distributions, each joint's
// 2-standard-deviation ellipse, and a red square around joints at a border bin.
#pragma once

#include <opencv2/core.hpp>

#include "taihri/keypoints.h"

namespace taihri::app {

// Draws onto `bgr` (the original image, 8-bit BGR).
void draw_overlay(cv::Mat& bgr, const KeypointResult& result);

}  // namespace taihri::app
