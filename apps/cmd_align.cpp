// `taihri align`: moves a root-relative body mesh into the camera frame by aligning its joints to
// TAIHRI's predicted anchors (taihri/mesh_align.h), and reports the residual at each anchor.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/command.h"
#include "apps/flags.h"
#include "taihri/error.h"
#include "taihri/keypoints.h"
#include "taihri/mesh_align.h"

namespace {

const taihri::app::CommandSpec kAlignSpec{
    "--mesh body.obj --mesh-joints joints.json --anchors result.json --out aligned.obj [--joints LIST] [--scale]",
    {
        {"mesh", "FILE", "the root-relative body mesh (OBJ, metres)"},
        {"mesh-joints", "FILE", "its joints: {name: [x, y, z]} or 22+ points in SMPL order (metres)"},
        {"anchors", "FILE", "a taihri run result (its keypoints_3d) or {name: [x, y, z]}, camera frame, metres"},
        {"joints", "LIST", "the anchors to use, comma-separated (default: every joint both files have)"},
        {"scale", "", "also fit a uniform scale (3 or more anchors; default: rigid)"},
        {"out", "FILE", "write the aligned mesh there (OBJ)"},
    },
    {},
    0,
    "1 anchor: translation; 2: plus the least-turn rotation; 3+: least-squares rigid fit. The report (JSON on\n"
    "standard output) gives the transform and the residual at each anchor in millimetres.\n"};

}  // namespace

TAIHRI_COMMAND(align, kUser, "move a root-relative mesh into the camera frame onto predicted anchors", kAlignSpec) {
  const std::string out_path = flags.require("out");
  const taihri::ObjMesh mesh = taihri::read_obj(flags.require("mesh"));
  const auto mesh_joints = taihri::read_mesh_joints(flags.require("mesh-joints"));
  const auto anchors = taihri::read_anchor_joints(flags.require("anchors"));

  std::vector<int> joints;
  if (auto list = flags.get("joints")) {
    joints = taihri::parse_joint_list(*list);
    for (int j : joints) {
      const std::string name(taihri::kJointNames[static_cast<size_t>(j)]);
      if (!anchors.count(j)) throw taihri::Error("the anchors have no visible " + name);
      if (!mesh_joints.count(j)) throw taihri::Error("the mesh joints have no " + name);
    }
  } else {
    for (const auto& [j, p] : anchors) {
      if (mesh_joints.count(j)) joints.push_back(j);
    }
    if (joints.empty()) throw taihri::Error("the anchors and mesh joints share no joint");
  }
  std::vector<taihri::Vec3> from, to;
  for (int j : joints) {
    from.push_back(mesh_joints.at(j));
    to.push_back(anchors.at(j));
  }
  const taihri::Alignment alignment = taihri::align_to_anchors(from, to, flags.has("scale"));
  taihri::write_obj(taihri::transform_mesh(mesh, alignment.transform), out_path);

  nlohmann::ordered_json report;
  report["method"] = taihri::align_method_name(alignment.method);
  report["scale"] = alignment.transform.scale;
  report["rotation"] = alignment.transform.rotation;
  report["translation"] = alignment.transform.translation;
  nlohmann::ordered_json residuals = nlohmann::ordered_json::object();
  for (size_t i = 0; i < joints.size(); ++i) {
    residuals[std::string(taihri::kJointNames[static_cast<size_t>(joints[i])])] =
        alignment.residuals[i] * 1000.0;
  }
  report["residual_mm"] = std::move(residuals);
  const taihri::AlignConditioning& c = alignment.conditioning;
  const auto finite_or_null = [](double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(); };
  report["conditioning"] = {{"anchor_singular_values_m", c.anchor_singular_values},
                            {"mesh_singular_values_m", c.mesh_singular_values},
                            {"condition_number", finite_or_null(c.condition_number)},
                            {"roll_deg_per_cm", finite_or_null(c.roll_deg_per_cm)}};
  report["warnings"] = alignment.warnings;
  report["out"] = out_path;
  for (const std::string& warning : alignment.warnings) std::fprintf(stderr, "taihri align: warning: %s\n", warning.c_str());
  std::puts(report.dump(2).c_str());
  return 0;
}
