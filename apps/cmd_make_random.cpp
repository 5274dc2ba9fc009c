// taihri make-random: a model file of the real shapes with random weights.
#include <cstdio>

#include "apps/command.h"
#include "apps/flags.h"
#include "apps/progress.h"
#include "taihri/error.h"
#include "weights_tools/make_random.h"
#include "weights_tools/storage_policy.h"

namespace {

const taihri::app::CommandSpec kMakeRandomSpec{
    "--preset qwen3vl-2b|qwen3vl-4b|tiny --out FILE --tokenizer tokenizer.json [--weights TYPE] [--seed N]",
    {
        {"preset", "NAME", "qwen3vl-2b, qwen3vl-4b (full-size shapes) or tiny (the fixtures' shapes)"},
        {"out", "FILE", "the model file to write"},
        {"tokenizer", "FILE", "the tokenizer.json to embed (e.g. a Qwen3-VL checkpoint's)"},
        {"weights", "TYPE", "f32, bf16 (default), q8, q4 or q4_0, as taihri convert --weights"},
        {"seed", "N", "the random generator's seed (default 1)"},
    },
    {},
    0,
    "A developer tool: random weights of the real shapes, for benchmarks (bench/make_models.sh) and tests.\n"};

}  // namespace

TAIHRI_COMMAND(make_random, kDeveloper, "write a full-size model file with random weights (for benchmarks)",
               kMakeRandomSpec) {
  taihri::RandomModelOptions o;
  o.preset = flags.require("preset");
  std::string weights = flags.get_or("weights", "bf16");
  o.weights = taihri::parse_weight_scheme(weights);
  o.tokenizer = flags.require("tokenizer");
  long long seed = flags.get_int("seed", 1);
  if (seed < 0) throw taihri::Error("--seed must not be negative");
  o.seed = uint64_t(seed);
  std::string out = flags.require("out");
  taihri::app::ProgressBar bar("writing");
  o.progress = [&](size_t done, size_t total) { bar.update(done, total); };
  taihri::RandomModelSummary s = taihri::make_random_model(out, o);
  bar.finish();
  std::printf("wrote %s: preset %s, %zu tensors, %.2f GB, vocab %lld, %.1f s\n", out.c_str(), o.preset.c_str(),
              s.tensors, double(s.bytes) / 1e9, (long long)s.vocab_size, s.seconds);
  return 0;
}
