// `taihri verify-fixture`: runs every stage of the reference path on a golden fixture folder
// (HF model files, image.png, manifest.json, golden .npy files from transformers) and compares
// each stage with its golden tensor.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "runtime/image.h"
#include "runtime/model_file.h"
#include "runtime/text.h"

namespace taihri {

struct VerifyRow {
  std::string stage;     // the golden file's name without .npy (or a short stage name)
  double max_error = 0;  // max abs difference; for ids, the max abs id difference
  double tolerance = 0;
  bool pass = false;
  std::string detail;  // what was compared, or why the row failed
};

struct VerifyOptions {
  // tokenizer.json that builds the prompt; empty: the one embedded in the converted model.
  std::string tokenizer;
  // Decodes an image file (the runtime itself has no codecs: apps and tests pass OpenCV's).
  std::function<RgbImage(const std::string& path)> load_image;
  // The KV cache of the text decoder (kModelDefault: f32 for f32/bf16 files, f16 for q8/q4).
  KvCache kv_cache = KvCache::kModelDefault;
};

// Runs the fixture in `dir` through `model` (the fixture's HF checkpoint, converted by the
// caller) and returns one row per checked stage, in pipeline order. Every .npy in `dir` is
// either checked or reported as a failing "unchecked" row. Throws taihri::Error when the folder
// lacks what every fixture has (image.png, input_ids.npy) or has no tokenizer.
std::vector<VerifyRow> verify_fixture(const std::string& dir, const ModelFile& model,
                                      const VerifyOptions& options);

bool all_pass(const std::vector<VerifyRow>& rows);

// Accuracy of a quantized model on the fixture's prompt (image.png and its prompt, one prefill).
struct QuantizedAccuracy {
  double logits_cosine = 0;  // last-position logits against logits_last.npy
  double top1_agreement = 0;  // share of prompt positions whose argmax is prompt_top20_ids[:, 0]
  int64_t positions = 0;
  KvCache kv_cache = KvCache::kF32;  // the one the figures were measured with
  // Largest golden top-1/top-2 logit gap among the positions whose argmax differs: how big an
  // error the disagreements need (0 when all agree).
  double largest_missed_margin = 0;
};

// Same inputs as verify_fixture; `model` is the fixture converted with quantized weights.
QuantizedAccuracy quantized_accuracy(const std::string& dir, const ModelFile& model,
                                     const VerifyOptions& options);

}  // namespace taihri
