// taihri make-random --preset qwen3vl-2b|qwen3vl-4b|tiny --weights f32|bf16|q8|q4 --out FILE
//                    --tokenizer tokenizer.json [--seed N]
#include <cstdio>

#include "apps/command.h"
#include "apps/flags.h"
#include "apps/progress.h"
#include "taihri/error.h"
#include "weights_tools/make_random.h"
#include "weights_tools/storage_policy.h"

TAIHRI_COMMAND(make_random, "write a full-size model file with random weights (for benchmarks)") {
  taihri::app::Flags flags(args, {"preset", "weights", "out", "tokenizer", "seed"}, {"help"});
  if (flags.has("help") || !flags.positionals().empty()) {
    std::fprintf(stderr,
                 "usage: taihri make-random --preset qwen3vl-2b|qwen3vl-4b|tiny --out FILE [--weights f32|bf16|q8|q4|q4_0]\n"
                 "                          --tokenizer tokenizer.json [--seed N]\n"
                 "  The tokenizer.json (e.g. the one of a Qwen3-VL checkpoint) is embedded in the file.\n");
    return flags.has("help") ? 0 : 2;
  }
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
