#include "runtime/verify_fixture.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>
#include <set>

#include "runtime/generate.h"
#include "runtime/npy.h"
#include "runtime/preprocess.h"
#include "runtime/text.h"
#include "runtime/vision.h"
#include "runtime/weights.h"
#include "taihri/error.h"
#include "tokenizer/chat_template.h"
#include "tokenizer/tokenizer.h"

namespace taihri {

namespace fs = std::filesystem;

namespace {

// Tolerances of the fixture README ("How to judge a runtime against this fixture").
constexpr double kPixelTol = 1.2e-7;
constexpr double kActivationTol = 1e-4;
constexpr double kLogitTol = 5e-4;
// A top-1/top-2 gap moves by at most twice the score error.
constexpr double kMarginTol = 2 * kLogitTol;

std::string file_stem(const std::string& name) { return name.substr(0, name.size() - 4); }

// The golden files of a folder, each checked at most once; what no check consumed is reported.
class Checker {
 public:
  explicit Checker(const std::string& dir) : dir_(dir) {
    for (const auto& entry : fs::directory_iterator(dir)) {
      const std::string name = entry.path().filename().string();
      if (entry.is_regular_file() && name.size() > 4 && name.ends_with(".npy")) {
        pending_.insert(file_stem(name));
      }
    }
  }

  bool has(const std::string& stem) const { return pending_.count(stem) > 0; }

  NpyArray take(const std::string& stem) {
    pending_.erase(stem);
    return read_npy((fs::path(dir_) / (stem + ".npy")).string());
  }

  void add(VerifyRow row) { rows_.push_back(std::move(row)); }

  void fail(const std::string& stage, double tol, const std::string& detail) {
    add(VerifyRow{stage, std::numeric_limits<double>::infinity(), tol, false, detail});
  }

  // Max abs difference of a float tensor against `stem`.npy, when the fixture has it.
  void floats(const std::string& stem, const std::vector<float>& ours, double tol) {
    if (!has(stem)) return;
    const NpyArray golden = take(stem);
    if (golden.dtype != NpyDtype::Float32) return fail(stem, tol, "golden file is not float32");
    const std::vector<float> ref = golden.to_float32();
    if (ref.size() != ours.size()) {
      return fail(stem, tol,
                  "golden has " + std::to_string(ref.size()) + " values, runtime " +
                      std::to_string(ours.size()));
    }
    double err = 0;
    for (size_t i = 0; i < ref.size(); ++i) {
      const double d = std::fabs(double(ours[i]) - double(ref[i]));
      if (!(d <= err)) err = std::isnan(d) ? std::numeric_limits<double>::infinity() : d;
    }
    add(VerifyRow{stem, err, tol, err <= tol, shape_string(golden.shape)});
  }

  // Exact match of an integer tensor.
  void ints(const std::string& stem, const std::vector<int64_t>& ours) {
    if (!has(stem)) return;
    const NpyArray golden = take(stem);
    if (golden.dtype == NpyDtype::Float32) return fail(stem, 0, "golden file is not integer");
    const std::vector<int64_t> ref = golden.to_int64();
    if (ref.size() != ours.size()) {
      return fail(stem, 0,
                  "golden has " + std::to_string(ref.size()) + " values, runtime " +
                      std::to_string(ours.size()));
    }
    double err = 0;
    int64_t mismatches = 0;
    for (size_t i = 0; i < ref.size(); ++i) {
      if (ref[i] != ours[i]) {
        ++mismatches;
        err = std::max(err, std::fabs(double(ref[i]) - double(ours[i])));
      }
    }
    add(VerifyRow{stem, err, 0, mismatches == 0,
                  shape_string(golden.shape) +
                      (mismatches ? ", " + std::to_string(mismatches) + " differ" : ", exact")});
  }

  // Top-k golden ids and values per row against the runtime's full rows [rows, vocab], by id:
  // the runtime's value at each golden id must be within tol, and no id outside the golden
  // top-k may rank above the golden k-th value by more than tol.
  void top_by_id(const std::string& stage, const std::string& ids_stem,
                 const std::string& values_stem, const std::vector<float>& ours, int64_t vocab,
                 double tol) {
    if (!has(ids_stem) && !has(values_stem)) return;
    if (!has(ids_stem) || !has(values_stem)) {
      take(has(ids_stem) ? ids_stem : values_stem);
      return fail(stage, tol, ids_stem + " and " + values_stem + " come in pairs");
    }
    const NpyArray ids_npy = take(ids_stem);
    const NpyArray values_npy = take(values_stem);
    const std::vector<int64_t> ids = ids_npy.to_int64();
    const std::vector<float> values = values_npy.to_float32();
    if (ids_npy.shape.size() != 2 || ids.size() != values.size()) {
      return fail(stage, tol, "top-k files must both be [rows, k]");
    }
    const int64_t rows = ids_npy.shape[0], k = ids_npy.shape[1];
    if (rows * vocab != int64_t(ours.size())) {
      return fail(stage, tol,
                  "golden has " + std::to_string(rows) + " rows, runtime " +
                      std::to_string(int64_t(ours.size()) / vocab));
    }
    double err = 0;
    for (int64_t r = 0; r < rows; ++r) {
      const float* row = ours.data() + r * vocab;
      std::set<int64_t> golden_ids;
      float golden_min = std::numeric_limits<float>::infinity();
      for (int64_t j = 0; j < k; ++j) {
        const int64_t id = ids[size_t(r * k + j)];
        const float ref = values[size_t(r * k + j)];
        if (id < 0 || id >= vocab) return fail(stage, tol, "golden id out of range");
        golden_ids.insert(id);
        golden_min = std::min(golden_min, ref);
        const double d = std::fabs(double(row[id]) - double(ref));
        err = std::isnan(d) ? std::numeric_limits<double>::infinity() : std::max(err, d);
      }
      std::vector<int64_t> order(static_cast<size_t>(vocab));
      std::iota(order.begin(), order.end(), 0);
      std::partial_sort(order.begin(), order.begin() + k, order.end(),
                        [&](int64_t a, int64_t b) { return row[a] > row[b]; });
      for (int64_t j = 0; j < k; ++j) {
        if (!golden_ids.count(order[size_t(j)])) {
          err = std::max(err, double(row[order[size_t(j)]]) - double(golden_min));
        }
      }
    }
    add(VerifyRow{stage, err, tol, err <= tol,
                  std::to_string(rows) + " rows x top-" + std::to_string(k) + " by id"});
  }

  // Everything no check consumed fails: an unknown golden file means an unverified stage.
  std::vector<VerifyRow> finish() {
    for (const std::string& stem : pending_) {
      fail(stem, 0, "golden file this verifier does not know how to check");
    }
    pending_.clear();
    return std::move(rows_);
  }

 private:
  std::string dir_;
  std::set<std::string> pending_;
  std::vector<VerifyRow> rows_;
};

std::vector<float> row_logsumexp(const std::vector<float>& rows, int64_t vocab) {
  std::vector<float> out;
  for (size_t r = 0; r * size_t(vocab) < rows.size(); ++r) {
    const float* row = rows.data() + r * size_t(vocab);
    const double m = *std::max_element(row, row + vocab);
    double sum = 0;
    for (int64_t i = 0; i < vocab; ++i) sum += std::exp(double(row[i]) - m);
    out.push_back(float(m + std::log(sum)));
  }
  return out;
}

std::vector<float> row_margin(const std::vector<float>& rows, int64_t vocab) {
  std::vector<float> out;
  for (size_t r = 0; r * size_t(vocab) < rows.size(); ++r) {
    std::vector<float> row(rows.begin() + r * size_t(vocab),
                           rows.begin() + (r + 1) * size_t(vocab));
    std::partial_sort(row.begin(), row.begin() + 2, row.end(), std::greater<float>());
    out.push_back(row[0] - row[1]);
  }
  return out;
}

std::vector<float> tail_rows(const std::vector<float>& rows, int64_t vocab, int64_t count) {
  return std::vector<float>(rows.end() - count * vocab, rows.end());
}

nlohmann::json read_manifest(const std::string& dir) {
  const fs::path path = fs::path(dir) / "manifest.json";
  if (!fs::exists(path)) return nlohmann::json::object();
  std::ifstream in(path);
  nlohmann::json manifest = nlohmann::json::parse(in, nullptr, false);
  if (manifest.is_discarded() || !manifest.is_object()) {
    throw Error("manifest.json in " + dir + " is not a JSON object");
  }
  return manifest;
}

// The repetition penalty of generated_ids_<tag>.npy: the manifest's generate_kwargs, else the
// tag's digits read as d.ddd (rep105 -> 1.05, rep130 -> 1.3).
double tag_penalty(const nlohmann::json& manifest, const std::string& tag) {
  const nlohmann::json* g = manifest.contains("generation") ? &manifest["generation"] : nullptr;
  if (g && g->contains(tag) && (*g)[tag].contains("generate_kwargs") &&
      (*g)[tag]["generate_kwargs"].contains("repetition_penalty")) {
    return (*g)[tag]["generate_kwargs"]["repetition_penalty"].get<double>();
  }
  const std::string digits = tag.substr(3);
  if (digits.empty() || !std::all_of(digits.begin(), digits.end(), ::isdigit)) {
    throw Error("cannot tell the repetition penalty of generated_ids_" + tag + ".npy");
  }
  return std::stod(digits.substr(0, 1) + "." + digits.substr(1));
}

// Raw logits of each step of a generation of `reference` tokens, teacher-forced: row 0 is the
// prompt's last row, row s the logits after feeding reference[0..s-1]. [steps, vocab].
std::vector<float> teacher_forced_logits(TextSession& session, int64_t prompt_len,
                                         const std::vector<float>& last_logits,
                                         const std::vector<int64_t>& reference) {
  session.truncate(prompt_len);
  std::vector<float> rows = last_logits;
  for (size_t s = 1; s < reference.size(); ++s) {
    const std::span<const float> next = session.decode_step(reference[s - 1]);
    rows.insert(rows.end(), next.begin(), next.end());
  }
  return rows;
}

tok::Tokenizer load_tokenizer(const ModelFile& model, const std::string& explicit_path) {
  if (!explicit_path.empty()) return tok::Tokenizer::from_json_file(explicit_path);
  if (model.tokenizer_section().empty()) {
    throw Error("the converted model holds no tokenizer: pass --tokenizer <tokenizer.json>");
  }
  return tok::Tokenizer::from_blob(model.tokenizer_section());
}

// The chat text of the fixture's prompt, one <|image_pad|> per image: the manifest's
// tokenizer_check.text, else input_ids decoded with each run of pads collapsed to one.
std::string fixture_prompt_text(const nlohmann::json& manifest,
                                const std::vector<int64_t>& golden_ids,
                                const tok::Tokenizer& tokenizer, int64_t image_token_id) {
  if (manifest.contains("tokenizer_check") && manifest["tokenizer_check"].contains("text")) {
    return manifest["tokenizer_check"]["text"].get<std::string>();
  }
  std::vector<int32_t> collapsed;
  for (size_t i = 0; i < golden_ids.size(); ++i) {
    if (golden_ids[i] == image_token_id && i > 0 && golden_ids[i - 1] == image_token_id) continue;
    collapsed.push_back(int32_t(golden_ids[i]));
  }
  return tokenizer.decode(collapsed);
}

// Splits chat text in the Qwen3-VL layout back into messages (system / user / assistant turns,
// image items where <|vision_start|><|image_pad|><|vision_end|> stands) and rebuilds the ids
// through the chat template with `image_tokens` pads per image.
std::vector<int64_t> chat_prompt_ids(const std::string& text, const tok::Tokenizer& tokenizer,
                                     int32_t image_tokens) {
  const std::string start = "<|im_start|>", end = "<|im_end|>\n";
  const std::string image = "<|vision_start|><|image_pad|><|vision_end|>";
  std::vector<tok::ChatMessage> messages;
  tok::ChatOptions chat_options;
  chat_options.add_generation_prompt = false;
  size_t pos = 0;
  while (pos < text.size()) {
    const size_t role_end = text.find('\n', pos);
    if (text.compare(pos, start.size(), start) != 0 || role_end == std::string::npos) {
      throw Error("fixture prompt is not in the chat layout at byte " + std::to_string(pos));
    }
    const std::string role = text.substr(pos + start.size(), role_end - pos - start.size());
    const size_t close = text.find(end, role_end + 1);
    if (close == std::string::npos) {
      if (role != "assistant" || role_end + 1 != text.size()) {
        throw Error("fixture prompt has an unterminated " + role + " turn");
      }
      chat_options.add_generation_prompt = true;
      break;
    }
    tok::ChatMessage message;
    if (role == "system") {
      message.role = tok::ChatRole::System;
    } else if (role == "user") {
      message.role = tok::ChatRole::User;
    } else if (role == "assistant") {
      message.role = tok::ChatRole::Assistant;
    } else {
      throw Error("fixture prompt has an unknown role '" + role + "'");
    }
    const std::string content = text.substr(role_end + 1, close - role_end - 1);
    for (size_t at = 0; at <= content.size();) {
      const size_t next = content.find(image, at);
      const std::string piece =
          content.substr(at, next == std::string::npos ? std::string::npos : next - at);
      if (!piece.empty()) message.items.push_back(tok::ChatItem::Text(piece));
      if (next == std::string::npos) break;
      message.items.push_back(tok::ChatItem::Image(image_tokens));
      at = next + image.size();
    }
    messages.push_back(std::move(message));
    pos = close + end.size();
  }
  const tok::ChatPrompt prompt = tok::build_chat_prompt(tokenizer, messages, chat_options);
  return std::vector<int64_t>(prompt.ids.begin(), prompt.ids.end());
}

}  // namespace

bool all_pass(const std::vector<VerifyRow>& rows) {
  return !rows.empty() &&
         std::all_of(rows.begin(), rows.end(), [](const VerifyRow& r) { return r.pass; });
}

std::vector<VerifyRow> verify_fixture(const std::string& dir, const ModelFile& model,
                                      const VerifyOptions& options) {
  if (!fs::is_directory(dir)) throw Error("fixture folder " + dir + " does not exist");
  for (const char* required : {"image.png", "input_ids.npy"}) {
    if (!fs::exists(fs::path(dir) / required)) {
      throw Error("fixture folder " + dir + " has no " + required);
    }
  }
  if (!options.load_image) throw Error("verify_fixture needs an image loader");
  const nlohmann::json manifest = read_manifest(dir);
  Checker check(dir);
  const ModelConfig& config = model.config();
  const Weights weights(model);

  // Preprocessing: image.png (and the resize case) through the processor.
  auto preprocess_case = [&](const std::string& prefix) {
    const PixelValues pv = preprocess_image(
        options.load_image((fs::path(dir) / (prefix + "image.png")).string()), config.preprocess);
    check.floats(prefix + "pixel_values", pv.data, kPixelTol);
    check.ints(prefix + "image_grid_thw", {pv.grid_t, pv.grid_h, pv.grid_w});
    return pv;
  };
  const PixelValues pixels = preprocess_case("");
  if (fs::exists(fs::path(dir) / "resize_case_image.png")) preprocess_case("resize_case_");

  // Vision encoder.
  const VisionEncoder encoder(weights);
  const PatchGrid grid{pixels.grid_t, pixels.grid_h, pixels.grid_w};
  VisionTrace vtrace;
  const VisionFeatures image =
      encoder.encode(pixels.data.data(), pixels.num_patches, {&grid, 1}, &vtrace);
  check.floats("vision_patch_embed", vtrace.patch_embed, kActivationTol);
  check.floats("vision_pos_embeds", vtrace.pos_embeds, kActivationTol);
  check.floats("vision_rotary_freqs", vtrace.rotary_angles, kActivationTol);
  for (size_t i = 0; i < vtrace.blocks.size(); ++i) {
    check.floats("vision_block" + std::to_string(i), vtrace.blocks[i], kActivationTol);
  }
  check.floats("vision_image_embeds", image.image_embeds, kActivationTol);
  for (size_t j = 0; j < image.deepstack.size(); ++j) {
    check.floats("vision_deepstack" + std::to_string(j), image.deepstack[j], kActivationTol);
  }

  // Prompt and 3-D positions.
  const std::vector<int64_t> golden_ids =
      read_npy((fs::path(dir) / "input_ids.npy").string()).to_int64();
  const tok::Tokenizer tokenizer = load_tokenizer(model, options.tokenizer);
  const std::vector<int64_t> ids = chat_prompt_ids(
      fixture_prompt_text(manifest, golden_ids, tokenizer, config.tokens.image_token_id), tokenizer,
      int32_t(image.tokens));
  check.ints("input_ids", ids);
  const int64_t merge = config.vision.spatial_merge_size;
  const RopeIndex rope = get_rope_index(ids, {&grid, 1}, merge, config.tokens.image_token_id);
  check.ints("position_ids", rope.positions);
  check.ints("rope_deltas", {rope.rope_delta});

  // Text decoder prefill over the whole prompt.
  const int64_t length = int64_t(ids.size());
  TextSession session(weights, options.kv_cache);
  const int64_t vocab = session.vocab_size();
  TextTrace ttrace;
  const std::vector<float> prompt_logits = session.prefill(ids, &image, rope, length, &ttrace);
  check.floats("text_inputs_embeds", ttrace.inputs_embeds, kActivationTol);
  check.floats("text_rope_cos", ttrace.rope_cos, kActivationTol);
  check.floats("text_rope_sin", ttrace.rope_sin, kActivationTol);
  for (size_t i = 0; i < ttrace.layer_out.size(); ++i) {
    check.floats("text_layer" + std::to_string(i) + "_out", ttrace.layer_out[i], kActivationTol);
    if (i < ttrace.layer_after_deepstack.size()) {
      check.floats("text_layer" + std::to_string(i) + "_after_deepstack",
                   ttrace.layer_after_deepstack[i], kActivationTol);
    }
  }
  check.floats("text_final_hidden", ttrace.final_hidden, kActivationTol);
  const std::vector<float> last_logits = tail_rows(prompt_logits, vocab, 1);
  check.floats("logits_last", last_logits, kLogitTol);
  if (length >= 4) check.floats("logits_last4", tail_rows(prompt_logits, vocab, 4), kLogitTol);
  check.top_by_id("prompt_top20", "prompt_top20_ids", "prompt_top20_logits", prompt_logits, vocab,
                  kLogitTol);
  check.floats("prompt_logsumexp", row_logsumexp(prompt_logits, vocab), kLogitTol);

  // Greedy generations: plain (generated_ids) and one per generated_ids_<tag>.npy.
  std::vector<std::string> tags;
  if (check.has("generated_ids")) tags.push_back("");
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with("generated_ids_rep") && name.ends_with(".npy")) {
      tags.push_back(file_stem(name).substr(std::string("generated_ids_").size()));
    }
  }
  std::sort(tags.begin(), tags.end());
  std::vector<int64_t> plain_tokens;
  for (const std::string& tag : tags) {
    const std::string ids_stem = tag.empty() ? "generated_ids" : "generated_ids_" + tag;
    const std::string step = tag.empty() ? "gen_step" : "gen_" + tag + "_step";
    const double penalty = tag.empty() ? 1.0 : tag_penalty(manifest, tag);
    const std::vector<int64_t> reference =
        read_npy((fs::path(dir) / (ids_stem + ".npy")).string()).to_int64();
    if (reference.empty()) {
      check.fail(ids_stem, 0, "empty reference generation");
      continue;
    }
    if (tag.empty()) plain_tokens = reference;

    GenerateOptions gen;
    gen.max_new_tokens = int64_t(reference.size());
    gen.repetition_penalty = penalty;
    gen.stop_ids = config.generation.eos_token_ids;
    session.truncate(length);
    const Generation generated = generate_greedy(session, ids, last_logits, gen);
    check.ints(ids_stem, generated.tokens);

    // Teacher-forced scores: raw logits on the reference tokens, then the penalty with the
    // reference history.
    std::vector<float> scores = teacher_forced_logits(session, length, last_logits, reference);
    if (penalty != 1.0) {
      std::vector<int64_t> history = ids;
      for (size_t s = 0; s < reference.size(); ++s) {
        apply_repetition_penalty({scores.data() + s * size_t(vocab), size_t(vocab)}, history,
                                 float(penalty));
        history.push_back(reference[s]);
      }
    }
    check.top_by_id(step + "_top20", step + "_top20_ids",
                    step + (tag.empty() ? "_top20_logits" : "_top20_scores"), scores, vocab,
                    kLogitTol);
    check.floats(step + "_margin", row_margin(scores, vocab), kMarginTol);
    check.floats(step + "_logsumexp", row_logsumexp(scores, vocab), kLogitTol);
  }

  // Positions of prompt + generated tokens: get_rope_index on the whole sequence, and the decode
  // rule (index + rope_delta on all axes) the session used for the generated part.
  if (check.has("full_position_ids") && !plain_tokens.empty()) {
    const NpyArray golden = check.take("full_position_ids");
    const std::vector<int64_t> ref = golden.to_int64();
    const int64_t total = golden.shape.empty() ? 0 : golden.shape.back();
    const int64_t extra = total - length;
    if (golden.shape.size() != 3 || golden.shape[0] != 3 || extra < 0 ||
        extra > int64_t(plain_tokens.size())) {
      check.fail("full_position_ids", 0,
                 "golden shape " + shape_string(golden.shape) + " does not extend the prompt");
    } else {
      std::vector<int64_t> full = ids;
      full.insert(full.end(), plain_tokens.begin(), plain_tokens.begin() + extra);
      const RopeIndex full_rope =
          get_rope_index(full, {&grid, 1}, merge, config.tokens.image_token_id);
      int64_t mismatches = 0;
      double err = 0;
      for (int64_t axis = 0; axis < 3; ++axis) {
        for (int64_t i = 0; i < total; ++i) {
          const int64_t want = ref[size_t(axis * total + i)];
          const int64_t by_index = full_rope.positions[size_t(axis * total + i)];
          const int64_t by_decode = i < length ? by_index : i + rope.rope_delta;
          for (int64_t got : {by_index, by_decode}) {
            if (got != want) {
              ++mismatches;
              err = std::max(err, std::fabs(double(got - want)));
            }
          }
        }
      }
      check.add(VerifyRow{"full_position_ids", err, 0, mismatches == 0,
                          shape_string(golden.shape) + ", get_rope_index and decode positions"});
    }
  }
  return check.finish();
}

QuantizedAccuracy quantized_accuracy(const std::string& dir, const ModelFile& model,
                                     const VerifyOptions& options) {
  if (!fs::is_directory(dir)) throw Error("fixture folder " + dir + " does not exist");
  if (!options.load_image) throw Error("quantized_accuracy needs an image loader");
  const nlohmann::json manifest = read_manifest(dir);
  const ModelConfig& config = model.config();
  const Weights weights(model);
  const PixelValues pixels = preprocess_image(
      options.load_image((fs::path(dir) / "image.png").string()), config.preprocess);
  const VisionEncoder encoder(weights);
  const PatchGrid grid{pixels.grid_t, pixels.grid_h, pixels.grid_w};
  const VisionFeatures image = encoder.encode(pixels.data.data(), pixels.num_patches, {&grid, 1});
  const std::vector<int64_t> golden_ids =
      read_npy((fs::path(dir) / "input_ids.npy").string()).to_int64();
  const tok::Tokenizer tokenizer = load_tokenizer(model, options.tokenizer);
  const std::vector<int64_t> ids = chat_prompt_ids(
      fixture_prompt_text(manifest, golden_ids, tokenizer, config.tokens.image_token_id), tokenizer,
      int32_t(image.tokens));
  const RopeIndex rope = get_rope_index(ids, {&grid, 1}, config.vision.spatial_merge_size,
                                        config.tokens.image_token_id);
  const int64_t length = int64_t(ids.size());
  TextSession session(weights, options.kv_cache);
  const int64_t vocab = session.vocab_size();
  const std::vector<float> logits = session.prefill(ids, &image, rope, length);

  const std::vector<float> golden_last =
      read_npy((fs::path(dir) / "logits_last.npy").string()).to_float32();
  if (int64_t(golden_last.size()) != vocab) {
    throw Error("logits_last.npy has " + std::to_string(golden_last.size()) +
                " values, the model's vocabulary is " + std::to_string(vocab));
  }
  const float* last = logits.data() + (length - 1) * vocab;
  double dot = 0, a2 = 0, b2 = 0;
  for (int64_t v = 0; v < vocab; ++v) {
    dot += double(last[v]) * golden_last[size_t(v)];
    a2 += double(last[v]) * last[v];
    b2 += double(golden_last[size_t(v)]) * golden_last[size_t(v)];
  }
  QuantizedAccuracy result;
  result.kv_cache = session.kv_cache_type();
  result.logits_cosine = a2 > 0 && b2 > 0 ? dot / std::sqrt(a2 * b2) : 0;

  const NpyArray top = read_npy((fs::path(dir) / "prompt_top20_ids.npy").string());
  if (top.shape.size() != 2 || top.shape[0] != length) {
    throw Error("prompt_top20_ids.npy is not [" + std::to_string(length) + ", k]");
  }
  const std::vector<int64_t> top_ids = top.to_int64();
  const NpyArray top_logits = read_npy((fs::path(dir) / "prompt_top20_logits.npy").string());
  if (top_logits.shape != top.shape || top.shape[1] < 2) {
    throw Error("prompt_top20_logits.npy does not match prompt_top20_ids.npy");
  }
  const std::vector<float> golden_top = top_logits.to_float32();
  int64_t agree = 0;
  for (int64_t i = 0; i < length; ++i) {
    const float* row = logits.data() + i * vocab;
    const int64_t argmax = int64_t(std::max_element(row, row + vocab) - row);
    if (argmax == top_ids[size_t(i * top.shape[1])]) {
      ++agree;
    } else {
      const size_t at = size_t(i * top.shape[1]);
      result.largest_missed_margin =
          std::max(result.largest_missed_margin, double(golden_top[at] - golden_top[at + 1]));
    }
  }
  result.positions = length;
  result.top1_agreement = double(agree) / double(length);
  return result;
}

}  // namespace taihri
