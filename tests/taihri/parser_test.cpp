// The TAIHRI answer parser against the formats of spec/taihri.md §4, malformed answers, and the
// joint list / prompt helpers.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "taihri/error.h"
#include "taihri/geometry.h"
#include "taihri/keypoints.h"

namespace taihri {
namespace {

bool has_problem(const ParsedAnswer& a, const std::string& fragment) {
  return std::any_of(a.problems.begin(), a.problems.end(),
                     [&](const Problem& p) { return p.message.find(fragment) != std::string::npos; });
}

TEST(Joints, NamesAndIndexes) {
  EXPECT_EQ(kJointNames[0], "pelvis");
  EXPECT_EQ(kJointNames[9], "spine3");
  EXPECT_EQ(kJointNames[21], "right_wrist");
  EXPECT_EQ(joint_index("left_shoulder"), 16);
  EXPECT_EQ(find_joint("left_hand"), std::nullopt);
  EXPECT_THROW(joint_index("left_hand"), Error);
}

TEST(Joints, ParsesJointLists) {
  EXPECT_EQ(parse_joint_list("left_shoulder,left_elbow, left_wrist"),
            (std::vector<int>{16, 18, 20}));
  EXPECT_THROW(parse_joint_list(""), Error);
  EXPECT_THROW(parse_joint_list("head,,neck"), Error);
  EXPECT_THROW(parse_joint_list("head,nose"), Error);
  EXPECT_THROW(parse_joint_list("head,head"), Error);
}

TEST(Joints, BuildsAndReadsTheKeypointPrompt) {
  const std::vector<int> joints = {16, 18, 20};
  const std::string prompt = keypoint_prompt(joints);
  EXPECT_EQ(prompt,
            "Can you provide the 2D and 3D coordinates of the following keypoints of the person: "
            "left_shoulder, left_elbow, left_wrist?");
  EXPECT_EQ(joints_from_prompt(prompt), joints);
  EXPECT_EQ(joints_from_prompt("  " + prompt + "\n"), joints);
  EXPECT_EQ(joints_from_prompt("Give the person a big hug."), std::nullopt);
  EXPECT_THROW(joints_from_prompt(
                   "Can you provide the 2D and 3D coordinates of the following keypoints of the "
                   "person: left_shoulder, left_hand?"),
               Error);
  EXPECT_THROW(keypoint_prompt({}), Error);
  const std::vector<int> bad = {22};
  EXPECT_THROW(keypoint_prompt(bad), Error);
}

TEST(Parser, CanonicalAnswerWithBox) {
  const ParsedAnswer a = parse_answer(
      "<|box_start|><12><34><560><780><|box_end|> <|kpt2d_start|> <|right_wrist|> <261>, <580> "
      "<|right_elbow|> <300>, <500> <|kpt2d_end|> <|kpt3d_start|> <|right_wrist|> <510>, <620>, "
      "<140> <|right_elbow|> <520>, <600>, <150> <|kpt3d_end|><|im_end|>");
  EXPECT_TRUE(a.problems.empty()) << a.problems.front().message;
  ASSERT_TRUE(a.box_bins);
  EXPECT_EQ(*a.box_bins, (std::array<int, 4>{12, 34, 560, 780}));
  ASSERT_EQ(a.joints.size(), 2u);
  EXPECT_EQ(a.joints[0].joint, 21);
  EXPECT_EQ(a.joints[0].bins_2d, (std::array<int, 2>{261, 580}));
  EXPECT_EQ(a.joints[0].bins_3d, (std::array<int, 3>{510, 620, 140}));
  EXPECT_EQ(a.joints[1].joint, 19);
  EXPECT_EQ(a.joints[1].bins_3d, (std::array<int, 3>{520, 600, 150}));
}

TEST(Parser, NoCommasAngleNamesAndAnyWhitespace) {
  const ParsedAnswer a = parse_answer(
      "<|kpt2d_start|><left_wrist><0><999>\n\t<|head|>  <5>,<6><|kpt2d_end|>\n"
      "<|kpt3d_start|>\n<left_wrist> <1> <2> <3>\r\n<head><4>,<5>,<6>\n<|kpt3d_end|>");
  EXPECT_TRUE(a.problems.empty()) << a.problems.front().message;
  EXPECT_FALSE(a.box_bins);
  ASSERT_EQ(a.joints.size(), 2u);
  EXPECT_EQ(a.joints[0].joint, 20);
  EXPECT_EQ(a.joints[0].bins_2d, (std::array<int, 2>{0, 999}));
  EXPECT_EQ(a.joints[0].bins_3d, (std::array<int, 3>{1, 2, 3}));
  EXPECT_EQ(a.joints[1].joint, 15);
  EXPECT_EQ(a.joints[1].bins_2d, (std::array<int, 2>{5, 6}));
  EXPECT_EQ(a.joints[1].bins_3d, (std::array<int, 3>{4, 5, 6}));
}

TEST(Parser, MalformedEntriesAreNotVisible) {
  const ParsedAnswer a = parse_answer(
      "<|kpt2d_start|> <|head|> <1>, <2>, <3> <|neck|> <4> <|pelvis|> <5>, <1000> "
      "<|spine1|> <7> oops <8> <|spine2|> <9>, <10> <|kpt2d_end|> <|kpt3d_start|> "
      "<|head|> <1>, <2>, <3> <|neck|> <4>, <5> <|pelvis|> <1>, <2>, <3> <|spine1|> <1>, <2>, <3> "
      "<|spine2|> <1>, <2>, <3>, <4> <|kpt3d_end|>");
  ASSERT_EQ(a.joints.size(), 5u);
  EXPECT_FALSE(a.joints[0].bins_2d);  // head: 3 bins in 2D
  EXPECT_TRUE(a.joints[0].bins_3d);
  EXPECT_FALSE(a.joints[1].bins_2d);  // neck: 1 bin in 2D
  EXPECT_FALSE(a.joints[1].bins_3d);  // and 2 in 3D
  EXPECT_FALSE(a.joints[2].bins_2d);  // pelvis: bin 1000
  EXPECT_TRUE(a.joints[2].bins_3d);
  EXPECT_FALSE(a.joints[3].bins_2d);  // spine1: stray text
  EXPECT_TRUE(a.joints[3].bins_3d);
  EXPECT_TRUE(a.joints[4].bins_2d);
  EXPECT_FALSE(a.joints[4].bins_3d);  // spine2: 4 bins in 3D
  EXPECT_TRUE(has_problem(a, "head: malformed 2D entry (3 of 2 bins)"));
  EXPECT_TRUE(has_problem(a, "neck: malformed 3D entry (2 of 3 bins)"));
  EXPECT_TRUE(has_problem(a, "above 999"));
  EXPECT_TRUE(has_problem(a, "'oops'"));
}

TEST(Parser, JointsInOneSectionUnknownAndRepeatedNames) {
  const ParsedAnswer a = parse_answer(
      "<|kpt2d_start|> <|head|> <1>, <2> <|nose|> <3>, <4> <|neck|> <5>, <6> <|head|> <7>, <8> "
      "<|kpt2d_end|> <|kpt3d_start|> <|head|> <1>, <2>, <3> <|left_hip|> <4>, <5>, <6> "
      "<|kpt3d_end|>");
  ASSERT_EQ(a.joints.size(), 3u);
  EXPECT_EQ(a.joints[0].bins_2d, (std::array<int, 2>{1, 2}));  // first head kept
  EXPECT_EQ(a.joints[1].joint, 12);
  EXPECT_TRUE(a.joints[1].bins_2d);
  EXPECT_FALSE(a.joints[1].bins_3d);
  EXPECT_EQ(a.joints[2].joint, 1);
  EXPECT_FALSE(a.joints[2].bins_2d);
  EXPECT_TRUE(a.joints[2].bins_3d);
  EXPECT_TRUE(has_problem(a, "unknown joint '<|nose|>'"));
  EXPECT_TRUE(has_problem(a, "head repeated in the 2D section"));
  EXPECT_TRUE(has_problem(a, "neck is in the 2D section only"));
  EXPECT_TRUE(has_problem(a, "left_hip is in the 3D section only"));
}

TEST(Parser, TruncatedAndEmptyAnswers) {
  const ParsedAnswer cut = parse_answer(
      "<|box_start|><1><2><3><|kpt2d_start|> <|head|> <1>, <2> <|neck|> <3>");
  EXPECT_FALSE(cut.box_bins);
  ASSERT_EQ(cut.joints.size(), 2u);
  EXPECT_TRUE(cut.joints[0].bins_2d);
  EXPECT_FALSE(cut.joints[1].bins_2d);
  EXPECT_TRUE(has_problem(cut, "malformed box"));
  EXPECT_TRUE(has_problem(cut, "2D section not closed"));
  EXPECT_TRUE(has_problem(cut, "no 3D section"));

  const ParsedAnswer empty = parse_answer("");
  EXPECT_TRUE(empty.joints.empty());
  EXPECT_TRUE(has_problem(empty, "no 2D section"));
  const ParsedAnswer prose = parse_answer("I cannot see a person. <3> <|head|>");
  EXPECT_TRUE(prose.joints.empty());
  EXPECT_TRUE(has_problem(prose, "outside the sections"));
}

TEST(Parser, NeverThrowsOnArbitraryText) {
  const std::vector<std::string> pieces = {
      "<|kpt2d_start|>", "<|kpt2d_end|>", "<|kpt3d_start|>", "<|kpt3d_end|>", "<|box_start|>",
      "<|box_end|>",     "<|head|>",      "<neck>",          "<12>",          "<999>",
      "<1000>",          "<99999999999999999999>",           ",",             " ",
      "<",               ">",             "|",               "<||>",          "<|im_end|>",
      "\xff",            "x"};
  std::mt19937 rng(7);
  for (int trial = 0; trial < 2000; ++trial) {
    std::string text;
    const int n = int(rng() % 30);
    for (int i = 0; i < n; ++i) text += pieces[rng() % pieces.size()];
    const ParsedAnswer a = parse_answer(text);
    for (const ParsedJoint& j : a.joints) {
      for (int b : j.bins_2d.value_or(std::array<int, 2>{0, 0})) EXPECT_TRUE(b >= 0 && b <= 999);
      for (int b : j.bins_3d.value_or(std::array<int, 3>{0, 0, 0})) EXPECT_TRUE(b >= 0 && b <= 999);
    }
  }
}

TEST(Decode, RequestedJointsFirstAndMissingReported) {
  const InputGeometry g = plan_input_geometry(1000, 1000, {1000, 1000, 500, 500}, {});
  const std::vector<int> requested = {15, 21};
  const KeypointResult r = decode_text(
      "<|box_start|><0><0><999><999><|box_end|><|kpt2d_start|><|left_wrist|><0>,<999>"
      "<|right_wrist|><999>,<0><|kpt2d_end|><|kpt3d_start|><|left_wrist|><0>,<0>,<0>"
      "<|right_wrist|><999>,<999>,<999><|kpt3d_end|>",
      g, InteractionVolume{}, requested);
  ASSERT_TRUE(r.box);
  EXPECT_DOUBLE_EQ(r.box->x1, 1000.0);
  ASSERT_EQ(r.keypoints_2d.size(), 3u);
  EXPECT_EQ(r.keypoints_2d[0].name, "head");
  EXPECT_FALSE(r.keypoints_2d[0].visible);
  EXPECT_FALSE(r.keypoints_3d[0].visible);
  EXPECT_EQ(r.keypoints_2d[1].name, "right_wrist");
  EXPECT_TRUE(r.keypoints_2d[1].visible);
  EXPECT_DOUBLE_EQ(r.keypoints_2d[1].u, 1000.0);
  EXPECT_DOUBLE_EQ(r.keypoints_2d[1].v, 0.0);
  EXPECT_DOUBLE_EQ(r.keypoints_3d[1].z, 4.0);
  EXPECT_EQ(r.keypoints_3d[2].name, "left_wrist");
  EXPECT_DOUBLE_EQ(r.keypoints_3d[2].x, -2.5);
  // Then both joints' border and frame codes (tests/taihri/confidence_test.cpp).
  ASSERT_EQ(r.problems.size(), 5u);
  EXPECT_EQ(r.problems[0].code, "missing_joint");
  EXPECT_EQ(r.problems[0].joint, "head");
  EXPECT_EQ(r.problems[0].message, "head was requested but is not in the answer");
  EXPECT_EQ(r.problems[1].code, "at_border");
  EXPECT_EQ(r.problems[1].joint, "right_wrist");
}

}  // namespace
}  // namespace taihri
