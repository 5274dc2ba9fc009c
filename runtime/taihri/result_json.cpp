#include "taihri/result_json.h"

#include <algorithm>

#include <nlohmann/json.hpp>

#include "taihri/session.h"
#include "taihri/version.h"

namespace taihri {

namespace {

using Json = nlohmann::ordered_json;

Json intrinsics_json(const Intrinsics& k) {
  return Json{{"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}};
}

Json point_json(const std::array<double, 3>& p) { return Json::array({p[0], p[1], p[2]}); }

// null for a joint the answer does not have; the spreads and mass are null without distributions.
Json confidence_json(const JointConfidence& c, const Keypoint2D& k2, const Keypoint3D& k3) {
  if (!k2.visible && !k3.visible && !c.has_distributions) return nullptr;
  Json out = Json::object();
  const bool known = c.has_distributions;
  out["std_px"] = known && k2.visible ? Json::array({c.std_px[0], c.std_px[1]}) : Json(nullptr);
  out["std_m"] = known && k3.visible ? point_json(c.std_m) : Json(nullptr);
  out["mass_5"] = known ? Json(c.mass_5) : Json(nullptr);
  out["at_border"] = c.at_border;
  out["in_frame"] = c.in_frame;
  return out;
}

}  // namespace

namespace {

Json result_json(const KeypointResult& result, const InputGeometry& geometry, const ResultJsonOptions& options) {
  Json out = Json::object();
  if (!options.image.empty()) out["image"] = options.image;
  if (options.question >= 0) out["question"] = options.question;
  out["raw_text"] = result.raw_text;
  out["bbox"] = result.box ? Json::array({result.box->x0, result.box->y0, result.box->x1,
                                          result.box->y1})
                           : Json(nullptr);
  Json k2 = Json::object();
  for (const Keypoint2D& k : result.keypoints_2d) {
    k2[k.name] = k.visible ? Json::array({k.u, k.v}) : Json(nullptr);
  }
  out["keypoints_2d"] = std::move(k2);
  Json k3 = Json::object();
  for (const Keypoint3D& k : result.keypoints_3d) {
    k3[k.name] = k.visible ? point_json({k.x, k.y, k.z}) : Json(nullptr);
  }
  out["keypoints_3d"] = std::move(k3);
  Json confidence = Json::object();
  const size_t joints = std::min({result.confidence.size(), result.keypoints_2d.size(), result.keypoints_3d.size()});
  for (size_t i = 0; i < joints; ++i) {
    confidence[result.keypoints_2d[i].name] =
        confidence_json(result.confidence[i], result.keypoints_2d[i], result.keypoints_3d[i]);
  }
  out["confidence"] = std::move(confidence);
  if (options.extrinsics) {
    Json robot = Json::object();
    for (const Keypoint3D& k : result.keypoints_3d) {
      robot[k.name] = k.visible ? point_json(options.extrinsics->apply({k.x, k.y, k.z}))
                                : Json(nullptr);
    }
    out["keypoints_robot"] = std::move(robot);
  }
  if (options.task) {
    Json targets = Json::object();
    Json missing = Json::array();
    for (int joint : options.task->joints) {
      const std::string_view name = kJointNames[static_cast<size_t>(joint)];
      const Keypoint3D* found = nullptr;
      for (const Keypoint3D& k : result.keypoints_3d) {
        if (k.name == name && k.visible) found = &k;
      }
      if (!found) {
        missing.push_back(name);
        continue;
      }
      const std::array<double, 3> p = {found->x, found->y, found->z};
      targets[std::string(name)] = point_json(options.extrinsics ? options.extrinsics->apply(p) : p);
    }
    out["task"] = Json{{"name", options.task->name},
                       {"frame", options.extrinsics ? "robot" : "camera"},
                       {"targets", std::move(targets)},
                       {"missing", std::move(missing)},
                       {"description", options.task->description}};
  }
  out["problems"] = result.problems;
  Json input = Json::object();
  input["width"] = geometry.original_width;
  input["height"] = geometry.original_height;
  input["scale"] = geometry.scale_x;
  if (geometry.scale_y != geometry.scale_x) input["scale_y"] = geometry.scale_y;
  input["scaled_size"] = Json::array({geometry.scaled_width, geometry.scaled_height});
  input["crop"] = Json::array(
      {geometry.crop.left, geometry.crop.top, geometry.crop.width, geometry.crop.height});
  input["intrinsics"] = intrinsics_json(geometry.intrinsics);
  input["model_intrinsics"] = intrinsics_json(geometry.model_intrinsics);
  out["input"] = std::move(input);
  Json timings = Json::object();
  for (const auto& [stage, ms] : options.timings_ms) timings[stage] = ms;
  out["timings_ms"] = std::move(timings);
  out["runtime"] = Json{{"version", TAIHRI_VERSION_STRING}};
  return out;
}

std::string dump(const Json& out, const ResultJsonOptions& options) {
  return out.dump(options.indent, ' ', false, Json::error_handler_t::replace);
}

}  // namespace

std::string result_to_json(const KeypointResult& result, const InputGeometry& geometry,
                           const ResultJsonOptions& options) {
  return dump(result_json(result, geometry, options), options);
}

std::string result_to_json(const Result& result, ResultJsonOptions options) {
  const Timings& t = result.timings;
  options.timings_ms = {{"preprocess", t.preprocess_ms}, {"vision", t.vision_ms}, {"prefill", t.prefill_ms},
                        {"decode", t.decode_ms},         {"total", t.total_ms}};
  Json out = result_json(result.keypoints, result.geometry, options);
  if (options.question >= 0) out["frame_reused"] = t.frame_reused;
  return dump(out, options);
}

}  // namespace taihri
