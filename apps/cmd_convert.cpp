// taihri convert: a Hugging Face Qwen3-VL checkpoint folder into one .taihri file.
#include <cstdio>

#include "apps/command.h"
#include "apps/flags.h"
#include "apps/progress.h"
#include "taihri/error.h"
#include "weights_tools/convert.h"
#include "weights_tools/storage_policy.h"

namespace {

const taihri::app::CommandSpec kConvertSpec{
    "<hf_dir> <out.taihri> [--weights f32|bf16|q8|q4|q4_0] [--tokenizer tokenizer.json]",
    {
        {"weights", "TYPE",
         "f32 (default; exact), bf16 (half the size, exact for bf16 checkpoints), q8 (int8: every\n"
         "Linear q8_0), q4 (int4 decoder Linear layers but the first, q8_0 elsewhere: the deployment\n"
         "choice) or q4_0 (every Linear int4); docs/model-format.md, \"Storage policy\""},
        {"tokenizer", "FILE", "embed this tokenizer.json (default: the folder's own)"},
    },
    {"hf_dir", "out.taihri"},
    2,
    "hf_dir is a Hugging Face Qwen3-VL checkpoint folder (config.json, *.safetensors, tokenizer.json);\n"
    "out.taihri must not exist yet or be a file convert wrote: it is never one of the inputs.\n"};

}  // namespace

TAIHRI_COMMAND(convert, kUser, "convert a Hugging Face Qwen3-VL folder into a .taihri model file", kConvertSpec) {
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
