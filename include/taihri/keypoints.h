// TAIHRI's keypoints: the 22 SMPL body joints it names, the keypoint-list prompt, the parser of its
// answer text (spec/taihri.md §4) and the decoded result in the original image's pixels and the
// camera frame's metres. Plain structs so robot code, the CLI and the C API share them.
#pragma once

#include <array>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "taihri/confidence.h"
#include "taihri/problem.h"

namespace taihri {

inline constexpr int kJointCount = 22;
// SMPL body order: the index of a name is its joint id (spec/taihri.md §4).
inline constexpr std::array<std::string_view, kJointCount> kJointNames = {
    "pelvis",     "left_hip",      "right_hip",      "spine1",     "left_knee",
    "right_knee", "spine2",        "left_ankle",     "right_ankle", "spine3",
    "left_foot",  "right_foot",    "neck",           "left_collar", "right_collar",
    "head",       "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist"};

// The id of a joint name ("left_wrist"), or nullopt.
std::optional<int> find_joint(std::string_view name);
// The id of a joint name; throws taihri::Error naming it and listing the known names.
int joint_index(std::string_view name);

// "a,b,c" or "a, b, c" (the --keypoints flag) as joint ids in the given order. Throws
// taihri::Error on an empty list, an empty item, an unknown or a repeated name.
std::vector<int> parse_joint_list(std::string_view list);

// TAIHRI's keypoint-list prompt: "Can you provide the 2D and 3D coordinates of the following
// keypoints of the person: a, b, c?". Throws taihri::Error on an empty list or a bad id.
std::string keypoint_prompt(std::span<const int> joints);
// The joints of a prompt written in that template (surrounding whitespace ignored), or nullopt
// for any other text (a free instruction). Throws taihri::Error when the template names an
// unknown or repeated joint, since such a prompt is a typo rather than an instruction.
std::optional<std::vector<int>> joints_from_prompt(std::string_view prompt);

// The answer as written, in bins 0..999 (spec/taihri.md §4).
struct ParsedJoint {
  int joint = 0;
  std::optional<std::array<int, 2>> bins_2d;  // absent: not in the 2D section or malformed there
  std::optional<std::array<int, 3>> bins_3d;  // absent: not in the 3D section or malformed there
};

struct ParsedAnswer {
  std::optional<std::array<int, 4>> box_bins;  // x0, y0, x1, y1
  std::vector<ParsedJoint> joints;             // in order of first appearance
  // One per thing that was not a well-formed part of the answer (malformed entry, joint in one
  // section only, unknown name, repeated joint, missing section, stray text).
  std::vector<Problem> problems;
};

// Parses TAIHRI's answer text the way its parser.py does: a joint is `<|name|>` or `<name>`, bins
// are `<N>`, commas between items are optional and any whitespace is allowed; a 2D entry needs
// exactly two bins and a 3D entry exactly three, each 0..999. A malformed entry leaves that
// section's bins absent (reported, never guessed); a repeated joint keeps its first entry. An
// unterminated section (a truncated answer) is read to the next section or the end. Never throws
// on any text.
ParsedAnswer parse_answer(std::string_view text);

// A box in original-image pixels.
struct Box {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

struct Keypoint2D {
  std::string name;
  double u = 0, v = 0;  // original-image pixels
  bool visible = false;  // false: missing or malformed in the answer; u, v are then 0
};

struct Keypoint3D {
  std::string name;
  double x = 0, y = 0, z = 0;  // metres in the camera frame: x right, y down, z forward
  bool visible = false;
};

struct KeypointResult {
  std::string raw_text;
  std::optional<Box> box;
  // The same joints in the same order in both: the requested joints first (in request order),
  // then any others the answer named, in order of appearance.
  std::vector<Keypoint2D> keypoints_2d;
  std::vector<Keypoint3D> keypoints_3d;
  std::vector<JointConfidence> confidence;  // the same joints again (include/taihri/confidence.h)
  // Parser problems, requested joints the answer lacks, at_border, out_of_frame and
  // low_confidence joints, and notes on the camera (docs/json-schema.md, "problems").
  std::vector<Problem> problems;
};

}  // namespace taihri
