#include "apps/overlay.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "taihri/error.h"

namespace taihri::app {
namespace {

namespace fs = std::filesystem;

// SMPL kinematic tree: parent of each joint (pelvis is the root).
constexpr std::array<int, kJointCount> kParent = {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7,
                                                  8,  9, 9, 9, 12, 13, 14, 16, 17, 18, 19};

const cv::Scalar kLeftColour{255, 160, 0};   // BGR: blue-ish for the left side
const cv::Scalar kRightColour{0, 140, 255};  // orange for the right side
const cv::Scalar kCentreColour{80, 220, 80};
const cv::Scalar kBorderColour{0, 0, 255};

cv::Scalar side_colour(std::string_view name) {
  if (name.rfind("left_", 0) == 0) return kLeftColour;
  if (name.rfind("right_", 0) == 0) return kRightColour;
  return kCentreColour;
}

struct LegendLine {
  std::string text;
  std::optional<cv::Scalar> dot;  // the mark's colour, drawn before the text
};

std::vector<LegendLine> legend_lines(std::span<const Result> results, bool robot_frame) {
  std::vector<LegendLine> lines;
  lines.push_back({robot_frame ? "labels: x, y, z in m, robot base frame (--extrinsics)"
                               : "labels: x, y, z in m, camera frame (x right, y down, z forward)",
                   std::nullopt});
  lines.push_back({"left joints", kLeftColour});
  lines.push_back({"right joints", kRightColour});
  lines.push_back({"centre joints", kCentreColour});
  bool ellipses = false, border = false;
  for (const Result& r : results) {
    for (const JointConfidence& c : r.keypoints.confidence) {
      ellipses = ellipses || c.has_distributions;
      border = border || c.at_border;
    }
  }
  if (ellipses) lines.push_back({"ellipse: 2 standard deviations of u, v", std::nullopt});
  if (border) lines.push_back({"red square: at a border bin (may lie beyond)", kBorderColour});
  return lines;
}

struct TextStyle {
  double font_scale;
  int thickness;
};

cv::Size text_box(const std::string& text, const TextStyle& style) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, style.font_scale, style.thickness + 1, &baseline);
  return {size.width, size.height + baseline};
}

// White text with a dark outline, so it reads on any background, filling `box` (from text_box).
void put_text(cv::Mat& bgr, const std::string& text, const cv::Rect& box, const TextStyle& style) {
  int baseline = 0;
  cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, style.font_scale, style.thickness + 1, &baseline);
  const cv::Point origin(box.x, box.y + box.height - baseline);
  cv::putText(bgr, text, origin, cv::FONT_HERSHEY_SIMPLEX, style.font_scale, {0, 0, 0}, style.thickness + 1, cv::LINE_AA);
  cv::putText(bgr, text, origin, cv::FONT_HERSHEY_SIMPLEX, style.font_scale, {255, 255, 255},
              std::max(1, style.thickness / 2), cv::LINE_AA);
}

int overlap_area(const cv::Rect& a, std::span<const cv::Rect> others) {
  int area = 0;
  for (const cv::Rect& o : others) area += (a & o).area();
  return area;
}

cv::Rect inside(cv::Rect r, cv::Size image) {
  r.x = std::clamp(r.x, 0, std::max(0, image.width - r.width));
  r.y = std::clamp(r.y, 0, std::max(0, image.height - r.height));
  return r;
}

// The legend in the image corner that holds the fewest joints, on a darkened panel; returns
// the panel so labels keep clear of it.
cv::Rect draw_legend(cv::Mat& bgr, const std::vector<LegendLine>& lines, const std::vector<cv::Point>& joints,
                     const TextStyle& style, int pad) {
  const int dot = std::max(3, pad);
  int width = 0, line_height = 0;
  for (const LegendLine& l : lines) {
    const cv::Size s = text_box(l.text, style);
    width = std::max(width, s.width + (l.dot ? 3 * dot : 0));
    line_height = std::max(line_height, s.height);
  }
  const cv::Size panel_size(width + 2 * pad, int(lines.size()) * (line_height + pad) + pad);
  cv::Rect best;
  size_t fewest = joints.size() + 1;
  for (const cv::Point corner : {cv::Point(0, 0), cv::Point(bgr.cols - panel_size.width, 0),
                                 cv::Point(0, bgr.rows - panel_size.height),
                                 cv::Point(bgr.cols - panel_size.width, bgr.rows - panel_size.height)}) {
    const cv::Rect panel = inside(cv::Rect(corner, panel_size), bgr.size());
    const size_t covered = size_t(std::count_if(joints.begin(), joints.end(), [&](const cv::Point& p) { return panel.contains(p); }));
    if (covered < fewest) {
      fewest = covered;
      best = panel;
    }
  }
  const cv::Rect shown = best & cv::Rect(0, 0, bgr.cols, bgr.rows);
  cv::Mat area = bgr(shown);
  area.convertTo(area, -1, 0.35);
  int y = best.y + pad;
  for (const LegendLine& l : lines) {
    int x = best.x + pad;
    if (l.dot) {
      cv::circle(bgr, cv::Point(x + dot, y + line_height / 2), dot, *l.dot, cv::FILLED, cv::LINE_AA);
      x += 3 * dot;
    }
    put_text(bgr, l.text, cv::Rect(cv::Point(x, y), text_box(l.text, style)), style);
    y += line_height + pad;
  }
  return best;
}

std::string resolved(const fs::path& path) {
  std::error_code error;
  const fs::path absolute = fs::absolute(path, error);
  if (error) return path.lexically_normal().string();
  const fs::path canonical = fs::weakly_canonical(absolute, error);
  return (error ? absolute.lexically_normal() : canonical).string();
}

}  // namespace

std::vector<std::string> overlay_legend(std::span<const Result> results, bool robot_frame) {
  std::vector<std::string> texts;
  for (const LegendLine& l : legend_lines(results, robot_frame)) texts.push_back(l.text);
  return texts;
}

std::vector<cv::Rect> place_labels(std::span<const cv::Point> anchors, std::span<const cv::Size> sizes,
                                   cv::Size image, std::vector<cv::Rect> reserved) {
  if (anchors.size() != sizes.size()) throw Error("place_labels: one size per anchor");
  const cv::Rect frame(0, 0, image.width, image.height);
  std::vector<cv::Rect> placed;
  for (size_t i = 0; i < anchors.size(); ++i) {
    const cv::Point p = anchors[i];
    const cv::Size s = sizes[i];
    const int gap = std::max(2, s.height / 2);
    // Beside the point first (right, then left), centred on its height, then stepping a line up
    // or down at a time; above and below it last.
    std::vector<cv::Rect> candidates;
    for (int step = 0; step <= 12; ++step) {
      const int shift = (step + 1) / 2 * (s.height + 2) * (step % 2 ? -1 : 1);
      const int y = p.y - s.height / 2 + shift;
      candidates.emplace_back(p.x + gap, y, s.width, s.height);
      candidates.emplace_back(p.x - gap - s.width, y, s.width, s.height);
    }
    candidates.emplace_back(p.x - s.width / 2, p.y - gap - s.height, s.width, s.height);
    candidates.emplace_back(p.x - s.width / 2, p.y + gap, s.width, s.height);
    std::optional<cv::Rect> chosen;
    int least = -1;
    cv::Rect fallback;
    for (const cv::Rect& c : candidates) {
      const cv::Rect moved = inside(c, image);
      const int overlap = overlap_area(moved, placed) + overlap_area(moved, reserved);
      if ((c & frame) == c && overlap == 0) {
        chosen = c;
        break;
      }
      if (least < 0 || overlap < least) {
        least = overlap;
        fallback = moved;
      }
    }
    placed.push_back(chosen.value_or(fallback));
  }
  return placed;
}

void draw_overlay(cv::Mat& bgr, std::span<const Result> results, const std::optional<RigidTransform>& extrinsics) {
  const double scale = std::max(1.0, std::min(bgr.cols, bgr.rows) / 480.0);
  const int thickness = int(std::lround(2 * scale));
  const TextStyle style{0.4 * scale, std::max(1, thickness / 2)};
  std::vector<cv::Point> anchors;
  std::vector<std::string> labels;
  for (const Result& result : results) {
    const KeypointResult& k = result.keypoints;
    if (k.box) {
      const Box& b = *k.box;
      cv::rectangle(bgr, cv::Point(int(b.x0), int(b.y0)), cv::Point(int(b.x1), int(b.y1)), {255, 255, 255}, thickness);
    }
    std::map<int, cv::Point> points;
    for (const auto& k2 : k.keypoints_2d) {
      if (!k2.visible) continue;
      if (auto id = find_joint(k2.name)) points[*id] = cv::Point(int(std::lround(k2.u)), int(std::lround(k2.v)));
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
    for (size_t i = 0; i < k.keypoints_2d.size(); ++i) {
      const auto& k2 = k.keypoints_2d[i];
      if (!k2.visible) continue;
      const cv::Point p(int(std::lround(k2.u)), int(std::lround(k2.v)));
      const JointConfidence* c = i < k.confidence.size() ? &k.confidence[i] : nullptr;
      // u and v are chosen from separate distributions, so the 2-sigma region is an axis-aligned
      // ellipse.
      if (c && c->has_distributions) {
        const cv::Size axes(std::max(1, int(std::lround(2 * c->std_px[0]))), std::max(1, int(std::lround(2 * c->std_px[1]))));
        cv::ellipse(bgr, p, axes, 0, 0, 360, side_colour(k2.name), std::max(1, thickness / 2), cv::LINE_AA);
      }
      if (c && c->at_border) {
        const int r = int(8 * scale);
        cv::rectangle(bgr, p - cv::Point(r, r), p + cv::Point(r, r), kBorderColour, thickness);
      }
      cv::circle(bgr, p, int(4 * scale), side_colour(k2.name), cv::FILLED, cv::LINE_AA);
      std::string label = k2.name;
      if (i < k.keypoints_3d.size() && k.keypoints_3d[i].visible) {
        const auto& k3 = k.keypoints_3d[i];
        std::array<double, 3> xyz = {k3.x, k3.y, k3.z};
        if (extrinsics) xyz = extrinsics->apply(xyz);
        char text[64];
        std::snprintf(text, sizeof text, " (%.2f, %.2f, %.2f)", xyz[0], xyz[1], xyz[2]);
        label += text;
      }
      anchors.push_back(p);
      labels.push_back(std::move(label));
    }
  }
  // The legend and the labels go on last, over the drawing, so no bone crosses their text.
  const int pad = int(std::lround(4 * scale));
  const cv::Rect legend = draw_legend(bgr, legend_lines(results, extrinsics.has_value()), anchors, style, pad);
  std::vector<cv::Size> sizes;
  for (const std::string& label : labels) sizes.push_back(text_box(label, style));
  const std::vector<cv::Rect> boxes = place_labels(anchors, sizes, bgr.size(), {legend});
  for (size_t i = 0; i < labels.size(); ++i) {
    // A label pushed away from its joint is tied to it by a thin line.
    const cv::Rect near(boxes[i].x - 2 * pad, boxes[i].y - 2 * pad, boxes[i].width + 4 * pad, boxes[i].height + 4 * pad);
    if (!near.contains(anchors[i])) {
      const cv::Point end(std::clamp(anchors[i].x, boxes[i].x, boxes[i].x + boxes[i].width),
                          std::clamp(anchors[i].y, boxes[i].y, boxes[i].y + boxes[i].height));
      cv::line(bgr, anchors[i], end, {255, 255, 255}, 1, cv::LINE_AA);
    }
    put_text(bgr, labels[i], boxes[i], style);
  }
}

std::vector<std::string> overlay_paths(const std::string& overlay, const std::string& overlay_dir,
                                       const std::vector<std::string>& images, const std::string& image_dir) {
  if (!overlay.empty() && !overlay_dir.empty()) throw Error("give --overlay or --overlay-dir, not both");
  std::vector<std::string> paths;
  if (overlay.empty() && overlay_dir.empty()) return paths;
  const std::string flag = overlay.empty() ? "--overlay-dir" : "--overlay";
  fs::path folder;
  if (!overlay.empty()) {
    if (images.size() != 1) throw Error("--overlay takes one image; use --overlay-dir for several");
    folder = fs::path(overlay).parent_path();
    if (folder.empty()) folder = ".";
    bool writable = false;
    try {
      writable = cv::haveImageWriter(overlay);
    } catch (const cv::Exception&) {
      writable = false;
    }
    if (!writable) throw Error("--overlay '" + overlay + "': OpenCV cannot write this kind of file (give .png or .jpg)");
    paths.push_back(overlay);
  } else {
    folder = overlay_dir;
    std::error_code error;
    fs::create_directories(folder, error);
    if (!image_dir.empty() && fs::equivalent(folder, image_dir, error)) {
      throw Error("--overlay-dir '" + overlay_dir + "' is the --image-dir folder: its overlays would be read as "
                  "frames by the next run; give another folder");
    }
    for (const std::string& image : images) {
      paths.push_back((folder / (fs::path(image).filename().string() + ".overlay.png")).string());
    }
  }
  if (!fs::is_directory(folder) || access(folder.c_str(), W_OK | X_OK) != 0) {
    throw Error(flag + " '" + (overlay.empty() ? overlay_dir : overlay) + "': '" + folder.string() +
                "' is not a folder this process can write to");
  }
  // Inputs by resolved path and, for files that exist, by device and inode, which also catches a
  // hard link to an input.
  std::map<std::string, size_t> inputs;
  std::map<std::pair<dev_t, ino_t>, size_t> input_files;
  for (size_t i = 0; i < images.size(); ++i) {
    inputs.emplace(resolved(images[i]), i);
    struct stat st {};
    if (stat(images[i].c_str(), &st) == 0) input_files.emplace(std::pair{st.st_dev, st.st_ino}, i);
  }
  std::map<std::string, size_t> taken;
  for (size_t i = 0; i < paths.size(); ++i) {
    const std::string path = resolved(paths[i]);
    std::optional<size_t> input;
    if (auto at = inputs.find(path); at != inputs.end()) input = at->second;
    struct stat st {};
    if (!input && stat(paths[i].c_str(), &st) == 0) {
      if (auto at = input_files.find({st.st_dev, st.st_ino}); at != input_files.end()) input = at->second;
    }
    if (input) {
      throw Error(flag + ": the overlay '" + paths[i] + "' would replace the input image '" + images[*input] + "'");
    }
    const auto [at, added] = taken.emplace(path, i);
    if (!added) {
      throw Error(flag + ": images '" + images[at->second] + "' and '" + images[i] + "' would both write the overlay '" +
                  paths[i] + "' (they have the same file name; give them separate runs)");
    }
  }
  return paths;
}

}  // namespace taihri::app
