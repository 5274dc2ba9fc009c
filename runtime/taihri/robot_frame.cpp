#include "taihri/robot_frame.h"

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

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

namespace {

constexpr const char* kExtrinsicsFormats =
    "{\"camera_to_base\": 4x4 or 3x4 rows}, a bare 4x4 or 3x4 array of rows, or {\"translation\": [x, y, z], "
    "\"rotation\": [x, y, z, w]} (a unit quaternion; objects {x, y, z[, w]} as ROS tf writes them, optionally "
    "under \"transform\"); docs/robot-frame.md";

// [x, y, z(, w)] or {x, y, z(, w)}.
std::vector<double> components(const nlohmann::json& v, size_t n, const std::string& what) {
  std::vector<double> out;
  const char* names[] = {"x", "y", "z", "w"};
  if (v.is_array() && v.size() == n) {
    for (const auto& e : v) {
      if (!e.is_number()) throw Error(what + " has an entry that is not a number");
      out.push_back(e.get<double>());
    }
  } else if (v.is_object() && v.size() == n) {
    for (size_t i = 0; i < n; ++i) {
      if (!v.contains(names[i]) || !v[names[i]].is_number()) {
        throw Error(what + " needs the number \"" + names[i] + "\"");
      }
      out.push_back(v[names[i]].get<double>());
    }
  } else {
    throw Error(what + " must be " + std::to_string(n) + " numbers (an array or {x, y, z" + (n == 4 ? ", w" : "") + "})");
  }
  return out;
}

RigidTransform from_rows(const nlohmann::json& rows, const std::string& where) {
  if (!rows.is_array() || (rows.size() != 4 && rows.size() != 3)) {
    throw Error(where + ": the matrix must be 4 (or 3) rows of 4 numbers");
  }
  RigidTransform t;
  for (size_t r = 0; r < rows.size(); ++r) {
    const nlohmann::json& row = rows[r];
    if (!row.is_array() || row.size() != 4) {
      throw Error(where + ": row " + std::to_string(r) + " is not 4 numbers");
    }
    for (size_t c = 0; c < 4; ++c) {
      if (!row[c].is_number()) {
        throw Error(where + ": entry [" + std::to_string(r) + "][" + std::to_string(c) + "] is not a number");
      }
      t.m[r][c] = row[c].get<double>();
    }
  }
  // A 3x4 matrix is the 4x4 without its constant last row.
  if (rows.size() == 3) t.m[3] = {0, 0, 0, 1};
  return t;
}

RigidTransform from_translation_rotation(const nlohmann::json& doc, const std::string& where) {
  const std::vector<double> p = components(doc["translation"], 3, where + ": translation");
  const char* key = doc.contains("rotation") ? "rotation" : "quaternion";
  if (!doc.contains(key)) throw Error(where + ": a translation needs its \"rotation\" quaternion [x, y, z, w]");
  const std::vector<double> q = components(doc[key], 4, where + ": " + key);
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(std::abs(norm - 1) <= 1e-3)) {
    throw Error(where + ": " + key + " has norm " + number(norm) + "; a rotation is a unit quaternion [x, y, z, w]");
  }
  const double x = q[0] / norm, y = q[1] / norm, z = q[2] / norm, w = q[3] / norm;
  RigidTransform t;
  t.m[0] = {1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), p[0]};
  t.m[1] = {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), p[1]};
  t.m[2] = {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), p[2]};
  t.m[3] = {0, 0, 0, 1};
  return t;
}

}  // namespace

RigidTransform parse_extrinsics(std::string_view json_text, std::string_view source) {
  const std::string where(source);
  const nlohmann::json doc = json_io::parse(json_text, source, kExtrinsicsFormats);
  RigidTransform t;
  const nlohmann::json* body = &doc;
  if (doc.is_object() && doc.contains("transform") && doc["transform"].is_object()) body = &doc["transform"];
  if (body->is_array()) {
    t = from_rows(*body, where);
  } else if (body->is_object() && body->contains("camera_to_base")) {
    t = from_rows((*body)["camera_to_base"], where + ": camera_to_base");
  } else if (body->is_object() && body->contains("translation")) {
    t = from_translation_rotation(*body, where);
  } else {
    throw Error(where + ": not an extrinsics file; expected " + kExtrinsicsFormats);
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
