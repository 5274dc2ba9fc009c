// `taihri eval`: G-MPJPE, PCK, missing joints, the RFT reward and the confidence calibration of
// predictions (result JSON lines) against ground truth (docs/json-schema.md).
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/flags.h"
#include "taihri/error.h"
#include "taihri/evaluation.h"
#include "taihri/keypoints.h"

namespace {

const taihri::app::CommandSpec kEvalSpec{
    "--pred pred.jsonl --gt gt.jsonl [--pck-mm MM] [--joints LIST] [--reward-* ...] [--json OUT]",
    {
        {"pred", "FILE", "result JSON lines of taihri run or parse, each with \"image\""},
        {"gt", "FILE", "ground-truth JSON lines: image, joints_3d (metres), optional joints_2d (pixels)"},
        {"pck-mm", "MM", "PCK counts joints with a 3D error below MM millimetres (default 150)"},
        {"joints", "LIST", "evaluate these joints in every image (default: those each prediction names)"},
        {"reward-delta", "M", "RFT reward for 3D errors: the error it starts to fall at, metres (default 0.1)"},
        {"reward-tau", "M", "RFT reward for 3D errors: its fall's scale, metres (default 0.05)"},
        {"reward-lambda", "L", "RFT reward for 3D errors: the weight of its tail (default 0.5)"},
        {"reward-kappa", "M", "RFT reward for 3D errors: the tail's scale, metres (default 0.15)"},
        {"reward-2d-delta", "PX", "the same for 2D errors, in pixels (default 10)"},
        {"reward-2d-tau", "PX", "the same for 2D errors, in pixels (default 200)"},
        {"reward-2d-lambda", "L", "the same for 2D errors (default 0.5)"},
        {"reward-2d-kappa", "PX", "the same for 2D errors, in pixels (default 20)"},
        {"json", "OUT", "write the report there (- or absent: standard output)"},
    },
    {},
    0,
    "Predictions with \"confidence\" (taihri run) add each set's calibration: Spearman correlation of the\n"
    "predicted 3D spread with the error, coverage of +-2 std per axis, errors split by in_frame.\n"};

taihri::RewardOptions reward_options(const taihri::app::Flags& flags, const std::string& prefix,
                                     taihri::RewardOptions o) {
  o.delta = flags.get_double(prefix + "delta", o.delta);
  o.tau = flags.get_double(prefix + "tau", o.tau);
  o.lambda = flags.get_double(prefix + "lambda", o.lambda);
  o.kappa = flags.get_double(prefix + "kappa", o.kappa);
  return o;
}

// A report over no pair at all would be all nulls with exit 0, so that is an error; pairs made
// by file name alone, and names left unpaired because they are ambiguous, are said once each.
void report_pairing(const taihri::EvalReport& report, const std::vector<taihri::GroundTruthSample>& ground_truth,
                    const std::vector<taihri::PredictionSample>& predictions) {
  if (report.samples + report.failed_images == 0) {
    std::string message = "no prediction pairs with a ground-truth image, by path or by file name";
    if (!ground_truth.empty() && !predictions.empty()) {
      message += " (ground truth '" + ground_truth.front().image + "', prediction '" + predictions.front().image +
                 "'; relative paths are taken from the current folder)";
    }
    throw taihri::Error(message);
  }
  if (report.matched_by_file_name > 0) {
    std::fprintf(stderr,
                 "taihri eval: %lld image(s) paired by file name alone: their paths differ between --pred and "
                 "--gt (relative paths are taken from the current folder)\n",
                 static_cast<long long>(report.matched_by_file_name));
  }
  if (!report.ambiguous_file_names.empty()) {
    std::string names;
    for (const std::string& name : report.ambiguous_file_names) names += (names.empty() ? "" : ", ") + name;
    std::fprintf(stderr,
                 "taihri eval: %zu file name(s) left unpaired: several images have them and their paths differ "
                 "between --pred and --gt: %s\n",
                 report.ambiguous_file_names.size(), names.c_str());
  }
}

}  // namespace

TAIHRI_COMMAND(eval, kUser, "G-MPJPE, PCK and RFT reward of predictions against ground truth", kEvalSpec) {
  taihri::EvalOptions options;
  options.pck_mm = flags.get_double("pck-mm", options.pck_mm);
  options.reward_3d = reward_options(flags, "reward-", options.reward_3d);
  options.reward_2d = reward_options(flags, "reward-2d-", options.reward_2d);
  if (auto list = flags.get("joints")) options.joints = taihri::parse_joint_list(*list);
  const auto predictions = taihri::read_predictions_jsonl(flags.require("pred"));
  const auto ground_truth = taihri::read_ground_truth_jsonl(flags.require("gt"));
  const taihri::EvalReport report = taihri::evaluate(ground_truth, predictions, options);
  report_pairing(report, ground_truth, predictions);
  const std::string json = taihri::eval_report_json(report, options) + "\n";
  taihri::app::write_output(flags.get_or("json", "-"), json);
  return 0;
}
