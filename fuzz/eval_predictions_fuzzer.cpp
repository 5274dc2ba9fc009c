// The prediction JSON lines of `taihri eval --predictions` (result JSON of `taihri run`), scored
// against a fixed ground truth of every joint at one point.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz/scratch_dir.h"
#include "taihri/error.h"
#include "taihri/evaluation.h"
#include "taihri/keypoints.h"

namespace {

std::vector<taihri::GroundTruthSample> every_joint_at(const std::vector<taihri::PredictionSample>& predictions) {
  std::vector<taihri::GroundTruthSample> truth;
  for (const auto& p : predictions) {
    taihri::GroundTruthSample sample{p.image, {}, {}};
    for (int joint = 0; joint < int(taihri::kJointCount); ++joint) {
      sample.joints_3d[joint] = {0.1, -0.2, 1.5};
      sample.joints_2d[joint] = {320, 240};
    }
    truth.push_back(std::move(sample));
  }
  return truth;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = taihri::fuzz::scratch_dir().write("predictions.jsonl", data, size);
  try {
    const std::vector<taihri::PredictionSample> predictions = taihri::read_predictions_jsonl(path);
    const taihri::EvalReport report = taihri::evaluate(every_joint_at(predictions), predictions, taihri::EvalOptions{});
    taihri::eval_report_json(report, taihri::EvalOptions{});
  } catch (const taihri::Error&) {
  }
  return 0;
}
