#include "taihri/geometry.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "taihri/error.h"

namespace taihri {

namespace {

// Larger scaled sides mean intrinsics in the wrong unit (e.g. metres); the resize would need
// gigabytes.
constexpr int kMaxScaledSide = 32768;
constexpr int kMaxImageSide = 1 << 16;

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

void check_bin(int bin) {
  if (bin < 0 || bin >= kBinCount) throw Error("bin " + std::to_string(bin) + " is not 0..999");
}

int nearest_bin(double unit) {
  const double bin = std::round(unit * (kBinCount - 1));
  if (!(bin > 0)) return 0;  // also NaN
  return bin >= kBinCount - 1 ? kBinCount - 1 : static_cast<int>(bin);
}

bool is_border(int bin) { return bin == 0 || bin == kBinCount - 1; }

bool inside_image(double u, double v, const InputGeometry& g) {
  return u >= 0 && u <= g.original_width && v >= 0 && v <= g.original_height;
}

// The flags of include/taihri/confidence.h from the written bins.
JointConfidence joint_flags(const ParsedJoint& joint, const Keypoint2D& k2, const Keypoint3D& k3,
                            const InputGeometry& g) {
  JointConfidence c;
  bool in_frame = k2.visible || k3.visible;
  if (joint.bins_2d) {
    const bool border = std::any_of(joint.bins_2d->begin(), joint.bins_2d->end(), is_border);
    c.at_border = border;
    in_frame = in_frame && !border && inside_image(k2.u, k2.v, g);
  }
  if (joint.bins_3d) {
    c.at_border = c.at_border || std::any_of(joint.bins_3d->begin(), joint.bins_3d->end(), is_border);
    const Intrinsics& k = g.intrinsics;
    in_frame = in_frame && k3.z > 0 && inside_image(k.fx * k3.x / k3.z + k.cx, k.fy * k3.y / k3.z + k.cy, g);
  }
  c.in_frame = in_frame;
  return c;
}

}  // namespace

void validate_intrinsics(const Intrinsics& k) {
  for (auto [name, value] : {std::pair{"fx", k.fx}, std::pair{"fy", k.fy}}) {
    if (!std::isfinite(value) || value <= 0) {
      throw Error(std::string("focal length ") + name + " = " + number(value) +
                  " must be a finite positive number of pixels");
    }
  }
  for (auto [name, value] : {std::pair{"cx", k.cx}, std::pair{"cy", k.cy}}) {
    if (!std::isfinite(value)) {
      throw Error(std::string("principal point ") + name + " = " + number(value) +
                  " must be finite");
    }
  }
}

InputGeometry plan_input_geometry(int width, int height, const Intrinsics& intrinsics,
                                  const GeometryOptions& options) {
  if (width <= 0 || height <= 0 || width > kMaxImageSide || height > kMaxImageSide) {
    throw Error("image size " + std::to_string(width) + "x" + std::to_string(height) +
                " must have sides of 1.." + std::to_string(kMaxImageSide));
  }
  validate_intrinsics(intrinsics);
  // The one value that gives away intrinsics meant for another resolution (or normalised ones).
  if (intrinsics.cx < 0 || intrinsics.cx > width || intrinsics.cy < 0 || intrinsics.cy > height) {
    throw Error("principal point (" + number(intrinsics.cx) + ", " + number(intrinsics.cy) + ") lies outside the " +
                std::to_string(width) + "x" + std::to_string(height) +
                " image; are the intrinsics in pixels of this image's resolution?");
  }
  if (!std::isfinite(options.unified_focal) || options.unified_focal <= 0) {
    throw Error("unified focal " + number(options.unified_focal) + " must be positive");
  }
  if (options.crop < 0) throw Error("crop " + std::to_string(options.crop) + " is negative");

  InputGeometry g;
  g.original_width = width;
  g.original_height = height;
  g.intrinsics = intrinsics;
  // TAIHRI computes s = 1000 / f first and then int(W * s); the same order gives the same size.
  g.scale_x = options.unified_focal / intrinsics.fx;
  g.scale_y = options.unified_focal / intrinsics.fy;
  const double scaled_w = std::floor(width * g.scale_x);
  const double scaled_h = std::floor(height * g.scale_y);
  if (scaled_w < 1 || scaled_h < 1 || scaled_w > kMaxScaledSide || scaled_h > kMaxScaledSide) {
    throw Error("focal unification of a " + std::to_string(width) + "x" + std::to_string(height) +
                " image with fx = " + number(intrinsics.fx) + ", fy = " + number(intrinsics.fy) +
                " gives " + number(scaled_w) + "x" + number(scaled_h) +
                " pixels; are the intrinsics in pixels of this image?");
  }
  g.scaled_width = static_cast<int>(scaled_w);
  g.scaled_height = static_cast<int>(scaled_h);
  const int crop_w = options.crop > 0 ? std::min(options.crop, g.scaled_width) : g.scaled_width;
  const int crop_h =
      options.crop > 0 ? std::min(options.crop, g.scaled_height) : g.scaled_height;
  g.crop = PixelRect{(g.scaled_width - crop_w) / 2, (g.scaled_height - crop_h) / 2, crop_w, crop_h};
  g.model_intrinsics = Intrinsics{options.unified_focal, options.unified_focal,
                                  intrinsics.cx * g.scale_x - g.crop.left,
                                  intrinsics.cy * g.scale_y - g.crop.top};
  return g;
}

std::array<double, 2> bins_to_pixel(std::array<int, 2> bins, const InputGeometry& g) {
  check_bin(bins[0]);
  check_bin(bins[1]);
  // parser.py's order: N / 999 first, then times the model-input side.
  const double u_in = bins[0] / double(kBinCount - 1) * g.crop.width;
  const double v_in = bins[1] / double(kBinCount - 1) * g.crop.height;
  return {(u_in + g.crop.left) / g.scale_x, (v_in + g.crop.top) / g.scale_y};
}

std::array<int, 2> pixel_to_bins(std::array<double, 2> pixel, const InputGeometry& g) {
  const double u_in = pixel[0] * g.scale_x - g.crop.left;
  const double v_in = pixel[1] * g.scale_y - g.crop.top;
  return {nearest_bin(u_in / g.crop.width), nearest_bin(v_in / g.crop.height)};
}

void validate_volume(const InteractionVolume& v) {
  const std::array<std::array<double, 2>, 3> axes = {
      {{v.x_min, v.x_max}, {v.y_min, v.y_max}, {v.z_min, v.z_max}}};
  for (size_t a = 0; a < 3; ++a) {
    if (!std::isfinite(axes[a][0]) || !std::isfinite(axes[a][1]) || !(axes[a][0] < axes[a][1])) {
      throw Error(std::string("interaction volume ") + "xyz"[a] + " range [" +
                  number(axes[a][0]) + ", " + number(axes[a][1]) + "] is not a finite min < max");
    }
  }
}

std::array<double, 3> bins_to_metres(std::array<int, 3> bins, const InteractionVolume& v) {
  for (int b : bins) check_bin(b);
  const auto decode = [](int bin, double lo, double hi) {
    return bin / double(kBinCount - 1) * (hi - lo) + lo;
  };
  return {decode(bins[0], v.x_min, v.x_max), decode(bins[1], v.y_min, v.y_max),
          decode(bins[2], v.z_min, v.z_max)};
}

std::array<int, 3> metres_to_bins(std::array<double, 3> p, const InteractionVolume& v) {
  return {nearest_bin((p[0] - v.x_min) / (v.x_max - v.x_min)),
          nearest_bin((p[1] - v.y_min) / (v.y_max - v.y_min)),
          nearest_bin((p[2] - v.z_min) / (v.z_max - v.z_min))};
}

KeypointResult decode_answer(const ParsedAnswer& answer, std::string raw_text,
                             const InputGeometry& geometry, const InteractionVolume& volume,
                             std::span<const int> requested) {
  validate_volume(volume);
  KeypointResult result;
  result.raw_text = std::move(raw_text);
  const Intrinsics& k = geometry.intrinsics;
  const double off_x = std::abs(k.cx - geometry.original_width / 2.0) / geometry.original_width;
  const double off_y = std::abs(k.cy - geometry.original_height / 2.0) / geometry.original_height;
  if (off_x > kPrincipalPointOffCentre || off_y > kPrincipalPointOffCentre) {
    result.problems.push_back({"principal_point_off_centre",
                               "principal point (" + number(k.cx) + ", " + number(k.cy) + ") is more than " +
                                   std::to_string(int(kPrincipalPointOffCentre * 100)) + "% of the " +
                                   std::to_string(geometry.original_width) + "x" +
                                   std::to_string(geometry.original_height) +
                                   " image from its centre; check that the intrinsics are this camera's"});
  }
  result.problems.insert(result.problems.end(), answer.problems.begin(), answer.problems.end());
  if (answer.box_bins) {
    const auto& b = *answer.box_bins;
    const auto p0 = bins_to_pixel({b[0], b[1]}, geometry);
    const auto p1 = bins_to_pixel({b[2], b[3]}, geometry);
    result.box = Box{p0[0], p0[1], p1[0], p1[1]};
  }
  std::map<int, const ParsedJoint*> by_joint;
  for (const ParsedJoint& j : answer.joints) by_joint[j.joint] = &j;
  std::vector<int> order;
  for (int j : requested) {
    if (j < 0 || j >= kJointCount) throw Error("joint id " + std::to_string(j) + " is not 0..21");
    if (std::find(order.begin(), order.end(), j) == order.end()) order.push_back(j);
  }
  for (const ParsedJoint& j : answer.joints) {
    if (std::find(order.begin(), order.end(), j.joint) == order.end()) order.push_back(j.joint);
  }
  for (int j : order) {
    const std::string name(kJointNames[static_cast<size_t>(j)]);
    Keypoint2D k2{name};
    Keypoint3D k3{name};
    JointConfidence c;
    auto it = by_joint.find(j);
    if (it == by_joint.end()) {
      result.problems.push_back({"missing_joint", name + " was requested but is not in the answer", name});
    } else {
      if (it->second->bins_2d) {
        const auto p = bins_to_pixel(*it->second->bins_2d, geometry);
        k2 = Keypoint2D{name, p[0], p[1], true};
      }
      if (it->second->bins_3d) {
        const auto p = bins_to_metres(*it->second->bins_3d, volume);
        k3 = Keypoint3D{name, p[0], p[1], p[2], true};
      }
      c = joint_flags(*it->second, k2, k3, geometry);
      if (c.at_border) {
        result.problems.push_back(
            {"at_border", name + ": a written bin is 0 or 999; the joint may lie beyond the image or the volume", name});
      }
      if ((k2.visible || k3.visible) && !c.in_frame) {
        result.problems.push_back({"out_of_frame",
                                   name + ": not inside the " + std::to_string(geometry.original_width) + "x" +
                                       std::to_string(geometry.original_height) + " image",
                                   name});
      }
    }
    result.keypoints_2d.push_back(std::move(k2));
    result.keypoints_3d.push_back(std::move(k3));
    result.confidence.push_back(c);
  }
  return result;
}

KeypointResult decode_text(std::string_view raw_text, const InputGeometry& geometry,
                           const InteractionVolume& volume, std::span<const int> requested) {
  return decode_answer(parse_answer(raw_text), std::string(raw_text), geometry, volume, requested);
}

}  // namespace taihri
