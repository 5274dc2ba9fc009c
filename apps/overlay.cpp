#include "apps/overlay.h"

#include <array>
#include <cstdio>
#include <map>
#include <opencv2/imgproc.hpp>

namespace taihri::app {
namespace {

// SMPL kinematic tree: parent of each joint (pelvis is the root).
constexpr std::array<int, kJointCount> kParent = {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7,
                                                  8,  9, 9, 9, 12, 13, 14, 16, 17, 18, 19};

cv::Scalar side_colour(std::string_view name) {
  if (name.rfind("left_", 0) == 0) return {255, 160, 0};   // BGR: blue-ish for the left side
  if (name.rfind("right_", 0) == 0) return {0, 140, 255};  // orange for the right side
  return {80, 220, 80};
}

}  // namespace

void draw_overlay(cv::Mat& bgr, const KeypointResult& result) {
  const double scale = std::max(1.0, std::min(bgr.cols, bgr.rows) / 480.0);
  const int thickness = int(std::lround(2 * scale));
  if (result.box) {
    const Box& b = *result.box;
    cv::rectangle(bgr, cv::Point(int(b.x0), int(b.y0)), cv::Point(int(b.x1), int(b.y1)), {255, 255, 255}, thickness);
  }
  std::map<int, cv::Point> points;
  for (const auto& k : result.keypoints_2d) {
    if (!k.visible) continue;
    if (auto id = find_joint(k.name)) points[*id] = cv::Point(int(std::lround(k.u)), int(std::lround(k.v)));
  }
  // A bone is drawn between a joint and its nearest ancestor that the answer also holds.
  for (const auto& [id, p] : points) {
    for (int a = kParent[size_t(id)]; a >= 0; a = kParent[size_t(a)]) {
      auto it = points.find(a);
      if (it == points.end()) continue;
      cv::line(bgr, p, it->second, {230, 230, 230}, thickness, cv::LINE_AA);
      break;
    }
  }
  for (size_t i = 0; i < result.keypoints_2d.size(); ++i) {
    const auto& k2 = result.keypoints_2d[i];
    if (!k2.visible) continue;
    cv::Point p(int(std::lround(k2.u)), int(std::lround(k2.v)));
    const JointConfidence* c = i < result.confidence.size() ? &result.confidence[i] : nullptr;
    // u and v are chosen from separate distributions, so the 2-sigma region is an axis-aligned
    // ellipse.
    if (c && c->has_distributions) {
      const cv::Size axes(std::max(1, int(std::lround(2 * c->std_px[0]))), std::max(1, int(std::lround(2 * c->std_px[1]))));
      cv::ellipse(bgr, p, axes, 0, 0, 360, side_colour(k2.name), std::max(1, thickness / 2), cv::LINE_AA);
    }
    if (c && c->at_border) {
      const int r = int(8 * scale);
      cv::rectangle(bgr, p - cv::Point(r, r), p + cv::Point(r, r), {0, 0, 255}, thickness);
    }
    cv::circle(bgr, p, int(4 * scale), side_colour(k2.name), cv::FILLED, cv::LINE_AA);
    std::string label = k2.name;
    if (i < result.keypoints_3d.size() && result.keypoints_3d[i].visible) {
      const auto& k3 = result.keypoints_3d[i];
      char xyz[64];
      std::snprintf(xyz, sizeof xyz, " (%.2f, %.2f, %.2f) m", k3.x, k3.y, k3.z);
      label += xyz;
    }
    cv::Point at = p + cv::Point(int(6 * scale), int(-6 * scale));
    cv::putText(bgr, label, at, cv::FONT_HERSHEY_SIMPLEX, 0.4 * scale, {0, 0, 0}, thickness + 1, cv::LINE_AA);
    cv::putText(bgr, label, at, cv::FONT_HERSHEY_SIMPLEX, 0.4 * scale, {255, 255, 255}, std::max(1, thickness / 2),
                cv::LINE_AA);
  }
}

}  // namespace taihri::app
