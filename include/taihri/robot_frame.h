// Robot-frame targets (docs/robot-frame.md): the camera-to-base extrinsics that map camera-frame
// keypoints into the robot base frame, and the table of task affordances (which joints a
// controller reaches for in each interaction task).
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

namespace taihri {

// A 4×4 homogeneous transform, row-major: p_base = R * p_camera + t with R = m[0..2][0..2] and
// t = m[0..2][3], in metres.
struct RigidTransform {
  std::array<std::array<double, 4>, 4> m{};

  std::array<double, 3> apply(const std::array<double, 3>& p) const;
};

// How far RᵀR may be from I (per entry), det R from 1 and the last row from (0, 0, 0, 1).
inline constexpr double kRigidTolerance = 1e-4;

// Throws taihri::Error unless every entry is finite, the last row is (0, 0, 0, 1), R is a rotation
// (orthonormal, det +1) within `tolerance`, and the translation is under 100 m (larger ones are
// almost always millimetres).
void validate_rigid(const RigidTransform& transform, double tolerance = kRigidTolerance);

// The extrinsics JSON: {"camera_to_base": [[r00, r01, r02, tx], ..., [0, 0, 0, 1]]} or the bare
// 4×4 array. `source` names the input in errors. Validated with validate_rigid.
RigidTransform parse_extrinsics(std::string_view json_text, std::string_view source);
// parse_extrinsics of a file; throws taihri::Error when it cannot be read.
RigidTransform load_extrinsics(const std::string& path);

struct TaskAffordance {
  std::string_view name;         // the --task value, e.g. "hand_shake"
  std::vector<int> joints;       // joint ids a controller targets, in reaching order
  std::string_view description;  // how the region is approximated by joints
};

// hand_shake, shoulder_massage, hug, lift_from_wheelchair (docs/robot-frame.md).
const std::vector<TaskAffordance>& task_affordances();
// Throws taihri::Error naming the task and listing the known ones.
const TaskAffordance& find_task(std::string_view name);

}  // namespace taihri
