// The result JSON of `taihri run` and `taihri parse` (docs/json-schema.md).
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "taihri/geometry.h"
#include "taihri/keypoints.h"
#include "taihri/model_identity.h"
#include "taihri/robot_frame.h"

namespace taihri {

struct ResultJsonOptions {
  std::string image;                         // the image's path; empty: no "image" key
  std::optional<RigidTransform> extrinsics;  // adds keypoints_robot
  const TaskAffordance* task = nullptr;      // adds "task" with its targets
  std::vector<std::pair<std::string, double>> timings_ms;  // stage name and milliseconds
  int indent = 2;  // -1: one line, for JSON lines
  int question = -1;  // >= 0: the index of the question among several on one frame
  // Every digit of the numbers; by default metres are rounded to 0.1 mm, pixels to 0.01 px.
  bool full_precision = false;
  std::optional<ModelIdentity> model;  // adds runtime.model; result_to_json(Result) takes the result's
};

std::string result_to_json(const KeypointResult& result, const InputGeometry& geometry,
                           const ResultJsonOptions& options);

struct Result;  // include/taihri/session.h
// The JSON of one Session::run (or ask) as `taihri run` writes it: options.timings_ms become the
// run's stages (preprocess, vision, prefill, decode, total), and with options.question >= 0
// "question" and "frame_reused" are added.
std::string result_to_json(const Result& result, ResultJsonOptions options);

}  // namespace taihri
