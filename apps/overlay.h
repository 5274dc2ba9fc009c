// The picture `taihri run --overlay` writes: the box, the joints, the skeleton between joints
// present in the answer and each joint's 3D position as a label.
#pragma once

#include <opencv2/core.hpp>

#include "taihri/keypoints.h"

namespace taihri::app {

// Draws onto `bgr` (the original image, 8-bit BGR).
void draw_overlay(cv::Mat& bgr, const KeypointResult& result);

}  // namespace taihri::app
