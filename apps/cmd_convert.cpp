// taihri convert <hf_dir> <out.taihri> [--weights f32|bf16|q8|q4|q4_0] [--tokenizer tokenizer.json]
#include <cstdio>

#include "apps/command.h"
#include "apps/flags.h"
#include "apps/progress.h"
#include "taihri/error.h"
#include "weights_tools/convert.h"
#include "weights_tools/storage_policy.h"

TAIHRI_COMMAND(convert, "convert a Hugging Face Qwen3-VL folder into a .taihri model file") {
  taihri::app::Flags flags(args, {"weights", "tokenizer"}, {"help"});
  if (flags.has("help") || flags.positionals().size() != 2) {
    std::fprintf(stderr,
                 "usage: taihri convert <hf_dir> <out.taihri> [--weights f32|bf16|q8|q4] [--tokenizer tokenizer.json]\n"
                 "  Without --tokenizer the folder's own tokenizer.json is embedded.\n");
    return flags.has("help") ? 0 : 2;
  }
  taihri::ConvertOptions options;
  std::string weights = flags.get_or("weights", "f32");
  options.weights = taihri::parse_weight_scheme(weights);
  options.tokenizer = flags.get_or("tokenizer", "");
  taihri::app::ProgressBar bar("converting");
  options.progress = [&](size_t done, size_t total) { bar.update(done, total); };
  const std::string& out = flags.positionals()[1];
  taihri::ConvertSummary s = taihri::convert_hf_to_file(flags.positionals()[0], out, options);
  bar.finish();
  for (const auto& note : s.notes) std::fprintf(stderr, "note: %s\n", note.c_str());
  std::printf("wrote %s: %zu tensors, %.1f MB of tensor data, %.2f s\n", out.c_str(), s.tensors,
              double(s.bytes) / 1e6, s.seconds);
  return 0;
}
