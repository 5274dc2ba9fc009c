// The shipped demo model (apps/demo/hf, trained by scripts/demo_model; converted by ctest's
// convert_demo_models step) through the C++ runtime on the held-out synthetic set
// (tests/data/synthetic-test): G-MPJPE per body-part configuration and 2D error for its f32, q8
// and q4 conversions, each against the baseline that answers the training set's mean pose.
// docs/demo-model.md has the table this test prints.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <stdexcept>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "taihri/evaluation.h"
#include "taihri/keypoints.h"
#include "taihri/result_json.h"
#include "taihri/session.h"

namespace {

using namespace taihri;

const std::string kSet = std::string(TAIHRI_TEST_DATA_DIR) + "/synthetic-test";
const std::string kDemo = TAIHRI_DEMO_DIR;
const std::string kConverted = TAIHRI_DEMO_MODELS;

struct Vec3 {
  double x = 0, y = 0, z = 0;
};

struct LabelledImage {
  std::string file;
  Intrinsics intrinsics;
  std::array<Vec3, kJointCount> joints_3d;
  std::array<std::array<double, 2>, kJointCount> joints_2d;
};

std::vector<LabelledImage> read_labels() {
  std::ifstream in(kSet + "/labels.json");
  if (!in) throw std::runtime_error("cannot read " + kSet + "/labels.json");
  nlohmann::json labels = nlohmann::json::parse(in);
  std::vector<LabelledImage> out;
  for (const auto& l : labels) {
    LabelledImage s;
    s.file = kSet + "/" + l.at("image").get<std::string>();
    s.intrinsics = {l.at("fx").get<double>(), l.at("fy").get<double>(), l.at("cx").get<double>(),
                    l.at("cy").get<double>()};
    for (int j = 0; j < kJointCount; ++j) {
      const auto& p = l.at("joints3d").at(size_t(j));
      s.joints_3d[size_t(j)] = {p.at(0).get<double>(), p.at(1).get<double>(), p.at(2).get<double>()};
      const auto& q = l.at("joints2d").at(size_t(j));
      s.joints_2d[size_t(j)] = {q.at(0).get<double>(), q.at(1).get<double>()};
    }
    out.push_back(s);
  }
  return out;
}

// The baseline: the training set's mean 3D pose (camera frame, so at the mean depth) and its
// mean 2D position as a fraction of the image, whatever the image shows.
struct Baseline {
  std::array<Vec3, kJointCount> pose_3d;
  std::array<std::array<double, 2>, kJointCount> position_2d;
};

Baseline read_baseline() {
  std::ifstream in(kSet + "/baseline.json");
  if (!in) throw std::runtime_error("cannot read " + kSet + "/baseline.json");
  nlohmann::json b = nlohmann::json::parse(in);
  Baseline out;
  for (int j = 0; j < kJointCount; ++j) {
    const auto& p = b.at("mean_joints3d").at(size_t(j));
    out.pose_3d[size_t(j)] = {p.at(0).get<double>(), p.at(1).get<double>(), p.at(2).get<double>()};
    const auto& q = b.at("mean_joints2d_fraction").at(size_t(j));
    out.position_2d[size_t(j)] = {q.at(0).get<double>(), q.at(1).get<double>()};
  }
  return out;
}

double distance(const Vec3& a, const Vec3& b) { return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z); }

// G-MPJPE over every requested joint; the 2D error over the joints inside the image only,
// because TAIHRI's 2D bins are fractions of the image and cannot name a point outside it (a
// perfect answer clipped to the border would already be 22 px off for the hips and knees of the
// held-out set, 38% of which the camera's frame cuts off).
struct Errors {
  double sum_3d_mm = 0, sum_2d_px = 0;
  int64_t joints = 0, joints_in_frame = 0;
  double mpjpe() const { return sum_3d_mm / double(joints); }
  double pixels() const { return sum_2d_px / double(joints_in_frame); }
};

// One configuration's errors: the model's and the baseline's on the same joints.
struct ConfigErrors {
  Errors model, baseline;
};

cv::Mat read_rgb(const std::string& path) {
  cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error("cannot read " + path);
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

// How many held-out images to run: all of them natively; emulated runs (qemu) set fewer.
size_t image_budget(size_t available) {
  const char* limit = std::getenv("TAIHRI_DEMO_TEST_IMAGES");
  if (!limit) return available;
  return std::min(available, size_t(std::strtoul(limit, nullptr, 10)));
}

struct Evaluation {
  std::map<std::string, ConfigErrors> configs;  // per body-part configuration
  bool whole_set = false;
};

// The calibration of the answers' confidence (issue 26; docs/demo-model.md), through the files
// `taihri eval` reads: each configuration's result JSON lines and ground truth.
void print_calibration(const std::string& format, const std::map<std::string, std::string>& predictions,
                       const std::map<std::string, std::string>& truth) {
  std::printf("%s calibration: Spearman(|std_m|, 3D error), share inside +-2 std (x, y, z), G-MPJPE mm "
              "in frame (joints) / out of frame (joints)\n",
              format.c_str());
  const std::filesystem::path dir = std::filesystem::temp_directory_path();
  for (const auto& set : body_part_sets()) {
    const std::string name(set.name);
    const std::string pred_path = (dir / ("demo-calibration-" + format + "-" + name + "-pred.jsonl")).string();
    const std::string gt_path = (dir / ("demo-calibration-" + format + "-" + name + "-gt.jsonl")).string();
    std::ofstream(pred_path) << predictions.at(name);
    std::ofstream(gt_path) << truth.at(name);
    EvalOptions options;
    options.joints = set.joints;
    const EvalReport report = taihri::evaluate(read_ground_truth_jsonl(gt_path), read_predictions_jsonl(pred_path), options);
    const Calibration& c = report.overall.calibration;
    std::printf("%-8s %6.3f   %5.1f%% %5.1f%% %5.1f%%   %5.0f (%lld) / %5.0f (%lld)\n", name.c_str(), c.spearman_3d,
                100 * c.coverage_2std[0], 100 * c.coverage_2std[1], 100 * c.coverage_2std[2], c.mpjpe_in_frame_mm,
                static_cast<long long>(c.in_frame), c.mpjpe_out_of_frame_mm, static_cast<long long>(c.out_of_frame));
  }
}

Evaluation evaluate(const std::string& format) {
  const std::vector<LabelledImage> all = read_labels();
  if (all.size() < 200) throw std::runtime_error("the held-out set has fewer than 200 images");
  const std::vector<LabelledImage> images(all.begin(), all.begin() + ptrdiff_t(image_budget(all.size())));
  Evaluation evaluation;
  evaluation.whole_set = images.size() == all.size();
  std::map<std::string, ConfigErrors>& configs = evaluation.configs;
  const Baseline baseline = read_baseline();
  auto session = Session::open(kConverted + "/taihri-demo-" + format + ".taihri");
  std::map<std::string, std::string> prediction_lines, truth_lines;
  for (const auto& image : images) {
    cv::Mat rgb = read_rgb(image.file);
    for (const auto& set : body_part_sets()) {
      Request request;
      request.image = {rgb.data, rgb.cols, rgb.rows, rgb.step[0], ImageLayout::kRgb8};
      request.intrinsics = image.intrinsics;
      for (int j : set.joints) request.joints.emplace_back(kJointNames[size_t(j)]);
      Result result = session->run(request);
      ResultJsonOptions json;
      json.image = image.file;
      json.indent = -1;
      prediction_lines[std::string(set.name)] += result_to_json(result, json) + "\n";
      nlohmann::json truth = {{"image", image.file}, {"joints_3d", nlohmann::json::object()}};
      for (int j : set.joints) {
        const Vec3& p = image.joints_3d[size_t(j)];
        truth["joints_3d"][std::string(kJointNames[size_t(j)])] = {p.x, p.y, p.z};
      }
      truth_lines[std::string(set.name)] += truth.dump() + "\n";
      ConfigErrors& c = configs[std::string(set.name)];
      for (size_t i = 0; i < set.joints.size(); ++i) {
        const size_t j = size_t(set.joints[i]);
        const Keypoint3D& p3 = result.keypoints.keypoints_3d.at(i);
        const Keypoint2D& p2 = result.keypoints.keypoints_2d.at(i);
        // The grammar makes every requested joint well formed; a missing one is a failure.
        if (p3.name != kJointNames[j] || !p3.visible || !p2.visible) {
          throw std::runtime_error(image.file + ": " + std::string(kJointNames[j]) + " is missing from " +
                                   result.keypoints.raw_text);
        }
        c.model.sum_3d_mm += 1000 * distance({p3.x, p3.y, p3.z}, image.joints_3d[j]);
        c.baseline.sum_3d_mm += 1000 * distance(baseline.pose_3d[j], image.joints_3d[j]);
        ++c.model.joints;
        ++c.baseline.joints;
        const auto& [u, v] = image.joints_2d[j];
        if (u >= 0 && u < rgb.cols && v >= 0 && v < rgb.rows) {
          c.model.sum_2d_px += std::hypot(p2.u - u, p2.v - v);
          c.baseline.sum_2d_px += std::hypot(baseline.position_2d[j][0] * rgb.cols - u,
                                             baseline.position_2d[j][1] * rgb.rows - v);
          ++c.model.joints_in_frame;
          ++c.baseline.joints_in_frame;
        }
      }
    }
  }
  std::printf("%s, %zu held-out images: G-MPJPE mm (2D error px, joints in the frame)\n", format.c_str(),
              images.size());
  std::printf("%-10s %14s %14s %18s\n", "config", "baseline", format.c_str(), "times better");
  for (const auto& [name, c] : configs) {
    std::printf("%-10s %7.0f (%4.1f) %7.0f (%4.1f) %10.2f (%4.2f)\n", name.c_str(), c.baseline.mpjpe(),
                c.baseline.pixels(), c.model.mpjpe(), c.model.pixels(), c.baseline.mpjpe() / c.model.mpjpe(),
                c.baseline.pixels() / c.model.pixels());
  }
  print_calibration(format, prediction_lines, truth_lines);
  return evaluation;
}

// How many times better than the baseline the model must be on the whole set, in G-MPJPE and in
// 2D error: issue #10 asks for 2 in both.
constexpr double kGmpjpeFactor = 2.0;
constexpr double k2dFactor = 2.0;
// On a subset (TAIHRI_DEMO_TEST_IMAGES, the emulated ISA runs) the ratios swing too much to hold
// those bounds (1.5-4.3x on 3 to 40 images); beating the baseline at all still catches a kernel
// path that reads the model wrong, which answers worse than the baseline.
constexpr double kSubsetFactor = 1.0;

class DemoModelFormat : public ::testing::TestWithParam<std::string> {};

// The f32, q8 and q4 conversions, each its own test so that emulated runs stay within ctest's
// per-test timeout and the three run in parallel.
TEST_P(DemoModelFormat, BeatsTheMeanPoseBaselineInEveryConfiguration) {
  const Evaluation evaluation = evaluate(GetParam());
  ASSERT_EQ(evaluation.configs.size(), body_part_sets().size());
  const double gmpjpe_factor = evaluation.whole_set ? kGmpjpeFactor : kSubsetFactor;
  const double factor_2d = evaluation.whole_set ? k2dFactor : kSubsetFactor;
  for (const auto& [name, c] : evaluation.configs) {
    EXPECT_LT(c.model.mpjpe(), c.baseline.mpjpe() / gmpjpe_factor) << name;
    EXPECT_LT(c.model.pixels(), c.baseline.pixels() / factor_2d) << name;
    RecordProperty(name + "_gmpjpe_mm", std::to_string(c.model.mpjpe()));
    RecordProperty(name + "_error_2d_px", std::to_string(c.model.pixels()));
  }
}

INSTANTIATE_TEST_SUITE_P(Weights, DemoModelFormat, ::testing::Values("f32", "q8", "q4"),
                         [](const auto& info) { return info.param; });

std::vector<char> slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The body-part questions of the evaluation, asked of one encoded frame each, answer token for
// token as separate runs do, and only the first question of a frame runs the vision encoder.
TEST(DemoModel, QuestionsOnOneFrameAnswerAsSeparateRuns) {
  const std::vector<LabelledImage> all = read_labels();
  auto session = Session::open(kConverted + "/taihri-demo-q8.taihri");
  for (size_t n = 0; n < std::min<size_t>(8, all.size()); ++n) {
    cv::Mat rgb = read_rgb(all[n].file);
    Request request;
    request.image = {rgb.data, rgb.cols, rgb.rows, rgb.step[0], ImageLayout::kRgb8};
    request.intrinsics = all[n].intrinsics;
    const std::shared_ptr<EncodedFrame> frame = session->encode_frame(request);
    bool first = true;
    for (const auto& set : body_part_sets()) {
      Question question;
      for (int j : set.joints) question.joints.emplace_back(kJointNames[size_t(j)]);
      const Result reused = session->ask(*frame, question);
      request.joints = question.joints;
      const Result separate = session->run(request);
      EXPECT_EQ(reused.keypoints.raw_text, separate.keypoints.raw_text) << all[n].file << ", " << set.name;
      EXPECT_EQ(reused.timings.frame_reused, !first);
      first = false;
    }
  }
}

// The README's model is what `taihri convert` makes of the shipped checkpoint today.
TEST(DemoModel, ShippedFileIsTheConversionOfTheShippedCheckpoint) {
  EXPECT_TRUE(slurp(kDemo + "/taihri-demo-q8.taihri") == slurp(kConverted + "/taihri-demo-q8.taihri"))
      << "apps/demo/taihri-demo-q8.taihri is stale: reconvert apps/demo/hf (docs/demo-model.md)";
}

}  // namespace
