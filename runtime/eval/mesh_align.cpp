#include "taihri/mesh_align.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "runtime/taihri/json_io.h"
#include "taihri/error.h"
#include "taihri/keypoints.h"

namespace taihri {

namespace {

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    size_t end = i;
    while (end < line.size() && line[end] != ' ' && line[end] != '\t') ++end;
    if (end > i) words.push_back(line.substr(i, end - i));
    i = end;
  }
  return words;
}

double parse_number(std::string_view word, const std::string& where) {
  const std::string text(word);
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
    throw Error(where + ": '" + text + "' is not a finite number");
  }
  return v;
}

long long parse_index(std::string_view word, const std::string& where) {
  const std::string text(word);
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno == ERANGE || v == 0) {
    throw Error(where + ": '" + text + "' is not a vertex index");
  }
  return v;
}

Eigen::Vector3d to_eigen(const Vec3& p) { return Eigen::Vector3d(p[0], p[1], p[2]); }

Similarity from_eigen(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation,
                      double scale) {
  Similarity s;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) s.rotation[r][c] = rotation(r, c);
    s.translation[r] = translation(r);
  }
  s.scale = scale;
  return s;
}

// Coordinates are metres; anything closer than this is the same place.
constexpr double kCoincidentMetres = 1e-9;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

std::array<double, 3> padded(const Eigen::VectorXd& values) {
  std::array<double, 3> out{};
  for (Eigen::Index i = 0; i < std::min<Eigen::Index>(3, values.size()); ++i) out[size_t(i)] = values(i);
  return out;
}

std::string format_number(const char* format, double value) {
  char text[32];
  std::snprintf(text, sizeof text, format, value);
  return text;
}

// The least-turn alignment of direction `from` onto `to` about the centroids.
Similarity least_turn(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                      const Eigen::Vector3d& mesh_centroid, const Eigen::Vector3d& anchor_centroid,
                      double scale) {
  const Eigen::Matrix3d rotation =
      Eigen::Quaterniond::FromTwoVectors(from, to).normalized().toRotationMatrix();
  return from_eigen(rotation, anchor_centroid - scale * rotation * mesh_centroid, scale);
}

}  // namespace

ObjMesh parse_obj(std::string_view text, std::string_view source) {
  ObjMesh mesh;
  size_t start = 0;
  int number = 0;
  while (start <= text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    start = end + 1;
    ++number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::string where = std::string(source) + ":" + std::to_string(number);
    const std::vector<std::string_view> words = split_words(line);
    if (words.empty() || (words[0] != "v" && words[0] != "vn" && words[0] != "f")) {
      if (end == text.size() && line.empty()) break;  // no empty line after the final newline
      mesh.lines.push_back({ObjMesh::Line::Kind::kVerbatim, std::string(line), 0});
      continue;
    }
    if (words[0] == "v" || words[0] == "vn") {
      if (words.size() < 4) throw Error(where + ": '" + std::string(words[0]) + "' needs x y z");
      const Vec3 p = {parse_number(words[1], where), parse_number(words[2], where),
                      parse_number(words[3], where)};
      // What follows z (a w or vertex colours) is kept as written.
      const size_t rest = static_cast<size_t>(words[3].data() + words[3].size() - line.data());
      const bool vertex = words[0] == "v";
      auto& points = vertex ? mesh.vertices : mesh.normals;
      mesh.lines.push_back({vertex ? ObjMesh::Line::Kind::kVertex : ObjMesh::Line::Kind::kNormal,
                            std::string(line.substr(rest)), points.size()});
      points.push_back(p);
      continue;
    }
    if (words.size() < 4) throw Error(where + ": a face needs at least 3 vertices");
    std::vector<int> face;
    for (size_t w = 1; w < words.size(); ++w) {
      const std::string_view item = words[w].substr(0, words[w].find('/'));
      const long long index = parse_index(item, where);
      const long long resolved =
          index < 0 ? static_cast<long long>(mesh.vertices.size()) + index : index - 1;
      if (resolved < 0) throw Error(where + ": face index " + std::to_string(index) +
                                    " is before the first vertex");
      face.push_back(static_cast<int>(std::min<long long>(resolved, 1LL << 30)));
    }
    mesh.faces.push_back(face);
    mesh.lines.push_back({ObjMesh::Line::Kind::kVerbatim, std::string(line), 0});
  }
  if (mesh.vertices.empty()) throw Error(std::string(source) + ": no vertices");
  for (const auto& face : mesh.faces) {
    for (int v : face) {
      if (static_cast<size_t>(v) >= mesh.vertices.size()) {
        throw Error(std::string(source) + ": face index " + std::to_string(v + 1) + " of " +
                    std::to_string(mesh.vertices.size()) + " vertices");
      }
    }
  }
  return mesh;
}

ObjMesh read_obj(const std::string& path) {
  return parse_obj(json_io::read_text_file(path), path);
}

std::string format_obj(const ObjMesh& mesh) {
  std::string out;
  char buf[96];
  for (const ObjMesh::Line& line : mesh.lines) {
    if (line.kind == ObjMesh::Line::Kind::kVerbatim) {
      out += line.text;
    } else {
      const bool vertex = line.kind == ObjMesh::Line::Kind::kVertex;
      const Vec3& p = (vertex ? mesh.vertices : mesh.normals).at(line.index);
      std::snprintf(buf, sizeof(buf), "%s %.9g %.9g %.9g", vertex ? "v" : "vn", p[0], p[1], p[2]);
      out += buf;
      out += line.text;
    }
    out += '\n';
  }
  return out;
}

void write_obj(const ObjMesh& mesh, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error("cannot write " + path);
  out << format_obj(mesh);
  out.flush();
  if (!out) throw Error("cannot write " + path);
}

Vec3 Similarity::apply(const Vec3& p) const {
  Vec3 out{};
  for (size_t r = 0; r < 3; ++r) {
    out[r] = scale * (rotation[r][0] * p[0] + rotation[r][1] * p[1] + rotation[r][2] * p[2]) +
             translation[r];
  }
  return out;
}

std::string_view align_method_name(AlignMethod method) {
  switch (method) {
    case AlignMethod::kTranslation: return "translation";
    case AlignMethod::kLeastTurn: return "least_turn";
    case AlignMethod::kLeastSquares: return "least_squares";
  }
  return "unknown";
}

Alignment align_to_anchors(std::span<const Vec3> mesh_points, std::span<const Vec3> anchors,
                           bool with_scale) {
  if (anchors.empty()) throw Error("no anchors to align to");
  if (mesh_points.size() != anchors.size()) {
    throw Error("the mesh has " + std::to_string(mesh_points.size()) + " joints for " +
                std::to_string(anchors.size()) + " anchors");
  }
  const Eigen::Index n = static_cast<Eigen::Index>(anchors.size());
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    src.col(i) = to_eigen(mesh_points[static_cast<size_t>(i)]);
    dst.col(i) = to_eigen(anchors[static_cast<size_t>(i)]);
  }
  if (!src.allFinite() || !dst.allFinite()) throw Error("an anchor or mesh joint is not finite");
  if (with_scale && n < 3) {
    throw Error("a scale needs at least 3 anchors: with " + std::to_string(n) +
                " it is the ratio of one distance, which one noisy anchor sets");
  }

  const Eigen::Vector3d src_mean = src.rowwise().mean();
  const Eigen::Vector3d dst_mean = dst.rowwise().mean();
  const Eigen::Matrix3Xd src_c = src.colwise() - src_mean;
  const Eigen::Matrix3Xd dst_c = dst.colwise() - dst_mean;
  Alignment a;
  a.conditioning.condition_number = kNaN;
  a.conditioning.roll_deg_per_cm = kNaN;
  if (n == 1) {
    a.method = AlignMethod::kTranslation;
    a.transform = from_eigen(Eigen::Matrix3d::Identity(), dst_mean - src_mean, 1.0);
  } else {
    const Eigen::JacobiSVD<Eigen::Matrix3Xd> src_svd(src_c, Eigen::ComputeFullU);
    const Eigen::JacobiSVD<Eigen::Matrix3Xd> dst_svd(dst_c, Eigen::ComputeFullU);
    const Eigen::VectorXd sv = src_svd.singularValues();  // min(3, n) values
    const Eigen::VectorXd dv = dst_svd.singularValues();
    if (sv(0) < kCoincidentMetres || dv(0) < kCoincidentMetres) {
      throw Error("the anchors (or their mesh joints) all lie at one point");
    }
    AlignConditioning& c = a.conditioning;
    c.anchor_singular_values = padded(dv);
    c.mesh_singular_values = padded(sv);
    if (n >= 3) {
      // The roll about the principal axis is fixed only by the spread across it.
      const double across = std::min(sv(1), dv(1));
      c.condition_number = std::max(sv(1) > 0 ? sv(0) / sv(1) : HUGE_VAL, dv(1) > 0 ? dv(0) / dv(1) : HUGE_VAL);
      c.roll_deg_per_cm = across > 0 ? 0.01 / across * 180 / kPi : HUGE_VAL;
      const std::string how = "the anchors (or their mesh joints) lie " +
                              std::string(c.condition_number >= kCollinear ? "on" : "near") +
                              " one line (condition number " +
                              (std::isfinite(c.condition_number) ? format_number("%.3g", c.condition_number) : "infinite") +
                              ")";
      if (c.condition_number >= kCollinear) {
        a.warnings.push_back(how + ": the roll about it is not observable, so the least-turn rotation is used, "
                                   "as for 2 anchors; add an anchor off the line");
      } else if (c.condition_number >= kIllConditioned) {
        a.warnings.push_back(how + ": the roll about it is poorly fixed, 1 cm of anchor error turns the mesh by "
                                   "about " + format_number("%.0f", c.roll_deg_per_cm) +
                             " degrees; add an anchor off the line");
      }
    }
    const double scale = with_scale ? dst_c.norm() / src_c.norm() : 1.0;
    if (n == 2 || c.condition_number >= kCollinear) {
      // The line's direction, oriented from the first anchor to the last for both sets.
      Eigen::Vector3d from = src_svd.matrixU().col(0);
      Eigen::Vector3d to = dst_svd.matrixU().col(0);
      if (from.dot(src.col(n - 1) - src.col(0)) < 0) from = -from;
      if (to.dot(dst.col(n - 1) - dst.col(0)) < 0) to = -to;
      a.method = AlignMethod::kLeastTurn;
      a.transform = least_turn(from, to, src_mean, dst_mean, scale);
    } else {
      const Eigen::Matrix4d t = Eigen::umeyama(src, dst, with_scale);
      const Eigen::Matrix3d sr = t.topLeftCorner<3, 3>();
      const double s = with_scale ? sr.col(0).norm() : 1.0;
      a.method = AlignMethod::kLeastSquares;
      a.transform = from_eigen(sr / s, t.topRightCorner<3, 1>(), s);
    }
  }
  for (size_t i = 0; i < anchors.size(); ++i) {
    const Vec3 moved = a.transform.apply(mesh_points[i]);
    a.residuals.push_back((to_eigen(moved) - to_eigen(anchors[i])).norm());
  }
  return a;
}

ObjMesh transform_mesh(const ObjMesh& mesh, const Similarity& transform) {
  ObjMesh out = mesh;
  for (Vec3& v : out.vertices) v = transform.apply(v);
  Similarity rotation_only = transform;
  rotation_only.translation = {0, 0, 0};
  rotation_only.scale = 1;
  for (Vec3& n : out.normals) n = rotation_only.apply(n);
  return out;
}

namespace {

std::map<int, Vec3> joints_by_name(const nlohmann::json& object, const std::string& where,
                                   bool skip_null) {
  std::map<int, Vec3> joints;
  for (const auto& [name, value] : object.items()) {
    int joint = 0;
    try {
      joint = joint_index(name);
    } catch (const Error& e) {
      throw Error(where + ": " + e.what());
    }
    if (skip_null && value.is_null()) continue;
    joints[joint] = json_io::point<3>(value, where + ": " + name);
  }
  return joints;
}

}  // namespace

std::map<int, Vec3> read_mesh_joints(const std::string& path) {
  const nlohmann::json doc = json_io::parse(json_io::read_text_file(path), path);
  if (doc.is_array()) {
    if (doc.size() < static_cast<size_t>(kJointCount)) {
      throw Error(path + ": an array of mesh joints needs at least 22 points in SMPL order");
    }
    std::map<int, Vec3> joints;
    for (int j = 0; j < kJointCount; ++j) {
      joints[j] = json_io::point<3>(doc[static_cast<size_t>(j)],
                                    path + ": joint " + std::string(kJointNames[size_t(j)]));
    }
    return joints;
  }
  if (!doc.is_object()) throw Error(path + ": mesh joints must be an object or an array");
  if (doc.contains("joints")) {
    if (!doc["joints"].is_object()) throw Error(path + ": \"joints\" is not an object");
    return joints_by_name(doc["joints"], path, false);
  }
  return joints_by_name(doc, path, false);
}

std::map<int, Vec3> read_anchor_joints(const std::string& path) {
  const nlohmann::json doc = json_io::parse(json_io::read_text_file(path), path);
  if (!doc.is_object()) throw Error(path + ": anchors must be a JSON object");
  if (doc.contains("keypoints_3d")) {
    if (!doc["keypoints_3d"].is_object()) {
      throw Error(path + ": \"keypoints_3d\" is not an object");
    }
    return joints_by_name(doc["keypoints_3d"], path, true);
  }
  return joints_by_name(doc, path, false);
}

}  // namespace taihri
