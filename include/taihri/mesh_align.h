// Global human mesh recovery (spec/taihri.md §8): a root-relative body mesh is moved into the
// camera frame by the transform that aligns the mesh's own joints to TAIHRI's predicted anchor
// keypoints. 1 anchor: translation only. 2 anchors: translation plus the rotation that turns the
// mesh's anchor direction onto the predicted one by the smallest angle (the roll about that
// direction is unobservable, so none is added). 3 or more: least-squares rigid fit (Umeyama),
// optionally with a uniform scale; anchors on or near one line fall back to the 2-anchor rule
// along their common direction, as their roll is then set by noise alone.
#pragma once

#include <array>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace taihri {

using Vec3 = std::array<double, 3>;

// A Wavefront OBJ mesh. Lines other than `v` and `vn` are kept verbatim so texture coordinates,
// groups and materials survive; `v` and `vn` lines are rewritten from the arrays on output.
struct ObjMesh {
  std::vector<Vec3> vertices;
  std::vector<Vec3> normals;
  std::vector<std::vector<int>> faces;  // 0-based vertex indices
  struct Line {
    enum class Kind { kVerbatim, kVertex, kNormal } kind = Kind::kVerbatim;
    std::string text;  // the whole line (verbatim) or what follows the coordinates (v colours)
    size_t index = 0;  // into vertices or normals
  };
  std::vector<Line> lines;
};

// Reads `v x y z [w | r g b]`, `vn`, and `f` with `i`, `i/t`, `i//n`, `i/t/n` and negative
// (relative) indices; CRLF and blank lines are fine. Throws taihri::Error naming the line on a
// malformed number, a face index out of range, a face of fewer than 3 vertices, or no vertices.
ObjMesh parse_obj(std::string_view text, std::string_view source);
ObjMesh read_obj(const std::string& path);
std::string format_obj(const ObjMesh& mesh);
void write_obj(const ObjMesh& mesh, const std::string& path);

// p' = scale * R * p + t.
struct Similarity {
  std::array<Vec3, 3> rotation = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};  // rows
  Vec3 translation = {0, 0, 0};
  double scale = 1;

  Vec3 apply(const Vec3& p) const;
};

enum class AlignMethod { kTranslation, kLeastTurn, kLeastSquares };
std::string_view align_method_name(AlignMethod method);

// The condition number (largest over second-largest singular value of the centred points) above
// which 3 or more anchors are nearly collinear: the least-squares fit is used with a warning.
inline constexpr double kIllConditioned = 10;
// ... and above which they count as on one line: the least-turn rule is used, with a warning.
inline constexpr double kCollinear = 100;

// How well the anchors fix the rotation: the spread of each point set along its principal axes.
struct AlignConditioning {
  std::array<double, 3> anchor_singular_values{};  // of the centred anchors, metres, largest first
  std::array<double, 3> mesh_singular_values{};    // of the centred mesh joints
  // Largest over second-largest singular value, the larger of the two sets'; NaN for 1 or 2
  // anchors, whose roll about their line the fit never sets.
  double condition_number = 0;
  // About how far (degrees) an error of 1 cm in the anchors turns the mesh about their principal
  // axis: 0.01 m over the smaller second singular value, in radians; NaN for 1 or 2 anchors.
  double roll_deg_per_cm = 0;
};

struct Alignment {
  Similarity transform;
  AlignMethod method = AlignMethod::kTranslation;
  std::vector<double> residuals;  // |T(mesh joint) - anchor| per anchor, metres
  AlignConditioning conditioning;
  std::vector<std::string> warnings;  // one line each: a nearly collinear or collinear set
};

// Aligns mesh_points[i] to anchors[i]. Throws taihri::Error on no anchors, different counts,
// non-finite points, coincident anchors (2 or more at one place), or `with_scale` with fewer than
// 3 anchors (with 2 the scale is the ratio of one distance, which one noisy anchor sets).
Alignment align_to_anchors(std::span<const Vec3> mesh_points, std::span<const Vec3> anchors,
                           bool with_scale);

// Vertices by the transform, normals by its rotation.
ObjMesh transform_mesh(const ObjMesh& mesh, const Similarity& transform);

// The mesh's joints: {name: [x, y, z]}, {"joints": {name: [x, y, z]}} or an array of at least 22
// points in SMPL order (extra points, e.g. hand joints, ignored). Metres, mesh frame.
std::map<int, Vec3> read_mesh_joints(const std::string& path);
// The anchors: a result JSON's visible keypoints_3d, or a bare {name: [x, y, z]} object.
std::map<int, Vec3> read_anchor_joints(const std::string& path);

}  // namespace taihri
