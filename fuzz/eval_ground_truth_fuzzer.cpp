// The ground-truth JSON lines of `taihri eval --ground-truth` (one indented object also counts),
// and scoring whatever was read against itself, which must report no error.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <vector>

#include "fuzz/scratch_dir.h"
#include "taihri/error.h"
#include "taihri/evaluation.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = taihri::fuzz::scratch_dir().write("ground_truth.jsonl", data, size);
  try {
    const std::vector<taihri::GroundTruthSample> truth = taihri::read_ground_truth_jsonl(path);
    std::vector<taihri::PredictionSample> perfect;
    for (const auto& sample : truth) {
      taihri::PredictionSample p{sample.image, {}, {}};
      for (const auto& [joint, point] : sample.joints_3d) p.joints_3d[joint] = point;
      for (const auto& [joint, point] : sample.joints_2d) p.joints_2d[joint] = point;
      perfect.push_back(std::move(p));
    }
    const taihri::EvalReport report = taihri::evaluate(truth, perfect, taihri::EvalOptions{});
    if (report.overall.matched > 0 && !(report.overall.mpjpe_mm == 0)) std::abort();
    taihri::eval_report_json(report, taihri::EvalOptions{});
  } catch (const taihri::Error&) {
  }
  return 0;
}
