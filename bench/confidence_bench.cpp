// What keeping the bin distributions (issue 26) adds to one constrained answer, outside the
// model's passes: a three-joint answer (box off, as `taihri bench --answers`) decoded by the
// grammar from random scores, with and without the recorder (each choice's softmax, the spelled
// bins' assembly), and the session's summary of the distributions into std_px, std_m and mass_5.
// bench/results/2026-12-24-confidence.md compares these microseconds with a whole request.
#include <benchmark/benchmark.h>

#include <random>

#include "runtime/decode/bin_distribution.h"
#include "runtime/decode/grammar.h"
#include "taihri/geometry.h"
#include "taihri/keypoints.h"
#include "tokenizer/tokenizer.h"

namespace {

using namespace taihri;

std::shared_ptr<const grammar::Grammar> compiled(bool taihri_vocabulary) {
  const std::string path = std::string(TAIHRI_SHARED_DIR) +
                           (taihri_vocabulary ? "/tokenizer/tokenizer_taihri.json" : "/tokenizer/tokenizer.json");
  return grammar::Grammar::compile(
      grammar::vocabulary_from_tokenizer(tok::Tokenizer::from_json_file(path), taihri_vocabulary ? 152704 : 151936));
}

const std::shared_ptr<const grammar::Grammar>& grammar_of(bool taihri_vocabulary) {
  static const auto stock = compiled(false);
  static const auto taihri = compiled(true);
  return taihri_vocabulary ? taihri : stock;
}

// One iteration: one whole answer, every forced run taken, every choice the argmax of random
// scores over the allowed ids.
void BM_AnswerChoices(benchmark::State& state, bool taihri_vocabulary, bool record) {
  const auto& g = grammar_of(taihri_vocabulary);
  const std::vector<int16_t> bin_value = grammar::bin_values(*g);
  std::mt19937 rng(7);
  std::normal_distribution<float> normal;
  std::vector<float> scores;
  grammar::Request request;
  request.joints = {17, 19, 21};
  request.box = grammar::BoxMode::kOff;
  size_t bins = 0;
  for (auto _ : state) {
    grammar::GrammarState s(g, request);
    BinDistributionRecorder recorder(*g, bin_value);
    const auto append = [&](int32_t id) {
      const int before = s.bin_digits();
      s.advance(id);
      if (record) recorder.appended(id, before, s.bin_digits());
    };
    while (!s.finished()) {
      const std::vector<int32_t> forced(s.forced().begin(), s.forced().end());
      for (int32_t id : forced) append(id);
      if (s.finished()) break;
      const grammar::Allowed allowed = s.allowed();
      scores.resize(allowed.ids.size());
      for (float& x : scores) x = normal(rng);
      if (record) benchmark::DoNotOptimize(recorder.choice(s, scores, allowed.ids));
      append(grammar::argmax_sparse(scores, allowed.ids));
    }
    bins = recorder.take().size();
  }
  state.counters["bins_recorded"] = double(bins);
}

BENCHMARK_CAPTURE(BM_AnswerChoices, taihri_plain, true, false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_AnswerChoices, taihri_with_distributions, true, true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_AnswerChoices, stock_plain, false, false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_AnswerChoices, stock_with_distributions, false, true)->Unit(benchmark::kMicrosecond);

// The session's side: the three joints' distributions matched to the answer and summarised.
void BM_ConfidenceSummary(benchmark::State& state) {
  const InputGeometry geometry = plan_input_geometry(448, 448, {500, 500, 224, 224}, {});
  const std::string text =
      "<|kpt2d_start|> <|right_shoulder|> <500>, <400> <|right_elbow|> <520>, <500> <|right_wrist|> <540>, <600> "
      "<|kpt2d_end|> <|kpt3d_start|> <|right_shoulder|> <500>, <400>, <500> <|right_elbow|> <520>, <500>, <510> "
      "<|right_wrist|> <540>, <600>, <520> <|kpt3d_end|><|im_end|>";
  const ParsedAnswer parsed = parse_answer(text);
  std::vector<BinDistribution> written;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  for (const int bin : {500, 400, 520, 500, 540, 600, 500, 400, 500, 520, 500, 510, 540, 600, 520}) {
    BinDistribution d;
    d.chosen = bin;
    d.probability.resize(1000);
    float sum = 0;
    for (float& p : d.probability) sum += p = uniform(rng);
    for (float& p : d.probability) p /= sum;
    written.push_back(std::move(d));
  }
  for (auto _ : state) {
    KeypointResult result = decode_answer(parsed, text, geometry, InteractionVolume{}, {});
    const auto by_joint = distributions_of_joints(parsed, result, written);
    apply_distributions(result, *by_joint, geometry, InteractionVolume{});
    benchmark::DoNotOptimize(result.confidence.data());
  }
}
BENCHMARK(BM_ConfidenceSummary)->Unit(benchmark::kMicrosecond);

}  // namespace
