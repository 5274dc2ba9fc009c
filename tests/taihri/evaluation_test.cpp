// Evaluation against a reference computed here, joint by joint, from known per-joint errors.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "taihri/error.h"
#include "taihri/evaluation.h"

namespace taihri {
namespace {

// Ground truth at known places and predictions offset by a known error per joint, so the
// expected numbers are sums of those errors.
struct Scene {
  std::vector<GroundTruthSample> gt;
  std::vector<PredictionSample> pred;
};

// The error of joint j in image i, in metres, along a 3-4-5 direction.
double error_m(int image, int joint) { return 0.01 * (joint + 1) + 0.05 * image; }

Scene make_scene() {
  Scene s;
  for (int i = 0; i < 3; ++i) {
    GroundTruthSample g{"img" + std::to_string(i) + ".png", {}, {}};
    PredictionSample p{g.image, {}, {}};
    for (int j = 0; j < 22; ++j) {
      const Point3 truth = {0.1 * j, -0.05 * j, 2.0 + 0.01 * i};
      g.joints_3d[j] = truth;
      const double e = error_m(i, j);
      if (j == 18 && i == 1) {
        p.joints_3d[j] = std::nullopt;  // predicted as not visible
      } else if (j % 2 == 0 || j > 15) {
        p.joints_3d[j] = Point3{truth[0] + 0.6 * e, truth[1] - 0.8 * e, truth[2]};
      }
    }
    g.joints_2d[16] = {100, 100};
    p.joints_2d[16] = Point2{103, 104};  // 5 px
    s.gt.push_back(g);
    s.pred.push_back(p);
  }
  return s;
}

TEST(Evaluation, MatchesAReferenceComputedJointByJoint) {
  const Scene s = make_scene();
  EvalOptions options;
  // Thresholds between the errors (multiples of 10 mm), where rounding cannot tip a joint over.
  options.pck_mm = 205;
  options.reward_3d.kappa = 0.155;
  const EvalReport r = evaluate(s.gt, s.pred, options);

  // The reference: the same rules written out directly.
  double sum_all = 0, sum_upper = 0, sum_left = 0;
  int64_t n_all = 0, n_upper = 0, n_left = 0, within = 0, evaluated = 0, missing = 0;
  double reward_sum = 0;
  const std::vector<int> upper = {16, 17, 18, 19}, left = {16, 18, 20};
  for (int i = 0; i < 3; ++i) {
    double huber_sum = 0, hits = 0;
    int count = 0;
    for (int j = 0; j < 22; ++j) {
      const bool named = j % 2 == 0 || j > 15 || (j == 18 && i == 1);
      if (!named) continue;
      ++evaluated;
      if (j == 18 && i == 1) {
        ++missing;
        continue;
      }
      const double e = error_m(i, j);
      sum_all += e * 1000;
      ++n_all;
      within += e * 1000 < 205 ? 1 : 0;
      if (std::find(upper.begin(), upper.end(), j) != upper.end()) sum_upper += e * 1000, ++n_upper;
      if (std::find(left.begin(), left.end(), j) != left.end()) sum_left += e * 1000, ++n_left;
      huber_sum += e <= 0.1 ? e * e / 2 : 0.1 * (e - 0.05);
      hits += e < 0.155 ? 1 : 0;
      ++count;
    }
    reward_sum += 0.5 * std::exp(-(huber_sum / count) / 0.05) + 0.5 * hits / count;
  }
  EXPECT_EQ(r.samples, 3);
  EXPECT_EQ(r.overall.evaluated, evaluated);
  EXPECT_EQ(r.overall.missing, missing);
  EXPECT_EQ(r.overall.matched, n_all);
  EXPECT_NEAR(r.overall.mpjpe_mm, sum_all / n_all, 1e-9);
  EXPECT_NEAR(r.overall.pck, double(within) / evaluated, 1e-12);
  ASSERT_EQ(r.sets.size(), 4u);
  EXPECT_EQ(r.sets[0].name, "Upper");
  EXPECT_NEAR(r.sets[0].mpjpe_mm, sum_upper / n_upper, 1e-9);
  EXPECT_EQ(r.sets[0].missing, 1);
  EXPECT_EQ(r.sets[2].name, "L-Upper");
  EXPECT_NEAR(r.sets[2].mpjpe_mm, sum_left / n_left, 1e-9);
  // Lower = hips and knees: only the even ones (2, 4) are predicted.
  EXPECT_EQ(r.sets[1].evaluated, 6);
  EXPECT_NEAR(r.sets[1].mpjpe_mm, (error_m(0, 2) + error_m(0, 4) + error_m(1, 2) + error_m(1, 4) +
                                   error_m(2, 2) + error_m(2, 4)) * 1000 / 6, 1e-9);
  EXPECT_NEAR(r.mean_reward_3d, reward_sum / 3, 1e-12);
  EXPECT_EQ(r.samples_2d, 3);
  EXPECT_NEAR(r.mpjpe_2d_px, 5.0, 1e-12);
  // 2D reward of one 5 px error: Huber 12.5, exp(-12.5 / 200), hit (5 < 20).
  EXPECT_NEAR(r.mean_reward_2d, 0.5 * std::exp(-12.5 / 200) + 0.5, 1e-12);
}

TEST(Evaluation, AFixedJointListCountsAbsentPredictionsAsMissing) {
  Scene s = make_scene();
  s.pred.pop_back();  // img2 has no prediction at all
  GroundTruthSample extra{"lonely.png", {{21, Point3{0, 0, 1}}}, {}};
  s.gt.push_back(extra);
  s.pred.push_back(PredictionSample{"stray.png", {}, {}});
  EvalOptions options;
  options.joints = {1, 17, 21};
  const EvalReport r = evaluate(s.gt, s.pred, options);
  EXPECT_EQ(r.samples, 2);
  EXPECT_EQ(r.images_without_prediction, 2);
  EXPECT_EQ(r.predictions_without_ground_truth, 1);
  // img0, img1: joint 1 never predicted (odd, < 16), 17 and 21 are. img2: 3 missing. lonely: 21.
  EXPECT_EQ(r.overall.evaluated, 3 + 3 + 3 + 1);
  EXPECT_EQ(r.overall.matched, 4);
  EXPECT_EQ(r.overall.missing, 6);
  EXPECT_EQ(r.joints_without_ground_truth, 2);  // lonely.png has no joints 1 and 17
}

TEST(Evaluation, RewardAndHuberByHand) {
  EXPECT_DOUBLE_EQ(huber(0.1, 0.2), 0.005);
  EXPECT_DOUBLE_EQ(huber(0.5, 0.2), 0.2 * 0.4);
  const std::vector<double> errors = {0.0, 0.3};
  const RewardOptions o{0.2, 0.1, 0.25, 0.1};
  // E = (0 + 0.2 * (0.3 - 0.1)) / 2 = 0.02; r = 0.25 exp(-0.2) + 0.75 * 1/2.
  EXPECT_NEAR(rft_reward(errors, o), 0.25 * std::exp(-0.2) + 0.375, 1e-15);
  EXPECT_EQ(rft_reward({}, o), 0.0);
  EXPECT_THROW(validate_reward_options({0, 1, 0.5, 1}), Error);
  EXPECT_THROW(validate_reward_options({1, 1, 1.5, 1}), Error);
  EXPECT_THROW(validate_reward_options({1, std::numeric_limits<double>::quiet_NaN(), 0.5, 1}),
               Error);
}

TEST(Evaluation, RefusesRepeatedImagesAndBadThresholds) {
  Scene s = make_scene();
  s.pred.push_back(s.pred.front());
  EXPECT_THROW(evaluate(s.gt, s.pred, {}), Error);
  s = make_scene();
  s.gt.push_back(s.gt.front());
  EXPECT_THROW(evaluate(s.gt, s.pred, {}), Error);
  EvalOptions bad;
  bad.pck_mm = -1;
  EXPECT_THROW(evaluate(make_scene().gt, make_scene().pred, bad), Error);
}

TEST(Evaluation, ReadsJsonLines) {
  const std::string gt_path = ::testing::TempDir() + "eval_gt.jsonl";
  const std::string pred_path = ::testing::TempDir() + "eval_pred.jsonl";
  std::ofstream(gt_path) << "{\"image\": \"a.png\", \"joints_3d\": {\"head\": [0, 0, 2]}, "
                            "\"joints_2d\": {\"head\": [10, 20]}}\n\n"
                            "{\"image\": \"b.png\", \"joints_3d\": {\"neck\": [0, 0, 1]}}\n";
  std::ofstream(pred_path) << "{\"image\": \"a.png\", \"keypoints_3d\": {\"head\": [0, 0.03, 2.04], "
                              "\"neck\": null}, \"keypoints_2d\": {\"head\": [13, 24]}}\n";
  const auto gt = read_ground_truth_jsonl(gt_path);
  const auto pred = read_predictions_jsonl(pred_path);
  ASSERT_EQ(gt.size(), 2u);
  EXPECT_EQ(gt[0].joints_2d.at(15), (Point2{10, 20}));
  ASSERT_EQ(pred.size(), 1u);
  EXPECT_FALSE(pred[0].joints_3d.at(12));
  const EvalReport r = evaluate(gt, pred, {});
  EXPECT_NEAR(r.overall.mpjpe_mm, 50.0, 1e-9);
  EXPECT_EQ(r.joints_without_ground_truth, 1);  // a.png has no neck
  EXPECT_NEAR(r.mpjpe_2d_px, 5.0, 1e-12);

  std::ofstream(gt_path) << "{\"image\": \"a.png\", \"joints_3d\": {\"nose\": [0, 0, 2]}}\n";
  EXPECT_THROW(read_ground_truth_jsonl(gt_path), Error);
  std::ofstream(gt_path) << "{\"image\": \"a.png\", \"joints_3d\": {\"head\": [0, 0]}}\n";
  EXPECT_THROW(read_ground_truth_jsonl(gt_path), Error);
  std::ofstream(gt_path) << "{\"image\": \"a.png\", \"joints_3d\": {\"head\": [0, 0, 1]}\n";
  EXPECT_THROW(read_ground_truth_jsonl(gt_path), Error);
  std::ofstream(gt_path) << "{\"joints_3d\": {}}\n";
  EXPECT_THROW(read_ground_truth_jsonl(gt_path), Error);
  // A number beyond double's range (nlohmann's out_of_range, which json_io::parse let through
  // until fuzz/extrinsics_fuzzer found it) on a line of its own.
  std::ofstream(gt_path) << "{\"image\": \"a.png\", \"joints_3d\": {\"head\": [0, 0, 1e999]}}\n"
                            "{\"image\": \"b.png\", \"joints_3d\": {\"head\": [0, 0, 1]}}\n";
  EXPECT_THROW(read_ground_truth_jsonl(gt_path), Error);
  EXPECT_THROW(read_ground_truth_jsonl("/nonexistent/gt.jsonl"), Error);
}

GroundTruthSample truth_at(const std::string& image) { return {image, {{15, Point3{0, 0, 2}}}, {}}; }
PredictionSample guess_at(const std::string& image) { return {image, {{15, Point3{0, 0.03, 2.04}}}, {}}; }

TEST(Evaluation, PairsByResolvedPathThenByAnUnambiguousFileName) {
  // "./a/x.png" and "a/b/../x.png" name the file "a/x.png" names; "y.png" differs only in folder;
  // two ground truths named "z.png" leave the one prediction of that name unpaired.
  const std::vector<GroundTruthSample> gt = {truth_at("a/x.png"), truth_at("/data/y.png"), truth_at("p/z.png"),
                                             truth_at("q/z.png"), truth_at("a/w.png")};
  const std::vector<PredictionSample> pred = {guess_at("./a/b/../x.png"), guess_at("out/y.png"),
                                              guess_at("r/z.png"), guess_at("./a/w.png")};
  const EvalReport r = evaluate(gt, pred, {});
  EXPECT_EQ(r.samples, 3);
  EXPECT_EQ(r.matched_by_file_name, 1);
  EXPECT_EQ(r.images_without_prediction, 2);
  EXPECT_EQ(r.predictions_without_ground_truth, 1);
  EXPECT_EQ(r.ambiguous_file_names, std::vector<std::string>{"z.png"});
  EXPECT_NEAR(r.overall.mpjpe_mm, 50.0, 1e-9);

  // Paths that resolve alike are one image, however they are written.
  EXPECT_THROW(evaluate(gt, std::vector<PredictionSample>{guess_at("a/x.png"), guess_at("./a/x.png")}, {}), Error);
  EXPECT_THROW(evaluate(std::vector<GroundTruthSample>{truth_at("a/x.png"), truth_at("a//x.png")}, pred, {}), Error);
}

TEST(Evaluation, ErrorLinesCountAsFailedImages) {
  const std::string pred_path = ::testing::TempDir() + "eval_pred_errors.jsonl";
  std::ofstream(pred_path) << "{\"image\": \"a.png\", \"keypoints_3d\": {\"head\": [0, 0.03, 2.04]}}\n"
                              "{\"id\": 7, \"image\": \"b.png\", \"error\": \"cannot read image 'b.png'\"}\n"
                              "{\"image\": \"c.png\", \"error\": \"cannot read image 'c.png'\"}\n";
  const auto pred = read_predictions_jsonl(pred_path);
  ASSERT_EQ(pred.size(), 3u);
  EXPECT_FALSE(pred[0].error);
  EXPECT_EQ(pred[1].error, "cannot read image 'b.png'");
  const std::vector<GroundTruthSample> gt = {truth_at("a.png"), truth_at("b.png")};
  EvalOptions options;
  options.joints = {15};
  const EvalReport r = evaluate(gt, pred, options);
  EXPECT_EQ(r.samples, 1);
  EXPECT_EQ(r.failed_images, 1);
  EXPECT_EQ(r.images_without_prediction, 0);
  EXPECT_EQ(r.predictions_without_ground_truth, 1);  // c.png's error line
  EXPECT_EQ(r.overall.evaluated, 2);
  EXPECT_EQ(r.overall.missing, 1);  // b.png's head, with --joints
  const std::string json = eval_report_json(r, options);
  EXPECT_NE(json.find("\"failed_images\": 1"), std::string::npos) << json;

  std::ofstream(pred_path) << "{\"image\": \"b.png\", \"error\": {\"code\": 1}}\n";
  EXPECT_THROW(read_predictions_jsonl(pred_path), Error);
}

// `taihri run --json` writes one image's result as an indented object; eval takes it as it is.
TEST(Evaluation, ReadsOneIndentedObjectAsOneRecord) {
  const std::string pred_path = ::testing::TempDir() + "eval_pred_indented.json";
  std::ofstream(pred_path) << "{\n  \"image\": \"a.png\",\n  \"keypoints_3d\": {\n    \"head\": [0, 0.03, 2.04]\n"
                              "  }\n}\n";
  const auto pred = read_predictions_jsonl(pred_path);
  ASSERT_EQ(pred.size(), 1u);
  EXPECT_EQ(pred[0].image, "a.png");
  ASSERT_TRUE(pred[0].joints_3d.at(15));
  EXPECT_DOUBLE_EQ((*pred[0].joints_3d.at(15))[2], 2.04);
  std::ofstream(pred_path) << "[{\"image\": \"a.png\"}]\n";
  EXPECT_THROW(read_predictions_jsonl(pred_path), Error);
  std::ofstream(pred_path) << "{\n  \"image\": \"a.png\",\n";
  EXPECT_THROW(read_predictions_jsonl(pred_path), Error);
}

}  // namespace
}  // namespace taihri
