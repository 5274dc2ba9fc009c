// Mesh alignment recovers known transforms exactly from noise-free anchors; OBJ reading and
// writing keeps what it does not transform.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include <Eigen/Geometry>

#include "taihri/error.h"
#include "taihri/mesh_align.h"

namespace taihri {
namespace {

Eigen::Matrix3d rotation_of(const Similarity& s) {
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r(i, j) = s.rotation[i][j];
  }
  return r;
}

Vec3 moved(const Eigen::Matrix3d& r, const Eigen::Vector3d& t, double scale, const Vec3& p) {
  const Eigen::Vector3d q = scale * r * Eigen::Vector3d(p[0], p[1], p[2]) + t;
  return {q(0), q(1), q(2)};
}

const std::vector<Vec3> kArm = {{0.2, -0.3, 0.05}, {0.45, -0.1, 0.1}, {0.6, 0.12, 0.0},
                                {0.1, 0.2, -0.1}};

TEST(MeshAlign, OneAnchorTranslates) {
  const std::vector<Vec3> from = {{0.1, 0.2, 0.3}};
  const std::vector<Vec3> to = {{-0.4, 0.5, 2.3}};
  const Alignment a = align_to_anchors(from, to, false);
  EXPECT_EQ(a.method, AlignMethod::kTranslation);
  EXPECT_NEAR(a.transform.translation[0], -0.5, 1e-15);
  EXPECT_NEAR(a.transform.translation[2], 2.0, 1e-15);
  EXPECT_TRUE(rotation_of(a.transform).isIdentity(0));
  EXPECT_LT(a.residuals[0], 1e-15);
  EXPECT_THROW(align_to_anchors(from, to, true), Error);
}

TEST(MeshAlign, TwoAnchorsUseTheLeastTurn) {
  // The true rotation turns about an axis perpendicular to the anchor direction, so it is the
  // least-turn one and must be recovered exactly.
  const std::vector<Vec3> from = {{0, 0, 0}, {0.3, 0, 0}};
  const Eigen::Matrix3d truth = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d t(0.2, -0.1, 1.8);
  const std::vector<Vec3> to = {moved(truth, t, 1, from[0]), moved(truth, t, 1, from[1])};
  const Alignment a = align_to_anchors(from, to, false);
  EXPECT_EQ(a.method, AlignMethod::kLeastTurn);
  EXPECT_TRUE(rotation_of(a.transform).isApprox(truth, 1e-12));
  for (double r : a.residuals) EXPECT_LT(r, 1e-12);

  // Any rigid motion: the anchors are met exactly and the rotation is the least turn (its axis
  // is perpendicular to both directions).
  const Eigen::Matrix3d general =
      Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  const std::vector<Vec3> from2 = {kArm[0], kArm[1]};
  const std::vector<Vec3> to2 = {moved(general, t, 1, kArm[0]), moved(general, t, 1, kArm[1])};
  const Alignment b = align_to_anchors(from2, to2, false);
  for (double r : b.residuals) EXPECT_LT(r, 1e-12);
  const Eigen::AngleAxisd turn(rotation_of(b.transform));
  const Eigen::Vector3d d_from = Eigen::Vector3d(kArm[1][0] - kArm[0][0], kArm[1][1] - kArm[0][1],
                                                 kArm[1][2] - kArm[0][2]);
  EXPECT_NEAR(turn.axis().dot(d_from.normalized()), 0.0, 1e-12);
  EXPECT_NEAR(turn.angle(), std::acos(d_from.normalized().dot(general * d_from.normalized())),
              1e-12);

  // A scale from one distance is refused; without it, the residual of a 1.25x larger target is
  // split evenly.
  const std::vector<Vec3> to3 = {moved(truth, t, 1.25, from[0]), moved(truth, t, 1.25, from[1])};
  EXPECT_THROW(align_to_anchors(from, to3, true), Error);
  const Alignment rigid = align_to_anchors(from, to3, false);
  EXPECT_NEAR(rigid.residuals[0], 0.3 * 0.25 / 2, 1e-12);
  EXPECT_NEAR(rigid.residuals[1], 0.3 * 0.25 / 2, 1e-12);
}

TEST(MeshAlign, ThreeOrMoreAnchorsRecoverTheRigidMotion) {
  const Eigen::Matrix3d truth =
      Eigen::AngleAxisd(2.5, Eigen::Vector3d(-0.2, 0.9, 0.4).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(-0.3, 0.25, 2.2);
  for (size_t n : {3u, 4u}) {
    std::vector<Vec3> from(kArm.begin(), kArm.begin() + long(n)), to;
    for (const Vec3& p : from) to.push_back(moved(truth, t, 1, p));
    const Alignment a = align_to_anchors(from, to, false);
    EXPECT_EQ(a.method, AlignMethod::kLeastSquares);
    EXPECT_TRUE(rotation_of(a.transform).isApprox(truth, 1e-10)) << n;
    EXPECT_NEAR(a.transform.translation[0], t(0), 1e-10);
    EXPECT_NEAR(a.transform.translation[1], t(1), 1e-10);
    EXPECT_NEAR(a.transform.translation[2], t(2), 1e-10);
    EXPECT_DOUBLE_EQ(a.transform.scale, 1.0);
    for (double r : a.residuals) EXPECT_LT(r, 1e-10);

    std::vector<Vec3> to_scaled;
    for (const Vec3& p : from) to_scaled.push_back(moved(truth, t, 0.8, p));
    const Alignment s = align_to_anchors(from, to_scaled, true);
    EXPECT_NEAR(s.transform.scale, 0.8, 1e-10);
    EXPECT_TRUE(rotation_of(s.transform).isApprox(truth, 1e-10));
    for (double r : s.residuals) EXPECT_LT(r, 1e-10);
  }
}

TEST(MeshAlign, CollinearAnchorsFallBackToTheLeastTurn) {
  const std::vector<Vec3> from = {{0, 0, 0}, {0.1, 0.1, 0}, {0.3, 0.3, 0}};
  const Eigen::Matrix3d truth = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  std::vector<Vec3> to;
  for (const Vec3& p : from) to.push_back(moved(truth, Eigen::Vector3d(1, 2, 3), 1, p));
  const Alignment a = align_to_anchors(from, to, false);
  EXPECT_EQ(a.method, AlignMethod::kLeastTurn);
  EXPECT_TRUE(rotation_of(a.transform).isApprox(truth, 1e-10));
  for (double r : a.residuals) EXPECT_LT(r, 1e-10);
}

double angle_between(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180 / M_PI;
}

TEST(MeshAlign, ReportsTheConditioningOfTheAnchors) {
  const Eigen::Matrix3d truth = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d t(0.1, 0.2, 2.5);
  std::vector<Vec3> to;
  for (const Vec3& p : kArm) to.push_back(moved(truth, t, 1, p));
  const Alignment good = align_to_anchors(kArm, to, false);
  EXPECT_TRUE(good.warnings.empty());
  const AlignConditioning& c = good.conditioning;
  EXPECT_LT(c.condition_number, kIllConditioned);
  EXPECT_NEAR(c.condition_number, c.mesh_singular_values[0] / c.mesh_singular_values[1], 1e-9);
  // A rigid motion keeps the spread: the two sets' singular values agree.
  for (size_t i = 0; i < 3; ++i) EXPECT_NEAR(c.anchor_singular_values[i], c.mesh_singular_values[i], 1e-12);
  EXPECT_GE(c.mesh_singular_values[0], c.mesh_singular_values[1]);
  EXPECT_NEAR(c.roll_deg_per_cm, 0.01 / c.mesh_singular_values[1] * 180 / M_PI, 1e-9);
  const std::vector<Vec3> two_from = {kArm[0], kArm[1]}, two_to = {to[0], to[1]};
  const Alignment two = align_to_anchors(two_from, two_to, false);
  EXPECT_TRUE(std::isnan(two.conditioning.condition_number));
  EXPECT_TRUE(two.warnings.empty());
}

// Three anchors 2 mm off one line and a 4 mm error across it: a least-squares fit would roll the
// mesh by tens of degrees, so the least-turn rule is used and said.
TEST(MeshAlign, NearlyCollinearAnchorsWarnAndKeepTheRollSmall) {
  const std::vector<Vec3> from = {{0, 0, 0}, {0.3, 0.002, 0}, {0.6, 0, 0}};
  const Eigen::Matrix3d truth = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d t(0.1, 0.2, 2.5);
  std::vector<Vec3> to;
  for (const Vec3& p : from) to.push_back(moved(truth, t, 1, p));
  to[1][2] += 0.004;
  const Alignment a = align_to_anchors(from, to, false);
  EXPECT_EQ(a.method, AlignMethod::kLeastTurn);
  EXPECT_GE(a.conditioning.condition_number, kCollinear);
  ASSERT_EQ(a.warnings.size(), 1u);
  EXPECT_NE(a.warnings[0].find("on one line"), std::string::npos) << a.warnings[0];
  EXPECT_LT(angle_between(rotation_of(a.transform), truth), 1.0);

  // 2 cm off the line: still a least-squares fit, with a warning that gives the roll's
  // sensitivity.
  const std::vector<Vec3> near = {{0, 0, 0}, {0.3, 0.02, 0}, {0.6, 0, 0}};
  std::vector<Vec3> near_to;
  for (const Vec3& p : near) near_to.push_back(moved(truth, t, 1, p));
  const Alignment b = align_to_anchors(near, near_to, false);
  EXPECT_EQ(b.method, AlignMethod::kLeastSquares);
  EXPECT_GE(b.conditioning.condition_number, kIllConditioned);
  EXPECT_LT(b.conditioning.condition_number, kCollinear);
  ASSERT_EQ(b.warnings.size(), 1u);
  EXPECT_NE(b.warnings[0].find("poorly fixed"), std::string::npos) << b.warnings[0];
  EXPECT_GT(b.conditioning.roll_deg_per_cm, 10);
  EXPECT_LT(angle_between(rotation_of(b.transform), truth), 1e-6);
  // A scale needs 3 anchors; 3 or more may carry one.
  EXPECT_NO_THROW(align_to_anchors(near, near_to, true));
}

TEST(MeshAlign, RefusesDegenerateInput) {
  const std::vector<Vec3> two = {{0, 0, 0}, {0, 0, 0}};
  const std::vector<Vec3> apart = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_THROW(align_to_anchors(two, apart, false), Error);
  EXPECT_THROW(align_to_anchors(apart, two, false), Error);
  EXPECT_THROW(align_to_anchors({}, {}, false), Error);
  const std::vector<Vec3> one = {{0, 0, 0}};
  EXPECT_THROW(align_to_anchors(one, apart, false), Error);
  const std::vector<Vec3> nan = {{NAN, 0, 0}};
  EXPECT_THROW(align_to_anchors(nan, one, false), Error);
}

TEST(Obj, ReadsFacesOfEveryFormAndKeepsOtherLines) {
  const ObjMesh mesh = parse_obj(
      "# body\r\nmtllib body.mtl\nv 0 0 0\nv 1 0 0 0.5 0.6 0.7\nv 0 1 0\n"
      "vt 0.5 0.5\nvn 0 0 1\n\ng part\nf 1 2 3\nf 1/1 2/1 3/1\nf 1//1 2//1 3//1\nf -3/1/1 -2/1/1 -1/1/1\n",
      "body.obj");
  ASSERT_EQ(mesh.vertices.size(), 3u);
  ASSERT_EQ(mesh.normals.size(), 1u);
  ASSERT_EQ(mesh.faces.size(), 4u);
  for (const auto& f : mesh.faces) EXPECT_EQ(f, (std::vector<int>{0, 1, 2}));

  Similarity shift;
  shift.translation = {0, 0, 2};
  shift.rotation = {{{0, -1, 0}, {1, 0, 0}, {0, 0, 1}}};
  const std::string text = format_obj(transform_mesh(mesh, shift));
  EXPECT_NE(text.find("# body\n"), std::string::npos);
  EXPECT_NE(text.find("mtllib body.mtl\n"), std::string::npos);
  EXPECT_NE(text.find("v 0 1 2 0.5 0.6 0.7\n"), std::string::npos);
  EXPECT_NE(text.find("vt 0.5 0.5\n"), std::string::npos);
  EXPECT_NE(text.find("vn 0 0 1\n"), std::string::npos);
  EXPECT_NE(text.find("f -3/1/1 -2/1/1 -1/1/1\n"), std::string::npos);
  const ObjMesh again = parse_obj(text, "again.obj");
  EXPECT_EQ(again.vertices[1], (Vec3{0, 1, 2}));
  EXPECT_EQ(again.faces, mesh.faces);
}

TEST(Obj, RefusesMalformedMeshes) {
  EXPECT_THROW(parse_obj("", "e.obj"), Error);
  EXPECT_THROW(parse_obj("v 1 2\n", "e.obj"), Error);
  EXPECT_THROW(parse_obj("v 1 2 x\n", "e.obj"), Error);
  EXPECT_THROW(parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "e.obj"), Error);
  EXPECT_THROW(parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "e.obj"), Error);
  EXPECT_THROW(parse_obj("v 0 0 0\nf -2 -1 -1\n", "e.obj"), Error);
  EXPECT_THROW(parse_obj("v 0 0 0\nf 0 1 1\n", "e.obj"), Error);
  EXPECT_THROW(read_obj("/nonexistent/body.obj"), Error);
}

TEST(MeshJoints, ReadsObjectArrayAndResultForms) {
  const std::string path = ::testing::TempDir() + "mesh_joints.json";
  std::ofstream(path) << "{\"joints\": {\"right_wrist\": [0.1, 0.2, 0.3]}}";
  EXPECT_EQ(read_mesh_joints(path).at(21), (Vec3{0.1, 0.2, 0.3}));
  std::string array = "[";
  for (int j = 0; j < 24; ++j) {
    if (j) array += ",";
    array += "[";
    array += std::to_string(j);
    array += ",0,0]";
  }
  std::ofstream(path) << array << "]";
  const auto joints = read_mesh_joints(path);
  EXPECT_EQ(joints.size(), 22u);
  EXPECT_EQ(joints.at(21)[0], 21.0);
  std::ofstream(path) << "{\"keypoints_3d\": {\"head\": [0, 0, 2], \"neck\": null}}";
  const auto anchors = read_anchor_joints(path);
  EXPECT_EQ(anchors.size(), 1u);
  EXPECT_EQ(anchors.at(15), (Vec3{0, 0, 2}));
  std::ofstream(path) << "[[0, 0, 0]]";
  EXPECT_THROW(read_mesh_joints(path), Error);
  std::ofstream(path) << "{\"hand\": [0, 0, 0]}";
  EXPECT_THROW(read_mesh_joints(path), Error);
  std::ofstream(path) << "{\"head\": [0, 0, 0]";
  EXPECT_THROW(read_anchor_joints(path), Error);
}

}  // namespace
}  // namespace taihri
