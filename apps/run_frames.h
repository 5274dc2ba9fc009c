// What `taihri run` works through: the frames of --image, --image-dir or --image-list, each with
// the camera and the questions that its own files give, and the questions of the command line.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "apps/camera_source.h"
#include "apps/flags.h"
#include "taihri/robot_frame.h"
#include "taihri/session.h"

namespace taihri::app {

struct RunQuestion {
  Question question;
  const TaskAffordance* task = nullptr;  // adds "task" with its targets to the answer
};

// The command line's questions in the order given: each --prompt, --keypoints and --task is one,
// except that a single --task beside a single --prompt or --keypoints only adds its targets to
// that question's answer. Empty when none is given. Throws taihri::Error on an unknown joint or
// task.
std::vector<RunQuestion> questions_from_flags(const Flags& flags);

struct FrameJob {
  std::string image;
  std::optional<CameraSource> camera;  // its own, used before the command line's
  std::vector<RunQuestion> questions;  // its own, used when the command line asks none
  nlohmann::ordered_json id;           // echoed first in its answers; null: none
};

// --image; --image-dir (sorted; a NAME.json beside NAME.png, or a camera_info.yaml in the folder,
// gives an image's camera; NAME.json may also ask its question); or --image-list (a path per line,
// or a JSON object per line: image (relative to the list file), fx, fy, cx, cy or camera_info (a
// file relative to the list, or an object), prompt / keypoints / task, id). Throws taihri::Error
// naming the file and line of anything malformed.
std::vector<FrameJob> frames_from_flags(const Flags& flags);

}  // namespace taihri::app
