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

const char kUsage[] =
    "usage: taihri eval --pred pred.jsonl --gt gt.jsonl [--pck-mm 150] [--joints a,b,c]\n"
    "                   [--reward-delta M] [--reward-tau M] [--reward-lambda L] [--reward-kappa M]\n"
    "                   [--reward-2d-delta PX] [--reward-2d-tau PX] [--reward-2d-lambda L]\n"
    "                   [--reward-2d-kappa PX] [--json OUT]\n"
    "  --pred F        result JSON lines of taihri run/parse, each with \"image\"\n"
    "  --gt F          ground-truth JSON lines: image, joints_3d (metres), optional joints_2d\n"
    "  --pck-mm T      PCK counts joints with an error below T millimetres (default 150)\n"
    "  --joints LIST   evaluate these joints in every image (default: those each prediction names)\n"
    "  --reward-*      RFT reward parameters for 3D errors in metres (defaults 0.1, 0.05, 0.5, 0.15)\n"
    "  --reward-2d-*   the same for 2D errors in pixels (defaults 10, 200, 0.5, 20)\n"
    "  --json OUT      write the report there instead of standard output\n"
    "Predictions with \"confidence\" (taihri run) add each set's calibration: Spearman correlation of\n"
    "the predicted 3D spread with the error, coverage of +-2 std per axis, errors split by in_frame.\n";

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

TAIHRI_COMMAND(eval, "G-MPJPE, PCK and RFT reward of predictions against ground truth") {
  const taihri::app::Flags flags(
      args,
      {"pred", "gt", "pck-mm", "joints", "json", "reward-delta", "reward-tau", "reward-lambda",
       "reward-kappa", "reward-2d-delta", "reward-2d-tau", "reward-2d-lambda", "reward-2d-kappa"},
      {"help"});
  if (flags.has("help")) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  if (!flags.positionals().empty()) {
    throw taihri::Error("unexpected argument '" + flags.positionals().front() + "'");
  }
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
  if (auto out_path = flags.get("json")) {
    std::ofstream out(*out_path, std::ios::binary);
    if (!(out << json)) throw taihri::Error("cannot write " + *out_path);
  } else {
    std::fputs(json.c_str(), stdout);
  }
  return 0;
}
