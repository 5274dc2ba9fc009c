#include "taihri/robot_frame.h"

#include <cmath>
#include <cstdio>

#include "runtime/taihri/json_io.h"
#include "taihri/error.h"
#include "taihri/keypoints.h"

namespace taihri {

namespace {

constexpr double kMaxTranslationMetres = 100.0;

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

}  // namespace

std::array<double, 3> RigidTransform::apply(const std::array<double, 3>& p) const {
  std::array<double, 3> out{};
  for (size_t r = 0; r < 3; ++r) {
    out[r] = m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + m[r][3];
  }
  return out;
}

void validate_rigid(const RigidTransform& t, double tolerance) {
  for (const auto& row : t.m) {
    for (double v : row) {
      if (!std::isfinite(v)) throw Error("the transform has a non-finite entry");
    }
  }
  const std::array<double, 4> last = {0, 0, 0, 1};
  for (size_t c = 0; c < 4; ++c) {
    if (std::abs(t.m[3][c] - last[c]) > tolerance) {
      throw Error("the transform's last row must be [0, 0, 0, 1], entry " + std::to_string(c) +
                  " is " + number(t.m[3][c]));
    }
  }
  for (size_t i = 0; i < 3; ++i) {
    for (size_t j = 0; j < 3; ++j) {
      double dot = 0;
      for (size_t k = 0; k < 3; ++k) dot += t.m[k][i] * t.m[k][j];
      if (std::abs(dot - (i == j ? 1.0 : 0.0)) > tolerance) {
        throw Error("the rotation part is not orthonormal (column " + std::to_string(i) +
                    " · column " + std::to_string(j) + " = " + number(dot) +
                    "); is it scaled or not a rotation?");
      }
    }
  }
  const auto& m = t.m;
  const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                     m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                     m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  if (std::abs(det - 1.0) > tolerance) {
    throw Error("the rotation part has determinant " + number(det) +
                " (a reflection, not a rotation)");
  }
  const double distance = std::sqrt(m[0][3] * m[0][3] + m[1][3] * m[1][3] + m[2][3] * m[2][3]);
  if (distance > kMaxTranslationMetres) {
    throw Error("the translation is " + number(distance) +
                " m long; extrinsics are in metres (millimetres given?)");
  }
}

RigidTransform parse_extrinsics(std::string_view json_text, std::string_view source) {
  const std::string where(source);
  const nlohmann::json doc = json_io::parse(json_text, source);
  const nlohmann::json* rows = &doc;
  if (doc.is_object()) {
    if (!doc.contains("camera_to_base")) {
      throw Error(where + ": no \"camera_to_base\" key (a 4x4 array of rows)");
    }
    rows = &doc["camera_to_base"];
  }
  if (!rows->is_array() || rows->size() != 4) {
    throw Error(where + ": camera_to_base must be 4 rows of 4 numbers");
  }
  RigidTransform t;
  for (size_t r = 0; r < 4; ++r) {
    const nlohmann::json& row = (*rows)[r];
    if (!row.is_array() || row.size() != 4) {
      throw Error(where + ": row " + std::to_string(r) + " is not 4 numbers");
    }
    for (size_t c = 0; c < 4; ++c) {
      if (!row[c].is_number()) {
        throw Error(where + ": entry [" + std::to_string(r) + "][" + std::to_string(c) +
                    "] is not a number");
      }
      t.m[r][c] = row[c].get<double>();
    }
  }
  try {
    validate_rigid(t);
  } catch (const Error& e) {
    throw Error(where + ": " + e.what());
  }
  return t;
}

RigidTransform load_extrinsics(const std::string& path) {
  return parse_extrinsics(json_io::read_text_file(path), path);
}

const std::vector<TaskAffordance>& task_affordances() {
  static const std::vector<TaskAffordance> table = {
      {"hand_shake", {joint_index("right_wrist")}, "the right hand, reached at the right wrist"},
      {"shoulder_massage",
       {joint_index("left_shoulder"), joint_index("right_shoulder")},
       "both shoulders"},
      {"hug",
       {joint_index("left_shoulder"), joint_index("right_shoulder"), joint_index("spine3")},
       "both shoulders and the upper back (spine3)"},
      {"lift_from_wheelchair",
       {joint_index("left_shoulder"), joint_index("right_shoulder"), joint_index("spine2")},
       "the underarms, which SMPL has no joint for: approximated by both shoulders (the arm "
       "pits lie just below and inside them) and spine2 (chest height, the lift's centre)"},
  };
  return table;
}

const TaskAffordance& find_task(std::string_view name) {
  std::string known;
  for (const TaskAffordance& task : task_affordances()) {
    if (task.name == name) return task;
    if (!known.empty()) known += ", ";
    known += task.name;
  }
  throw Error("unknown task '" + std::string(name) + "' (known: " + known + ")");
}

}  // namespace taihri
