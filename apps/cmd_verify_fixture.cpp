// taihri verify-fixture <dir> [--tokenizer tokenizer.json]: converts the fixture's HF model in
// memory, runs every stage from image.png on and prints one row per golden tensor. Without
// --tokenizer the fixture's own tokenizer.json is used, else ../../tokenizer/tokenizer.json.
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "apps/command.h"
#include "apps/flags.h"
#include "runtime/image.h"
#include "runtime/verify_fixture.h"
#include "taihri/error.h"
#include "weights_tools/convert.h"

namespace {

taihri::RgbImage load_image(const std::string& path) {
  const cv::Mat decoded = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (decoded.empty()) throw taihri::Error("cannot read image " + path);
  return taihri::from_cv_mat(decoded);
}

int run_verify_fixture(const std::vector<std::string>& args);

// Registered by hand: TAIHRI_COMMAND names commands after identifiers, which cannot hold '-'.
const taihri::app::CommandRegistrar registrar(
    "verify-fixture", "check the forward pass stage by stage against a golden fixture",
    run_verify_fixture);

int run_verify_fixture(const std::vector<std::string>& args) {
  taihri::app::Flags flags(args, {"tokenizer"}, {"help"});
  if (flags.has("help") || flags.positionals().size() != 1) {
    std::fprintf(stderr,
                 "usage: taihri verify-fixture <fixture-dir> [--tokenizer tokenizer.json]\n"
                 "  exits 0 only when every stage is within the fixture's tolerance\n");
    return flags.has("help") ? 0 : 2;
  }
  const std::string dir = flags.positionals()[0];
  taihri::ConvertOptions convert;
  convert.weights = taihri::DType::F32;  // bf16 checkpoints upcast exactly
  convert.tokenizer = flags.get_or("tokenizer", "");
  // Fixtures carry no tokenizer.json; the shared one sits beside the fixtures folder.
  const std::filesystem::path shared_tokenizer =
      std::filesystem::path(dir) / ".." / ".." / "tokenizer" / "tokenizer.json";
  if (std::filesystem::exists(shared_tokenizer))
    convert.fallback_tokenizer = shared_tokenizer.string();
  const taihri::ModelFile model = taihri::convert_hf_in_memory(dir, convert);
  taihri::VerifyOptions options;
  options.load_image = load_image;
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

}  // namespace
