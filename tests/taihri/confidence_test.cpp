// The confidence flags follow from the written bins, --min-confidence reports joints missing, and
// the calibration of `taihri eval` on a hand-made example.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "taihri/confidence.h"
#include "taihri/error.h"
#include "taihri/evaluation.h"
#include "taihri/geometry.h"
#include "taihri/result_json.h"

namespace taihri {
namespace {

// Whether `joint` has a problem with `code` (any code when empty) whose message contains `text`.
bool has_problem(const KeypointResult& r, const std::string& joint, const std::string& code = "",
                 const std::string& text = "") {
  for (const Problem& p : r.problems) {
    if (p.joint == joint && (code.empty() || p.code == code) && p.message.find(text) != std::string::npos) return true;
  }
  return false;
}

// A 1000x800 image at f = 1000 (scale 1, no crop): 2D bin N is N / 999 of the side.
TEST(ConfidenceFlags, FollowFromTheBins) {
  const InputGeometry g = plan_input_geometry(1000, 800, {1000, 1000, 500, 400}, {});
  // neck: inside, 3D (0, 0, 2) projects on the principal point. left_wrist: a 2D border bin.
  // right_wrist: 2D inside but 3D x = 2.5 m at z = 0.5 m projects 5,000 px right of centre.
  // head: 3D z bin 999, 2D inside.
  const KeypointResult r = decode_text(
      "<|kpt2d_start|> <|neck|> <500>, <500> <|left_wrist|> <0>, <300> <|right_wrist|> <600>, <600> "
      "<|head|> <400>, <100> <|kpt2d_end|> <|kpt3d_start|> <|neck|> <500>, <500>, <500> "
      "<|left_wrist|> <400>, <500>, <500> <|right_wrist|> <998>, <500>, <125> <|head|> <500>, <400>, <999> "
      "<|kpt3d_end|><|im_end|>",
      g, InteractionVolume{}, {});
  ASSERT_EQ(r.confidence.size(), 4u);
  EXPECT_FALSE(r.confidence[0].at_border);
  EXPECT_TRUE(r.confidence[0].in_frame);
  EXPECT_FALSE(r.confidence[0].has_distributions);
  EXPECT_TRUE(r.confidence[1].at_border);
  EXPECT_FALSE(r.confidence[1].in_frame);
  EXPECT_FALSE(r.confidence[2].at_border);
  EXPECT_FALSE(r.confidence[2].in_frame);
  EXPECT_TRUE(r.confidence[3].at_border);
  EXPECT_TRUE(r.confidence[3].in_frame);
  EXPECT_FALSE(has_problem(r, "neck"));
  EXPECT_TRUE(has_problem(r, "left_wrist", "at_border"));
  EXPECT_TRUE(has_problem(r, "left_wrist", "out_of_frame"));
  EXPECT_TRUE(has_problem(r, "right_wrist", "out_of_frame", "not inside the 1000x800 image"));
  EXPECT_FALSE(has_problem(r, "right_wrist", "at_border"));
  EXPECT_TRUE(has_problem(r, "head", "at_border"));
  EXPECT_FALSE(has_problem(r, "head", "out_of_frame"));
  // Without distributions the JSON has the flags and null spreads.
  const std::string json = result_to_json(r, g, ResultJsonOptions{});
  EXPECT_NE(json.find("\"at_border\": true"), std::string::npos);
  EXPECT_NE(json.find("\"mass_5\": null"), std::string::npos);
}

BinDistribution spread(int chosen, int low, int high) {
  BinDistribution d;
  d.chosen = chosen;
  d.probability.assign(1000, 0.0f);
  for (int b = low; b <= high; ++b) d.probability[size_t(b)] = 1.0f / float(high - low + 1);
  return d;
}

TEST(Confidence, SpreadsInOutputUnitsAndMinimumConfidence) {
  const InputGeometry g = plan_input_geometry(999, 999, {500, 500, 500, 500}, {});  // scale 2
  KeypointResult r = decode_text(
      "<|kpt2d_start|> <|neck|> <500>, <500> <|head|> <500>, <400> <|kpt2d_end|> <|kpt3d_start|> "
      "<|neck|> <500>, <500>, <500> <|head|> <500>, <400>, <500> <|kpt3d_end|><|im_end|>",
      g, InteractionVolume{}, {});
  // neck: +-1 bin uniform everywhere (std sqrt(2/3) bins, all mass within 5); head: x spread
  // over 0..999 (mass 11/1000).
  JointDistributions neck{std::array{spread(500, 499, 501), spread(500, 499, 501)},
                          std::array{spread(500, 499, 501), spread(500, 499, 501), spread(500, 499, 501)}};
  JointDistributions head{std::array{spread(500, 499, 501), spread(400, 399, 401)},
                          std::array{spread(500, 0, 999), spread(400, 399, 401), spread(500, 499, 501)}};
  const std::vector<JointDistributions> all = {neck, head};
  EXPECT_THROW(apply_distributions(r, std::span(all).first(1), g, InteractionVolume{}), Error);
  apply_distributions(r, all, g, InteractionVolume{});
  const double one = std::sqrt(2.0 / 3);
  // 2D: the 1998-px scaled image's bin is 2 scaled px, 1 original px; 3D: 5 / 999 m (x, y).
  EXPECT_NEAR(r.confidence[0].std_px[0], one * 1998.0 / 999 / 2, 1e-5);
  EXPECT_NEAR(r.confidence[0].std_m[1], one * 5.0 / 999, 1e-7);
  EXPECT_NEAR(r.confidence[0].std_m[2], one * 4.0 / 999, 1e-7);
  EXPECT_NEAR(r.confidence[0].mass_5, 1.0, 1e-6);
  EXPECT_NEAR(r.confidence[1].mass_5, 11.0 / 1000, 1e-6);
  EXPECT_NEAR(r.confidence[1].std_m[0], std::sqrt((1000.0 * 1000 - 1) / 12) * 5.0 / 999, 1e-4);
  EXPECT_THROW(apply_min_confidence(r, 1.5), Error);
  apply_min_confidence(r, 0.5);
  EXPECT_TRUE(r.keypoints_3d[0].visible);
  EXPECT_FALSE(r.keypoints_3d[1].visible);
  EXPECT_FALSE(r.keypoints_2d[1].visible);
  EXPECT_TRUE(has_problem(r, "head", "low_confidence", "mass_5 0.011 below 0.500; reported missing"));
}

TEST(Calibration, SpearmanByHand) {
  const std::vector<double> a = {1, 2, 3, 4, 5}, b = {2, 1, 4, 3, 5};
  // Ranks differ by d = (1, 1, 1, 1, 0): 1 - 6 * 4 / (5 * 24) = 0.8.
  EXPECT_NEAR(spearman(a, b), 0.8, 1e-12);
  const std::vector<double> reversed = {5, 4, 3, 2, 1};
  EXPECT_NEAR(spearman(a, reversed), -1, 1e-12);
  // Ties take the mean rank: (1, 2.5, 2.5, 4) against (1, 2, 3, 4): Pearson of the ranks.
  const std::vector<double> tied = {1, 2, 2, 4}, four = {1, 2, 3, 4};
  EXPECT_NEAR(spearman(tied, four), 4.5 / std::sqrt(4.5 * 5), 1e-12);
  EXPECT_TRUE(std::isnan(spearman(std::vector<double>{1, 1}, std::vector<double>{1, 2})));
}

TEST(Calibration, CoverageSpearmanAndFrameSplitOfAHandMadeSet) {
  // Four right_wrist predictions (joint 21) with growing error along x and growing std.
  std::vector<GroundTruthSample> truth;
  std::vector<PredictionSample> predictions;
  const double errors[4] = {0.01, 0.02, 0.05, 0.40};
  const double stds[4] = {0.01, 0.02, 0.03, 0.04};
  for (int i = 0; i < 4; ++i) {
    // Appended piece by piece: GCC 12 warns (-Wrestrict, a false positive) on "f" + to_string.
    std::string image(1, 'f');
    image += std::to_string(i);
    truth.push_back({image, {{21, {0, 0, 2}}}, {}});
    PredictionSample p;
    p.image = image;
    p.joints_3d[21] = Point3{errors[i], 0, 2};
    p.confidence[21] = {Point3{stds[i], 0.001, 0.001}, i < 3};
    predictions.push_back(p);
  }
  const EvalReport report = evaluate(truth, predictions, EvalOptions{});
  const Calibration& c = report.overall.calibration;
  EXPECT_EQ(c.joints, 4);
  EXPECT_NEAR(c.spearman_3d, 1.0, 1e-12);
  // x: 0.01 <= 0.02, 0.02 <= 0.04, 0.05 <= 0.06 covered, 0.40 > 0.08 not; y and z errors are 0.
  EXPECT_NEAR(c.coverage_2std[0], 0.75, 1e-12);
  EXPECT_NEAR(c.coverage_2std[1], 1.0, 1e-12);
  EXPECT_EQ(c.in_frame, 3);
  EXPECT_EQ(c.out_of_frame, 1);
  EXPECT_NEAR(c.mpjpe_in_frame_mm, (10 + 20 + 50) / 3.0, 1e-9);
  EXPECT_NEAR(c.mpjpe_out_of_frame_mm, 400, 1e-9);
  // R-Upper holds joint 21, Upper does not.
  EXPECT_EQ(report.sets[3].calibration.joints, 4);
  EXPECT_EQ(report.sets[0].calibration.joints, 0);
  const std::string json = eval_report_json(report, EvalOptions{});
  EXPECT_NE(json.find("\"spearman_3d\""), std::string::npos);
  EXPECT_NE(json.find("\"coverage_2std\""), std::string::npos);
}

}  // namespace
}  // namespace taihri
