// Evaluation of predictions against ground truth (spec/taihri.md §7): G-MPJPE (mean camera-frame
// joint error, no root or rigid alignment) overall and for the paper's body-part sets, PCK, missing
// joints, and the RFT reward as a per-sample quality score. File formats: docs/json-schema.md.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace taihri {

struct JointSet {
  std::string_view name;
  std::vector<int> joints;
};

// Upper {16, 17, 18, 19}, Lower {1, 2, 4, 5}, L-Upper {16, 18, 20}, R-Upper {17, 19, 21}.
const std::vector<JointSet>& body_part_sets();

// r = lambda * exp(-E / tau) + (1 - lambda) * mean_j 1[d_j < kappa], E = mean_j Huber_delta(d_j).
// The spec gives no values; these defaults are ours (3D in metres, 2D in pixels).
struct RewardOptions {
  double delta = 0.1;
  double tau = 0.05;
  double lambda = 0.5;
  double kappa = 0.15;
};
inline constexpr RewardOptions kReward2dDefaults{10.0, 200.0, 0.5, 20.0};

// Throws taihri::Error unless delta, tau, kappa are finite and positive and lambda in [0, 1].
void validate_reward_options(const RewardOptions& options);
// d²/2 for d <= delta, delta * (d - delta / 2) beyond.
double huber(double d, double delta);
// The reward of one sample's joint errors; 0 when there are none.
double rft_reward(std::span<const double> errors, const RewardOptions& options);

using Point2 = std::array<double, 2>;
using Point3 = std::array<double, 3>;

struct GroundTruthSample {
  std::string image;
  std::map<int, Point3> joints_3d;  // metres, camera frame
  std::map<int, Point2> joints_2d;  // original-image pixels; may be empty
};

// What a result's "confidence" says of one joint (docs/json-schema.md).
struct PredictedConfidence {
  std::optional<Point3> std_m;  // absent without distributions
  bool in_frame = false;
};

struct PredictionSample {
  std::string image;
  // The joints the prediction names; nullopt: named but not visible (missing).
  std::map<int, std::optional<Point3>> joints_3d;
  std::map<int, std::optional<Point2>> joints_2d;
  std::map<int, PredictedConfidence> confidence;  // joints with a non-null "confidence" entry
  // An error line of a batch ({"image", "error"}): the run failed on this image and predicted
  // nothing.
  std::optional<std::string> error;
};

// One JSON object per non-blank line: {"image": ..., "joints_3d": {name: [x, y, z]},
// "joints_2d": {name: [u, v]}} (joints_2d optional). Throws taihri::Error naming the line.
std::vector<GroundTruthSample> read_ground_truth_jsonl(const std::string& path);
// Result JSON lines (docs/json-schema.md) of `taihri run` or `taihri parse`, each with "image",
// and the error lines a batch writes for an image that failed.
std::vector<PredictionSample> read_predictions_jsonl(const std::string& path);

struct EvalOptions {
  double pck_mm = 150.0;
  RewardOptions reward_3d;
  RewardOptions reward_2d = kReward2dDefaults;
  // Joints to evaluate in every sample (absent from a prediction = missing). Empty: the joints
  // each prediction names.
  std::vector<int> joints;
};

// How well the predicted spreads describe the errors, over matched joints with a confidence.
struct Calibration {
  int64_t joints = 0;  // matched joints with a predicted std_m
  // Spearman rank correlation between |std_m| (the 3D standard deviation's norm) and the 3D error;
  // NaN for fewer than two joints or a constant side.
  double spearman_3d = 0;
  std::array<double, 3> coverage_2std{};  // per axis: share with |error| <= 2 std; NaN when none
  int64_t in_frame = 0, out_of_frame = 0;  // matched joints by their predicted in_frame
  double mpjpe_in_frame_mm = 0, mpjpe_out_of_frame_mm = 0;  // NaN when none
};

struct SetMetrics {
  std::string name;
  int64_t evaluated = 0;  // joints with ground truth that the evaluation expected
  int64_t matched = 0;    // of those, predicted
  int64_t missing = 0;    // evaluated - matched
  double mpjpe_mm = 0;    // over matched joints; NaN when none
  double pck = 0;         // matched joints within pck_mm / evaluated; NaN when none evaluated
  Calibration calibration;
};

struct EvalReport {
  int64_t samples = 0;                    // ground-truth samples with a prediction
  int64_t failed_images = 0;              // ground-truth samples whose prediction is an error line
  int64_t images_without_prediction = 0;  // ground truth never predicted (all joints missing)
  int64_t predictions_without_ground_truth = 0;  // results and error lines
  int64_t matched_by_file_name = 0;  // of samples and failed_images, paired by file name alone
  // File names of unpaired ground truth that a prediction also has, left unpaired because more
  // than one image on one side has that name.
  std::vector<std::string> ambiguous_file_names;
  int64_t joints_without_ground_truth = 0;  // predicted joints the ground truth lacks (skipped)
  SetMetrics overall;
  std::vector<SetMetrics> sets;  // body_part_sets() order
  double mean_reward_3d = 0;     // over samples; a sample with no matched joint scores 0
  int64_t samples_2d = 0;        // samples whose ground truth has 2D joints
  double mpjpe_2d_px = 0;        // NaN when no 2D pair was matched
  double mean_reward_2d = 0;
};

// Spearman's rank correlation (ties get their average rank); NaN when the sizes differ, there are
// fewer than two pairs, or one side is constant.
double spearman(std::span<const double> a, std::span<const double> b);

// Pairs samples by image: by the resolved path first (relative paths are taken from the current
// folder, where `taihri run` wrote them; symbolic links and "./" do not matter), then a ground
// truth left unpaired by its file name, when exactly one image on each side has that name.
// Throws taihri::Error on an image repeated on either side (after resolving) or bad options.
EvalReport evaluate(std::span<const GroundTruthSample> ground_truth,
                    std::span<const PredictionSample> predictions, const EvalOptions& options);

// The report as JSON (NaN as null), for `taihri eval`.
std::string eval_report_json(const EvalReport& report, const EvalOptions& options);

}  // namespace taihri
