// taihri bench --model FILE [--image-size WxH] [--prompt-tokens N] [--gen-tokens N] [--threads T]
//              [--json out.json]
// One request on random inputs, timed stage by stage: load (map, resolve tensors, start the
// pool), the vision encoder on an image of the given size, the prefill of its image tokens plus
// N prompt tokens, and N greedy decode steps; then the read bandwidth of this machine, measured in
// the same run (after the peak-memory reading, so its buffer is not counted), and the decode
// roofline: weight bytes one decode step reads against that bandwidth.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/flags.h"
#include "kernels/dispatch.h"
#include "kernels/roofline.h"
#include "kernels/thread_pool.h"
#include "runtime/model_file.h"
#include "runtime/preprocess.h"
#include "runtime/text.h"
#include "runtime/vision.h"
#include "runtime/weights.h"
#include "taihri/error.h"

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / 1024.0;  // Linux reports KiB
}

// "640x480" -> {640, 480}.
std::pair<int, int> parse_size(const std::string& text) {
  const size_t x = text.find('x');
  if (x == std::string::npos) throw taihri::Error("--image-size '" + text + "' is not WxH");
  const long long w = taihri::app::parse_int("--image-size", text.substr(0, x));
  const long long h = taihri::app::parse_int("--image-size", text.substr(x + 1));
  if (w < 1 || h < 1 || w > 8192 || h > 8192) {
    throw taihri::Error("--image-size '" + text + "' is outside 1..8192 per side");
  }
  return {int(w), int(h)};
}

int64_t argmax(const std::vector<float>& row) {
  return int64_t(std::max_element(row.begin(), row.end()) - row.begin());
}

int run_bench(const std::vector<std::string>& args) {
  taihri::app::Flags flags(
      args, {"model", "image-size", "prompt-tokens", "gen-tokens", "threads", "json"}, {"help"});
  if (flags.has("help") || !flags.positionals().empty()) {
    std::fprintf(stderr,
                 "usage: taihri bench --model FILE [--image-size WxH] [--prompt-tokens N]\n"
                 "                    [--gen-tokens N] [--threads T] [--json out.json]\n");
    return flags.has("help") ? 0 : 2;
  }
  const long long prompt_tokens = flags.get_int("prompt-tokens", 512);
  const long long gen_tokens = flags.get_int("gen-tokens", 32);
  const long long threads = flags.get_int("threads", 0);
  if (prompt_tokens < 1 || prompt_tokens > 32768) throw taihri::Error("--prompt-tokens must be 1..32768");
  if (gen_tokens < 1 || gen_tokens > 4096) throw taihri::Error("--gen-tokens must be 1..4096");
  if (threads < 0 || threads > 256) throw taihri::Error("--threads must be 0..256");

  const Clock::time_point load_start = Clock::now();
  const taihri::ModelFile file = taihri::ModelFile::open(flags.require("model"));
  const taihri::Weights weights(file);
  taihri::VisionEncoder vision(weights);
  taihri::TextSession text(weights);
  taihri::kernels::ThreadPool pool{static_cast<int>(threads)};
  vision.set_thread_pool(&pool);
  text.set_thread_pool(&pool);
  const double load_ms = ms_since(load_start);
  const taihri::ModelConfig& config = file.config();

  std::mt19937 rng(1);
  double vision_ms = 0;
  taihri::VisionFeatures image;
  std::vector<taihri::PatchGrid> grids;
  if (const auto size = flags.get("image-size")) {
    const auto [w, h] = parse_size(*size);
    const taihri::ImageSize input = taihri::model_input_size(w, h, config.preprocess);
    const int64_t patch = config.vision.patch_size;
    grids.push_back({1, input.height / patch, input.width / patch});
    std::uniform_real_distribution<float> pixel(-1.0f, 1.0f);
    std::vector<float> pixels(size_t(grids[0].patches() * vision.patch_dim()));
    for (float& p : pixels) p = pixel(rng);
    const Clock::time_point start = Clock::now();
    image = vision.encode(pixels.data(), grids[0].patches(), grids);
    vision_ms = ms_since(start);
  }

  // The prompt: the image's pads, then random ordinary text tokens.
  std::vector<int64_t> ids(size_t(image.tokens), config.tokens.image_token_id);
  std::uniform_int_distribution<int64_t> token(0, std::min<int64_t>(config.text.vocab_size, 151643) - 1);
  for (long long i = 0; i < prompt_tokens; ++i) ids.push_back(token(rng));
  const taihri::RopeIndex rope = taihri::get_rope_index(
      ids, grids, config.vision.spatial_merge_size, config.tokens.image_token_id);
  const Clock::time_point prefill_start = Clock::now();
  std::vector<float> logits = text.prefill(ids, image.tokens ? &image : nullptr, rope);
  const double prefill_ms = ms_since(prefill_start);

  const Clock::time_point decode_start = Clock::now();
  for (long long i = 0; i < gen_tokens; ++i) logits = text.decode_step(argmax(logits));
  const double decode_ms = ms_since(decode_start);
  const double rss_mb = peak_rss_mb();

  const double read_bw_gbs = taihri::kernels::measure_read_bandwidth(&pool);
  const uint64_t decode_bytes = text.decode_weight_bytes();

  nlohmann::ordered_json report;
  report["model"] = file.path();
  report["isa"] = taihri::kernels::isa_name(taihri::kernels::active_isa());
  report["threads"] = pool.size();
  report["image_tokens"] = image.tokens;
  report["prompt_tokens"] = ids.size();
  report["gen_tokens"] = gen_tokens;
  report["load_ms"] = load_ms;
  report["vision_ms"] = vision_ms;
  report["prefill_tok_s"] = double(ids.size()) / (prefill_ms / 1e3);
  report["decode_tok_s"] = double(gen_tokens) / (decode_ms / 1e3);
  report["ttft_ms"] = vision_ms + prefill_ms;
  report["total_ms"] = vision_ms + prefill_ms + decode_ms;
  report["peak_rss_mb"] = rss_mb;
  report["read_bw_gbs"] = read_bw_gbs;
  report["decode_weight_mb"] = double(decode_bytes) / 1e6;
  report["decode_roofline_tok_s"] = read_bw_gbs * 1e9 / double(decode_bytes);
  report["file_mb"] = double(file.file_size()) / 1e6;
  const std::string text_report = report.dump(2);
  std::printf("%s\n", text_report.c_str());
  if (const auto path = flags.get("json")) {
    std::ofstream out(*path);
    out << text_report << "\n";
    if (!out) throw taihri::Error("cannot write " + *path);
  }
  return 0;
}

const taihri::app::CommandRegistrar registrar(
    "bench", "time one request on a model file (load, vision, prefill, decode, roofline)",
    run_bench);

}  // namespace
