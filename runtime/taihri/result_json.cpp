#include "taihri/result_json.h"

#include <algorithm>
#include <cmath>

#include <nlohmann/json.hpp>

#include "taihri/session.h"
#include "taihri/version.h"

namespace taihri {

namespace {

using Json = nlohmann::ordered_json;

// The digits a controller can use: bins are about 5 mm and a pixel or more apart, so 0.1 mm and
// 0.01 px (and 1e-4 of a probability, 0.01 ms) lose nothing; full precision keeps every digit.
struct Digits {
  bool full = false;
  // k / 10^n is the double nearest the decimal, which JSON then prints with n digits at most.
  double round(double v, double per_unit) const { return full ? v : std::round(v * per_unit) / per_unit; }
  double m(double v) const { return round(v, 1e4); }
  double px(double v) const { return round(v, 1e2); }
  double probability(double v) const { return round(v, 1e4); }
  double ms(double v) const { return round(v, 1e2); }
  Json point_m(const std::array<double, 3>& p) const { return Json::array({m(p[0]), m(p[1]), m(p[2])}); }
};

Json intrinsics_json(const Intrinsics& k) {
  return Json{{"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}};
}

// null for a joint the answer does not have; the spreads and mass are null without distributions.
Json confidence_json(const JointConfidence& c, const Keypoint2D& k2, const Keypoint3D& k3, const Digits& d) {
  if (!k2.visible && !k3.visible && !c.has_distributions) return nullptr;
  Json out = Json::object();
  const bool known = c.has_distributions;
  out["std_px"] = known && k2.visible ? Json::array({d.px(c.std_px[0]), d.px(c.std_px[1])}) : Json(nullptr);
  out["std_m"] = known && k3.visible ? d.point_m(c.std_m) : Json(nullptr);
  out["mass_5"] = known ? Json(d.probability(c.mass_5)) : Json(nullptr);
  out["at_border"] = c.at_border;
  out["in_frame"] = c.in_frame;
  return out;
}

Json problem_json(const Problem& p) {
  Json out{{"code", p.code}};
  if (!p.joint.empty()) out["joint"] = p.joint;
  out["message"] = p.message;
  return out;
}

Json result_json(const KeypointResult& result, const InputGeometry& geometry, const ResultJsonOptions& options) {
  const Digits d{options.full_precision};
  Json out = Json::object();
  if (!options.image.empty()) out["image"] = options.image;
  if (options.question >= 0) out["question"] = options.question;
  out["raw_text"] = result.raw_text;
  out["bbox"] = result.box ? Json::array({d.px(result.box->x0), d.px(result.box->y0), d.px(result.box->x1),
                                          d.px(result.box->y1)})
                           : Json(nullptr);
  Json k2 = Json::object();
  for (const Keypoint2D& k : result.keypoints_2d) {
    k2[k.name] = k.visible ? Json::array({d.px(k.u), d.px(k.v)}) : Json(nullptr);
  }
  out["keypoints_2d"] = std::move(k2);
  Json k3 = Json::object();
  for (const Keypoint3D& k : result.keypoints_3d) {
    k3[k.name] = k.visible ? d.point_m({k.x, k.y, k.z}) : Json(nullptr);
  }
  out["keypoints_3d"] = std::move(k3);
  Json confidence = Json::object();
  const size_t joints = std::min({result.confidence.size(), result.keypoints_2d.size(), result.keypoints_3d.size()});
  for (size_t i = 0; i < joints; ++i) {
    confidence[result.keypoints_2d[i].name] =
        confidence_json(result.confidence[i], result.keypoints_2d[i], result.keypoints_3d[i], d);
  }
  out["confidence"] = std::move(confidence);
  if (options.extrinsics) {
    Json robot = Json::object();
    for (const Keypoint3D& k : result.keypoints_3d) {
      robot[k.name] = k.visible ? d.point_m(options.extrinsics->apply({k.x, k.y, k.z})) : Json(nullptr);
    }
    out["keypoints_robot"] = std::move(robot);
  }
  std::vector<Problem> task_problems;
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
        task_problems.push_back({"task_target_missing",
                                 std::string(name) + ", a target of " + std::string(options.task->name) +
                                     ", is not in the answer",
                                 std::string(name)});
        continue;
      }
      const std::array<double, 3> p = {found->x, found->y, found->z};
      targets[std::string(name)] = d.point_m(options.extrinsics ? options.extrinsics->apply(p) : p);
    }
    out["task"] = Json{{"name", options.task->name},
                       {"frame", options.extrinsics ? "robot" : "camera"},
                       {"targets", std::move(targets)},
                       {"missing", std::move(missing)},
                       {"description", options.task->description}};
  }
  Json problems = Json::array();
  for (const Problem& p : result.problems) problems.push_back(problem_json(p));
  for (const Problem& p : task_problems) problems.push_back(problem_json(p));
  out["problems"] = std::move(problems);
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
  for (const auto& [stage, ms] : options.timings_ms) timings[stage] = d.ms(ms);
  out["timings_ms"] = std::move(timings);
  Json runtime{{"version", TAIHRI_VERSION_STRING}};
  if (options.model) runtime["model"] = Json{{"file", options.model->file}, {"content_hash", options.model->content_hash}};
  out["runtime"] = std::move(runtime);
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
  if (!options.model) options.model = result.model;
  options.timings_ms = {{"preprocess", t.preprocess_ms}, {"vision", t.vision_ms}, {"prefill", t.prefill_ms},
                        {"decode", t.decode_ms},         {"total", t.total_ms}};
  Json out = result_json(result.keypoints, result.geometry, options);
  if (options.question >= 0) out["frame_reused"] = t.frame_reused;
  return dump(out, options);
}

}  // namespace taihri
