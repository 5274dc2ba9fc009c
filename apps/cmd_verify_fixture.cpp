// taihri verify-fixture <dir> [--tokenizer tokenizer.json] [--weights q8|q4]: converts the
// fixture's HF model in memory, runs every stage from image.png on and prints one row per golden
// tensor; with --weights it converts to that quantized type and prints the logits' cosine and
// the prompt's top-1 agreement with the golden ones instead, judged by fixed thresholds. Without
// --tokenizer the fixture's own tokenizer.json is used, else ../../tokenizer/tokenizer.json.
#include <cstdio>
#include <filesystem>
#include <string>

#include "apps/command.h"
#include "apps/flags.h"
#include "apps/image_file.h"
#include "runtime/image/image.h"
#include "runtime/fixture/verify_fixture.h"
#include "taihri/error.h"
#include "weights_tools/convert.h"
#include "weights_tools/storage_policy.h"

namespace {

const taihri::app::CommandSpec kVerifyFixtureSpec{
    "<fixture-dir> [--tokenizer tokenizer.json] [--weights q8|q4|q4_0] [--kv-cache f32|f16]",
    {
        {"tokenizer", "FILE",
         "the tokenizer.json (default: the fixture's own, else ../../tokenizer/tokenizer.json from it)"},
        {"weights", "TYPE",
         "convert the fixture's weights to q8, q4 or q4_0 first (default f32: every stage to the\n"
         "fixture's tolerance)"},
        {"kv-cache", "f32|f16", "the text decoder's key/value cache type (default f32)"},
    },
    {"fixture-dir"},
    1,
    "Exits 0 only when every stage is within the fixture's tolerance; with --weights when the last logits'\n"
    "cosine is >= 0.999 (q8) / 0.99 (q4, q4_0) and, for q8, the prompt's top-1 token matches at >= 98% of\n"
    "the positions. A developer tool: the fixtures are transformers' golden outputs (../shared/fixtures).\n"};

}  // namespace

TAIHRI_COMMAND(verify_fixture, kDeveloper, "check the forward pass stage by stage against a golden fixture",
               kVerifyFixtureSpec) {
  const std::string dir = flags.positionals()[0];
  taihri::ConvertOptions convert;
  // f32 by default: bf16 checkpoints upcast exactly.
  convert.weights = taihri::parse_weight_scheme(flags.get_or("weights", "f32"));
  convert.tokenizer = flags.get_or("tokenizer", "");
  // Fixtures carry no tokenizer.json; the shared one sits beside the fixtures folder.
  const std::filesystem::path shared_tokenizer =
      std::filesystem::path(dir) / ".." / ".." / "tokenizer" / "tokenizer.json";
  if (std::filesystem::exists(shared_tokenizer))
    convert.fallback_tokenizer = shared_tokenizer.string();
  const taihri::ModelFile model = taihri::convert_hf_in_memory(dir, convert);
  taihri::VerifyOptions options;
  options.load_image = taihri::app::load_image_file;
  if (const auto kv = flags.get("kv-cache")) options.kv_cache = taihri::parse_kv_cache_type(*kv);
  if (taihri::quantized_scheme(convert.weights)) {
    const bool q8 = convert.weights == taihri::WeightScheme::kQ8;
    const taihri::QuantizedAccuracy acc = taihri::quantized_accuracy(dir, model, options);
    const double min_cosine = q8 ? 0.999 : 0.99;
    const double min_top1 = q8 ? 0.98 : 0.0;
    const bool cosine_ok = acc.logits_cosine >= min_cosine;
    const bool top1_ok = acc.top1_agreement >= min_top1;
    std::printf("weights %s, kv cache %s: logits_last cosine %.6f (>= %.3f: %s), prompt top-1 agreement "
                "%.1f%% of %lld positions (>= %.0f%%: %s); largest golden top-1/top-2 gap "
                "among the disagreements %.4f\n",
                taihri::weight_scheme_name(convert.weights), taihri::kv_cache_type_name(acc.kv_cache), acc.logits_cosine, min_cosine, cosine_ok ? "PASS" : "FAIL",
                100 * acc.top1_agreement, (long long)acc.positions, 100 * min_top1,
                top1_ok ? "PASS" : "FAIL", acc.largest_missed_margin);
    return cosine_ok && top1_ok ? 0 : 1;
  }
  const std::vector<taihri::VerifyRow> rows = taihri::verify_fixture(dir, model, options);
  std::printf("%-32s %12s %10s  %s\n", "stage", "max_abs_err", "tolerance", "result");
  for (const taihri::VerifyRow& row : rows) {
    std::printf("%-32s %12.3g %10.3g  %s  %s\n", row.stage.c_str(), row.max_error, row.tolerance,
                row.pass ? "PASS" : "FAIL", row.detail.c_str());
  }
  const bool ok = taihri::all_pass(rows);
  std::printf("%s: %zu stages\n", ok ? "all PASS" : "FAILED", rows.size());
  return ok ? 0 : 1;
}
