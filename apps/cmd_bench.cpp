// taihri bench: one request on random inputs, timed stage by stage (docs/performance.md). Vision
// and prefill run twice (the first run of a session also faults in the mapped weights and grows
// the buffers, and is reported apart): load (map, resolve tensors, start the pool), the vision
// encoder on the model input of the given frame, the prefill of its image tokens plus the prompt's
// text tokens, and the answer's greedy decode steps; by default the frame, the prompt and the
// answer length are those of a real three-joint TAIHRI request. Then the read bandwidth of this
// machine, measured in the same run (after the peak-memory reading, so its buffer is not counted),
// and the decode roofline: weight bytes one decode step reads against that bandwidth.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "apps/bench_profile.h"
#include "apps/command.h"
#include "apps/flags.h"
#include "bench/roofline/roofline.h"
#include "kernels/dispatch.h"
#include "kernels/profile.h"
#include "kernels/thread_pool.h"
#include "runtime/decode/generate.h"
#include "runtime/decode/sampling.h"
#include "runtime/model/model_file.h"
#include "runtime/image/preprocess.h"
#include "taihri/camera_info.h"
#include "taihri/geometry.h"
#include "taihri/session.h"
#include "runtime/qwen3vl/text.h"
#include "runtime/qwen3vl/vision.h"
#include "runtime/model/weights.h"
#include "taihri/error.h"
#include "taihri/keypoints.h"
#include "tokenizer/chat_template.h"
#include "tokenizer/tokenizer.h"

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

// The model input of a camera frame: focal unification to the model's unified focal (no crop),
// then the processor's resize under TAIHRI's pixel limits.
taihri::ImageSize camera_model_input(int w, int h, const taihri::Intrinsics& k, const taihri::ModelConfig& config) {
  const taihri::InputGeometry g = taihri::plan_input_geometry(w, h, k, {config.task.unified_focal, 0});
  const taihri::PreprocessConfig pre = taihri::with_pixel_limits(
      config.preprocess, config.task.task_min_pixels, config.task.task_max_pixels);
  return taihri::model_input_size(g.crop.width, g.crop.height, pre);
}

// The frame a default run encodes: the whole 448x448 request of the performance targets.
constexpr taihri::ImageSize kDefaultFrame{448, 448};

// The text a real request adds around its image, and the length of its answer, in this model's
// tokens: a three-joint keypoint question in TAIHRI's chat template, and a box-less three-joint
// answer (each bin written in full, as the stock vocabulary spells it digit by digit).
struct RealRequest {
  int64_t prompt_text_tokens = 0;
  int64_t answer_tokens = 0;
};

RealRequest real_request_tokens(const taihri::ModelFile& file) {
  const taihri::tok::Tokenizer tokenizer = taihri::tok::Tokenizer::from_blob(file.tokenizer_section());
  const std::vector<int> joints = {taihri::joint_index("right_shoulder"), taihri::joint_index("right_elbow"),
                                   taihri::joint_index("right_wrist")};
  std::vector<taihri::tok::ChatMessage> messages;
  const std::string& system = file.config().task.system_prompt;
  if (!system.empty()) messages.push_back({taihri::tok::ChatRole::System, {taihri::tok::ChatItem::Text(system)}});
  messages.push_back({taihri::tok::ChatRole::User,
                      {taihri::tok::ChatItem::Image(1), taihri::tok::ChatItem::Text(taihri::keypoint_prompt(joints))}});
  RealRequest real;
  real.prompt_text_tokens = int64_t(taihri::tok::build_chat_prompt(tokenizer, messages).ids.size()) - 1;
  std::string answer = "<|kpt2d_start|>";
  for (int j : joints) answer += "<|" + std::string(taihri::kJointNames[size_t(j)]) + "|><512>, <384>";
  answer += "<|kpt2d_end|><|kpt3d_start|>";
  for (int j : joints) answer += "<|" + std::string(taihri::kJointNames[size_t(j)]) + "|><512>, <384>, <256>";
  answer += "<|kpt3d_end|><|im_end|>";
  real.answer_tokens = int64_t(tokenizer.encode(answer).size());
  return real;
}

// The peak of the instruction the products use (vpdpbusd, sdot, FMA: bench/roofline), on the
// session's threads, timed in bursts beside the stages it is compared with: this host's peak
// drifts with the load of its neighbours, as its bandwidth does.
class PeakMeter {
 public:
  PeakMeter(taihri::kernels::WeightFormat format, taihri::kernels::ThreadPool* pool)
      : isa_(taihri::kernels::active_isa()), format_(format), pool_(pool) {
    double ops = 0;
    const double s = taihri::roofline::time_peak(isa_, format_, pool_, kCalibrationIterations, &ops);
    iterations_ = s > 0 ? int64_t(double(kCalibrationIterations) * kBurstSeconds / s) : 0;
  }
  // One burst of about kBurstSeconds.
  void burst() {
    if (iterations_ == 0) return;
    double ops = 0;
    seconds_ += taihri::roofline::time_peak(isa_, format_, pool_, iterations_, &ops);
    ops_ += ops;
  }
  double gops() const { return seconds_ > 0 ? ops_ * 1e-9 / seconds_ : 0; }
  const char* instruction() const { return taihri::roofline::peak_instruction(isa_, format_); }

 private:
  static constexpr int64_t kCalibrationIterations = 1'000'000;
  static constexpr double kBurstSeconds = 0.1;
  taihri::kernels::Isa isa_;
  taihri::kernels::WeightFormat format_;
  taihri::kernels::ThreadPool* pool_;
  int64_t iterations_ = 0;
  double seconds_ = 0, ops_ = 0;
};

// The format the encoder's products run in (its first qkv weight): q8_0 and q4_0 share the
// int8 peak, f32 and bf16 models have their own.
taihri::kernels::WeightFormat product_format(const taihri::Weights& weights) {
  const taihri::VisionTensors tensors = taihri::vision_tensors(weights.config().vision);
  const taihri::kernels::PackedWeight* packed = weights.find_packed(tensors.blocks.at(0).qkv.weight.name);
  return packed ? packed->format() : taihri::kernels::WeightFormat::F32;
}

// Runs `stage` with the stage profile reset and on, and returns its wall time in ms; the profile
// then holds its stages and operations.
template <class Fn>
double profiled_ms(Fn&& stage) {
  taihri::profile::reset();
  taihri::profile::set_enabled(true);
  const Clock::time_point start = Clock::now();
  stage();
  const double ms = ms_since(start);
  taihri::profile::set_enabled(false);
  return ms;
}

// llama-bench's kind of table: one row per stage with its time and rate.
void print_table(const nlohmann::ordered_json& r) {
  const std::string isa = r["isa"].get<std::string>();
  std::printf("model %s, isa %s, %d threads, kv cache %s, peak RSS %.0f MB\n\n", r["model"].get<std::string>().c_str(),
              isa.c_str(), r["threads"].get<int>(), r["kv_cache"].get<std::string>().c_str(),
              r["peak_rss_mb"].get<double>());
  std::printf("| %-34s | %10s | %15s |\n", "stage", "ms", "rate");
  std::printf("| %-34s | %10s | %15s |\n", "----------------------------------", "---------:", "--------------:");
  auto row = [](const std::string& stage, double ms, const std::string& rate) {
    std::printf("| %-34s | %10.1f | %15s |\n", stage.c_str(), ms, rate.c_str());
  };
  auto per_s = [](double v, const char* unit) {
    char text[32];
    std::snprintf(text, sizeof text, "%.1f %s", v, unit);
    return std::string(text);
  };
  row("load", r["load_ms"].get<double>(), "");
  if (r.contains("model_input")) {
    row("vision " + r["model_input"].get<std::string>() + " (" + std::to_string(r["image_tokens"].get<int64_t>()) +
            " image tokens)",
        r["vision_ms"].get<double>(), "");
  }
  const double prompt = r["prompt_tokens"].get<double>(), gen = r["gen_tokens"].get<double>();
  const double prefill_ms = prompt / r["prefill_tok_s"].get<double>() * 1e3;
  const double decode_ms = gen / r["decode_tok_s"].get<double>() * 1e3;
  row("prefill pp" + std::to_string(int64_t(prompt)), prefill_ms, per_s(r["prefill_tok_s"].get<double>(), "tok/s"));
  row("decode tg" + std::to_string(int64_t(gen)), decode_ms, per_s(r["decode_tok_s"].get<double>(), "tok/s"));
  row("ttft (vision + prefill)", r["ttft_ms"].get<double>(), "");
  row("total (ttft + decode)", r["total_ms"].get<double>(), "");
  std::printf("\nread bandwidth %.1f GB/s (best %.1f); decode roofline %.1f tok/s, reached %.0f%%\n",
              r["read_bw_gbs"].get<double>(), r["read_bw_best_gbs"].get<double>(),
              r["decode_roofline_tok_s"].get<double>(), 100 * r["decode_roofline_share"].get<double>());
  std::printf("peak %.0f GOP/s (%s); vision %.1f GOP at %.0f%% of it, prefill %.1f GOP at %.0f%%\n",
              r["peak_gops"].get<double>(), r["peak_instruction"].get<std::string>().c_str(),
              r["vision_gop"].get<double>(), 100 * r["vision_peak_share"].get<double>(),
              r["prefill_gop"].get<double>(), 100 * r["prefill_peak_share"].get<double>());
}

// A random RGB frame whose focal unification keeps its size (fx = the unified focal), for the
// whole-request benchmarks.
struct RandomFrame {
  std::vector<uint8_t> rgb;
  taihri::Request request;

  RandomFrame(taihri::ImageSize size, double focal) : rgb(size_t(size.width) * size_t(size.height) * 3) {
    std::mt19937 rng(2);
    std::uniform_int_distribution<int> byte(0, 255);
    for (uint8_t& v : rgb) v = uint8_t(byte(rng));
    request.image = {rgb.data(), int(size.width), int(size.height), 0, taihri::ImageLayout::kRgb8};
    request.intrinsics = {focal, focal, size.width / 2.0, size.height / 2.0};
    request.options.box = taihri::BoxMode::kOff;
  }
};

std::unique_ptr<taihri::Session> open_session(const std::string& model, int threads, taihri::KvCache kv_cache) {
  taihri::SessionOptions options;
  options.threads = threads;
  options.kv_cache = kv_cache;
  return taihri::Session::open(model, options);
}

// `count` three-joint questions on one frame: the first pays for the frame (preprocessing, the
// vision encoder, the prefix prefill), the next continue from its KV cache. Times to the first
// answer token (ttft) and to the whole answer, for the first and the mean of the next.
nlohmann::ordered_json bench_questions(const std::string& model, int threads, taihri::KvCache kv_cache,
                                       taihri::ImageSize size, double focal, int count) {
  const std::unique_ptr<taihri::Session> session = open_session(model, threads, kv_cache);
  RandomFrame frame(size, focal);
  const std::vector<std::vector<std::string>> joint_sets = {
      {"right_shoulder", "right_elbow", "right_wrist"}, {"left_shoulder", "left_elbow", "left_wrist"},
      {"left_hip", "left_knee", "left_ankle"},           {"right_hip", "right_knee", "right_ankle"}};
  // A warm-up request grows the buffers, as a long-running session's first request does.
  frame.request.joints = joint_sets[0];
  session->run(frame.request);
  const std::shared_ptr<taihri::EncodedFrame> encoded = session->encode_frame(frame.request);
  double first_ttft = 0, first_total = 0, next_ttft = 0, next_total = 0;
  for (int i = 0; i < count; ++i) {
    taihri::Question q;
    q.joints = joint_sets[size_t(i) % joint_sets.size()];
    q.options = frame.request.options;
    const taihri::Timings t = session->ask(*encoded, q).timings;
    const double ttft = t.preprocess_ms + t.vision_ms + t.prefill_ms;
    (i == 0 ? first_ttft : next_ttft) += ttft;
    (i == 0 ? first_total : next_total) += t.total_ms;
  }
  next_ttft /= count - 1;
  next_total /= count - 1;
  std::fprintf(stderr, "questions on one frame: first %.1f ms (first token %.1f ms), next %.1f ms (first token %.1f ms, "
               "%.1f%% of the first question)\n", first_total, first_ttft, next_total, next_ttft,
               100 * next_ttft / first_total);
  nlohmann::ordered_json row;
  row["questions"] = count;
  row["first_question_ttft_ms"] = first_ttft;
  row["next_question_ttft_ms"] = next_ttft;
  row["first_question_ms"] = first_total;
  row["next_question_ms"] = next_total;
  row["next_ttft_share_of_first_question"] = next_ttft / first_total;
  return row;
}

// Whole requests on a random image: per joint count and decoder mode, the passes after the
// prefill and the times.
nlohmann::ordered_json bench_answers(const std::string& model, int threads, taihri::KvCache kv_cache,
                                     taihri::ImageSize size, double focal) {
  const std::unique_ptr<taihri::Session> session = open_session(model, threads, kv_cache);
  RandomFrame frame(size, focal);
  struct Mode {
    const char* name;
    bool constrained, jump_forward, sparse_logits;
  };
  const Mode modes[] = {{"token_by_token", true, false, false},
                        {"jump_forward", true, true, false},
                        {"sparse_head", true, false, true},
                        {"jump_forward+sparse_head", true, true, true},
                        {"unconstrained", false, false, false}};
  const std::vector<std::vector<std::string>> answers = {
      {"right_shoulder", "right_elbow", "right_wrist"},
      {"left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist"}};
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  std::fprintf(stderr, "%-7s %-26s %7s %7s %11s %11s %10s %8s\n", "joints", "mode", "tokens", "passes",
               "decode ms", "request ms", "ms/pass", "tok/s");
  for (const auto& joints : answers) {
    int64_t answer_tokens = 0;
    for (const Mode& m : modes) {
      taihri::Request r = frame.request;
      r.joints = joints;
      r.options.constrained = m.constrained;
      r.options.jump_forward = m.jump_forward;
      r.options.sparse_logits = m.sparse_logits;
      // Unconstrained: as many free tokens as the constrained answer had.
      if (!m.constrained) r.options.max_new_tokens = answer_tokens;
      const taihri::Result res = session->run(r);
      const taihri::Timings& t = res.timings;
      if (m.constrained) answer_tokens = t.generated_tokens;
      const double per_pass = t.decode_ms / double(std::max<int64_t>(1, t.forward_passes));
      const double tok_s = double(t.generated_tokens) / (t.decode_ms / 1e3);
      std::fprintf(stderr, "%-7zu %-26s %7lld %7lld %11.1f %11.1f %10.1f %8.1f\n", joints.size(), m.name,
                   (long long)t.generated_tokens, (long long)t.forward_passes, t.decode_ms, t.total_ms,
                   per_pass, tok_s);
      nlohmann::ordered_json row;
      row["joints"] = joints.size();
      row["mode"] = m.name;
      row["generated_tokens"] = t.generated_tokens;
      row["forward_passes"] = t.forward_passes;
      row["sparse_heads"] = t.sparse_heads;
      row["prefill_ms"] = t.prefill_ms;
      row["decode_ms"] = t.decode_ms;
      row["request_ms"] = t.total_ms;
      row["ms_per_pass"] = per_pass;
      row["decode_tok_s"] = tok_s;
      rows.push_back(row);
    }
  }
  return rows;
}

// --threads and --kv-cache; bench prints every stage itself, so --verbose has nothing to add.
std::vector<taihri::app::FlagSpec> bench_session_flags() {
  std::vector<taihri::app::FlagSpec> flags = taihri::app::session_flag_specs();
  std::erase_if(flags, [](const taihri::app::FlagSpec& f) { return f.name == "verbose"; });
  return flags;
}

const taihri::app::CommandSpec kBenchSpec{
    "--model M [--image-size WxH | --camera WxH --fx F | --camera-info FILE | --no-image]\n"
    "    [--prompt-tokens N] [--gen-tokens N] [--answers] [--questions N] [--json OUT] [flags]",
    taihri::app::with_flags(
        {
            {"model", "FILE", "the .taihri model file (bench/make_models.sh writes full-size random ones)", false, 'm'},
            {"image-size", "WxH",
             "the frame, as the processor's resize of a WxH image (default 448x448, focal already unified)"},
            {"camera", "WxH", "or a WxH camera frame at focal --fx, after TAIHRI's focal unification and pixel limits"},
            {"fx", "PX", "the focal length of --camera, in pixels"},
            {"camera-info", "FILE", "or a calibration file with the camera's size (JSON, OpenCV or ROS YAML)"},
            {"no-image", "", "no image: the prefill is the prompt's text tokens alone"},
            {"prompt-tokens", "N",
             "text tokens after the image (default: those of a real three-joint request's prompt,\n"
             "chat template and system prompt included)"},
            {"gen-tokens", "N",
             "decode steps (default: the tokens of a three-joint answer in this model's vocabulary)"},
            {"answers", "",
             "also time whole requests through the session (three and six joints) per decoder mode"},
            {"questions", "N", "also time N (2..64) questions on one encoded frame"},
            {"profile", "",
             "also run the vision encoder and the prefill once more with the stage profile on and\n"
             "print each stage's time, operations and rate (docs/performance.md)"},
            {"json", "OUT", "write the report as JSON there (-: standard output, instead of the table)"},
        },
        bench_session_flags()),
    {},
    0,
    "The table gives each stage's time and rate; ttft is vision + prefill (the first answer token) and\n"
    "total adds the decode. Every figure is also in the JSON (docs/performance.md lists the keys).\n"};

int run_bench(const taihri::app::Flags& flags) {
  if (flags.get("camera").has_value() != flags.get("fx").has_value()) {
    throw taihri::Error("--camera and --fx go together");
  }
  if (flags.has("camera") + flags.has("image-size") + flags.has("camera-info") + flags.has("no-image") > 1) {
    throw taihri::Error("give one of --image-size, --camera, --camera-info and --no-image");
  }
  const long long threads = flags.get_int("threads", 0);
  if (threads < 0 || threads > 256) throw taihri::Error("--threads must be 0..256");
  const long long questions = flags.get_int("questions", 0);
  if (flags.has("questions") && (questions < 2 || questions > 64)) throw taihri::Error("--questions must be 2..64");
  const std::string json_path = flags.get_or("json", "");

  const Clock::time_point load_start = Clock::now();
  const taihri::ModelFile file = taihri::ModelFile::open(flags.require("model"));
  const taihri::Weights weights(file);
  taihri::VisionEncoder vision(weights);
  const std::optional<std::string> kv_flag = flags.get("kv-cache");
  taihri::TextSession text(weights, kv_flag ? taihri::parse_kv_cache_type(*kv_flag) : taihri::KvCache::kModelDefault);
  taihri::kernels::ThreadPool pool{static_cast<int>(threads)};
  vision.set_thread_pool(&pool);
  text.set_thread_pool(&pool);
  const double load_ms = ms_since(load_start);
  const taihri::ModelConfig& config = file.config();
  PeakMeter peak(product_format(weights), &pool);
  const bool profiled = flags.has("profile");
  nlohmann::ordered_json profile_report;
  const RealRequest real = real_request_tokens(file);
  const long long prompt_tokens = flags.get_int("prompt-tokens", real.prompt_text_tokens);
  const long long gen_tokens = flags.get_int("gen-tokens", real.answer_tokens);
  if (prompt_tokens < 1 || prompt_tokens > 32768) throw taihri::Error("--prompt-tokens must be 1..32768");
  if (gen_tokens < 1 || gen_tokens > 4096) throw taihri::Error("--gen-tokens must be 1..4096");

  std::mt19937 rng(1);
  double vision_ms = 0, vision_first_ms = 0, vision_ops = 0;
  taihri::VisionFeatures image;
  std::vector<taihri::PatchGrid> grids;
  std::optional<taihri::ImageSize> input_size;
  if (!flags.has("image-size") && !flags.has("camera") && !flags.has("camera-info") && !flags.has("no-image")) {
    input_size = taihri::model_input_size(kDefaultFrame.width, kDefaultFrame.height, config.preprocess);
  } else if (const auto size = flags.get("image-size")) {
    const auto [w, h] = parse_size(*size);
    input_size = taihri::model_input_size(w, h, config.preprocess);
  } else if (const auto camera = flags.get("camera")) {
    const double fx = taihri::app::parse_double("--fx", *flags.get("fx"));
    if (!(fx > 0) || fx > 1e6) throw taihri::Error("--fx must be a positive focal length in pixels");
    const auto [w, h] = parse_size(*camera);
    input_size = camera_model_input(w, h, {fx, fx, w / 2.0, h / 2.0}, config);
  } else if (const auto path = flags.get("camera-info")) {
    const taihri::CameraInfo info = taihri::load_camera_info(*path);
    if (info.width <= 0 || info.height <= 0) {
      throw taihri::Error(*path + " gives no image size (width and height), which bench needs for the frame");
    }
    input_size = camera_model_input(info.width, info.height, info.intrinsics, config);
  }
  if (input_size) {
    const taihri::ImageSize input = *input_size;
    const int64_t patch = config.vision.patch_size;
    grids.push_back({1, input.height / patch, input.width / patch});
    std::uniform_real_distribution<float> pixel(-1.0f, 1.0f);
    std::vector<float> pixels(size_t(grids[0].patches() * vision.patch_dim()));
    for (float& p : pixels) p = pixel(rng);
    // The first encode also grows the encoder's buffers (page faults) and counts the
    // operations; the second, between two bursts of the peak loop, is what every later request
    // of a session pays.
    const auto encode = [&] { image = vision.encode(pixels.data(), grids[0].patches(), grids); };
    vision_first_ms = profiled_ms(encode);
    vision_ops = taihri::app::profiled_ops();
    peak.burst();
    const Clock::time_point start = Clock::now();
    encode();
    vision_ms = ms_since(start);
    peak.burst();
    if (profiled) profile_report["vision"] = taihri::app::stage_profile(profiled_ms(encode), peak.gops());
  }

  // The prompt: the image's pads, then random ordinary text tokens.
  std::vector<int64_t> ids(size_t(image.tokens), config.tokens.image_token_id);
  std::uniform_int_distribution<int64_t> token(0, std::min<int64_t>(config.text.vocab_size, 151643) - 1);
  for (long long i = 0; i < prompt_tokens; ++i) ids.push_back(token(rng));
  const taihri::RopeIndex rope = taihri::get_rope_index(
      ids, grids, config.vision.spatial_merge_size, config.tokens.image_token_id);
  // As for vision: the first prefill touches the mapped weights and grows the buffers; the KV
  // cache is sized once for the prompt and the generated tokens, as Session::run does.
  text.reserve(int64_t(ids.size()) + gen_tokens);
  std::vector<float> logits;
  // From an empty cache each time.
  const auto prefill = [&] {
    text.truncate(0);
    logits = text.prefill(ids, image.tokens ? &image : nullptr, rope);
  };
  const double prefill_first_ms = profiled_ms(prefill);
  const double prefill_ops = taihri::app::profiled_ops();
  peak.burst();
  const Clock::time_point prefill_start = Clock::now();
  prefill();
  const double prefill_ms = ms_since(prefill_start);
  peak.burst();
  if (profiled) profile_report["prefill"] = taihri::app::stage_profile(profiled_ms(prefill), peak.gops());

  // And for decode: the first run writes cache rows no pass has touched (page faults, 8-15 us
  // each on this project's VM); the second, over the same tokens, is a later request's. A run
  // given a probe reads it after every step, into probe_s.
  double probe_s = 0;
  auto decode = [&](const taihri::roofline::ReadProbe* probe) {
    text.truncate(int64_t(ids.size()));
    double ms = 0;
    std::span<const float> last = logits;
    for (long long i = 0; i < gen_tokens; ++i) {
      const Clock::time_point start = Clock::now();
      last = text.decode_step(taihri::argmax(last));
      ms += ms_since(start);
      if (probe) probe_s += probe->read();
    }
    return ms;
  };
  const double decode_first_ms = decode(nullptr);
  const double decode_ms = decode(nullptr);
  const double rss_mb = peak_rss_mb();

  // The roofline: this host's bandwidth drifts by tens of percent within seconds, so a third
  // decode reads a 256 MiB huge-page buffer after every step, and the decode share divides that
  // run's steps by the same seconds' reads. The best of four reads of 512 MiB is kept beside it.
  double probe_bytes = 0, decode_alternated_ms = 0;
  {
    const taihri::roofline::ReadProbe probe(size_t(256) << 20, &pool);
    decode_alternated_ms = decode(&probe);
    probe_bytes = double(probe.bytes());
  }
  const double read_bw_gbs = probe_bytes * double(gen_tokens) / probe_s * 1e-9;
  const double read_bw_best_gbs = taihri::roofline::measure_read_bandwidth(&pool);
  const uint64_t decode_bytes = text.decode_weight_bytes();
  const double roofline_tok_s = read_bw_gbs * 1e9 / double(decode_bytes);
  const double decode_alternated_tok_s = double(gen_tokens) / (decode_alternated_ms / 1e3);

  nlohmann::ordered_json report;
  report["model"] = file.path();
  report["isa"] = taihri::kernels::isa_name(taihri::kernels::active_isa());
  report["threads"] = pool.size();
  if (input_size) report["model_input"] = std::to_string(input_size->width) + "x" + std::to_string(input_size->height);
  report["image_tokens"] = image.tokens;
  report["prompt_tokens"] = ids.size();
  report["gen_tokens"] = gen_tokens;
  report["load_ms"] = load_ms;
  report["vision_ms"] = vision_ms;
  report["vision_first_ms"] = vision_first_ms;
  report["prefill_tok_s"] = double(ids.size()) / (prefill_ms / 1e3);
  report["prefill_first_tok_s"] = double(ids.size()) / (prefill_first_ms / 1e3);
  report["decode_tok_s"] = double(gen_tokens) / (decode_ms / 1e3);
  report["decode_first_tok_s"] = double(gen_tokens) / (decode_first_ms / 1e3);
  report["kv_cache"] = taihri::kv_cache_type_name(text.kv_cache_type());
  report["kv_cache_mb"] = double(text.kv_cache_bytes()) / 1e6;
  report["ttft_ms"] = vision_ms + prefill_ms;
  report["total_ms"] = vision_ms + prefill_ms + decode_ms;
  report["peak_rss_mb"] = rss_mb;
  report["read_bw_gbs"] = read_bw_gbs;
  report["read_bw_best_gbs"] = read_bw_best_gbs;
  report["decode_weight_mb"] = double(decode_bytes) / 1e6;
  report["decode_roofline_tok_s"] = roofline_tok_s;
  report["decode_alternated_tok_s"] = decode_alternated_tok_s;
  report["decode_roofline_share"] = decode_alternated_tok_s / roofline_tok_s;
  report["file_mb"] = double(file.file_size()) / 1e6;
  report["vision_gop"] = vision_ops * 1e-9;
  report["prefill_gop"] = prefill_ops * 1e-9;
  report["peak_gops"] = peak.gops();
  report["peak_instruction"] = peak.instruction();
  const auto peak_share = [&](double ops, double ms) { return ms > 0 && peak.gops() > 0 ? ops * 1e-9 / (ms / 1e3) / peak.gops() : 0.0; };
  report["vision_peak_share"] = peak_share(vision_ops, vision_ms);
  report["prefill_peak_share"] = peak_share(prefill_ops, prefill_ms);
  if (profiled) report["profile"] = profile_report;
  if (flags.has("answers")) {
    report["answers"] = bench_answers(file.path(), int(threads), text.kv_cache_type(),
                                      input_size.value_or(kDefaultFrame),
                                      config.task.unified_focal);
  }
  if (questions) {
    report["questions"] = bench_questions(file.path(), int(threads), text.kv_cache_type(),
                                          input_size.value_or(kDefaultFrame),
                                          config.task.unified_focal, int(questions));
  }
  if (json_path != "-") {
    print_table(report);
    if (profiled && profile_report.contains("vision")) {
      taihri::app::print_stage_profile("vision encoder", profile_report["vision"]);
    }
    if (profiled) taihri::app::print_stage_profile("prefill", profile_report["prefill"]);
  }
  if (!json_path.empty()) taihri::app::write_output(json_path, report.dump(2) + "\n");
  return 0;
}

}  // namespace

TAIHRI_COMMAND(bench, kUser, "time one request on a model file (load, vision, prefill, decode, roofline)", kBenchSpec) {
  return run_bench(flags);
}
