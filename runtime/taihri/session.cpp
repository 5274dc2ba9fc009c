// One TAIHRI request, end to end (spec/taihri.md): focal unification and crop, Qwen3-VL
// preprocessing with TAIHRI's pixel limits, the vision encoder, the chat prompt, then
// grammar-constrained decoding (runtime/decode/constrained.h) or free text, and the decoding of
// bins to pixels and metres.
#include "taihri/session.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <cmath>
#include <mutex>
#include <sstream>

#include "kernels/dispatch.h"
#include "kernels/thread_pool.h"
#include "runtime/decode/constrained.h"
#include "runtime/decode/generate.h"
#include "runtime/decode/grammar.h"
#include "runtime/image/image.h"
#include "runtime/model/model_file.h"
#include "runtime/image/preprocess.h"
#include "runtime/taihri/input.h"
#include "runtime/qwen3vl/text.h"
#include "runtime/qwen3vl/vision.h"
#include "runtime/model/weights.h"
#include "taihri/error.h"
#include "tokenizer/chat_template.h"
#include "tokenizer/tokenizer.h"

namespace taihri {

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

PixelFormat pixel_format(ImageLayout layout) {
  switch (layout) {
    case ImageLayout::kRgb8: return PixelFormat::Rgb8;
    case ImageLayout::kRgba8: return PixelFormat::Rgba8;
    case ImageLayout::kBgr8: return PixelFormat::Bgr8;
    case ImageLayout::kGray8: return PixelFormat::Gray8;
  }
  throw Error("unknown image layout");
}

int channels(ImageLayout layout) {
  switch (layout) {
    case ImageLayout::kRgb8:
    case ImageLayout::kBgr8: return 3;
    case ImageLayout::kRgba8: return 4;
    case ImageLayout::kGray8: return 1;
  }
  return 0;
}

grammar::BoxMode grammar_box(BoxMode mode) {
  switch (mode) {
    case BoxMode::kOff: return grammar::BoxMode::kOff;
    case BoxMode::kOn: return grammar::BoxMode::kOn;
    case BoxMode::kOptional: return grammar::BoxMode::kOptional;
  }
  return grammar::BoxMode::kOptional;
}

}  // namespace

struct Session::Impl {
  ModelFile file;
  std::unique_ptr<tok::Tokenizer> tokenizer;
  std::unique_ptr<Weights> weights;
  std::unique_ptr<VisionEncoder> vision;
  std::unique_ptr<TextSession> text;
  std::shared_ptr<const grammar::Grammar> grammar;
  std::vector<int16_t> bin_value;  // per id: N of the whole-bin token <N>, or -1
  std::unique_ptr<kernels::ThreadPool> pool;
  std::mutex mutex;
  double load_ms = 0;
  ModelIdentity model;
  uint64_t frames_encoded = 0;
  uint64_t cached_frame = 0;  // the serial of the frame whose prefix the decoder's cache holds

  explicit Impl(ModelFile f) : file(std::move(f)) {}

  std::vector<tok::ChatMessage> chat(int64_t image_tokens, const std::string& prompt_text) const;
  void prefill_prefix(EncodedFrame::State& frame);
  EncodedFrame::State encode_frame(const Request& request);
  Result ask(EncodedFrame::State& frame, const Question& question);
};

Session::Session(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Session::~Session() = default;

std::unique_ptr<Session> Session::open(const std::string& model_path, const SessionOptions& options) {
  auto start = Clock::now();
  if (options.threads < 0) throw Error("threads must not be negative");
  auto impl = std::make_unique<Impl>(ModelFile::open(model_path));
  impl->tokenizer = std::make_unique<tok::Tokenizer>(tok::Tokenizer::from_blob(impl->file.tokenizer_section()));
  const ModelConfig& config = impl->file.config();
  if (impl->tokenizer->size() > config.text.vocab_size) {
    throw Error("model file '" + model_path + "': its tokenizer has more ids than the model has logits");
  }
  impl->weights = std::make_unique<Weights>(impl->file);
  impl->vision = std::make_unique<VisionEncoder>(*impl->weights);
  impl->text = std::make_unique<TextSession>(*impl->weights, options.kv_cache);
  impl->grammar = grammar::Grammar::compile(
      grammar::vocabulary_from_tokenizer(*impl->tokenizer, int32_t(config.text.vocab_size)));
  impl->bin_value = grammar::bin_values(*impl->grammar);
  impl->pool = std::make_unique<kernels::ThreadPool>(options.threads);
  impl->vision->set_thread_pool(impl->pool.get());
  impl->text->set_thread_pool(impl->pool.get());
  char hash[17];
  std::snprintf(hash, sizeof hash, "%016llx", (unsigned long long)content_hash64(impl->file.bytes()));
  impl->model = ModelIdentity{std::filesystem::path(model_path).filename().string(), hash};
  impl->load_ms = ms_since(start);
  std::unique_ptr<Session> session(new Session(std::move(impl)));
  if (options.verbose) std::fprintf(stderr, "%s", session->describe().c_str());
  return session;
}

std::string Session::describe() const {
  const ModelConfig& c = impl_->file.config();
  const auto& g = impl_->grammar->stats();
  std::ostringstream s;
  s << "model: " << impl_->file.path() << " (" << impl_->file.tensors().size() << " tensors, "
    << impl_->file.file_size() / 1000000 << " MB), text " << c.text.num_hidden_layers << "x" << c.text.hidden_size
    << ", vision " << c.vision.depth << "x" << c.vision.hidden_size << ", vocab " << c.text.vocab_size << "\n"
    << kernels::describe_kernels() << "\n"
    << "threads: " << impl_->pool->size() << "\n"
    << "kv cache: " << kv_cache_type_name(impl_->text->kv_cache_type()) << "\n"
    << "grammar: " << g.states << " states, " << g.token_edges << " token edges, " << g.table_bytes / 1024
    << " KiB\n"
    << "bin decoding: " << c.task.bin_decoding
    << (std::count(impl_->bin_value.begin(), impl_->bin_value.end(), int16_t(-1)) ==
                int64_t(impl_->bin_value.size())
            ? " (bins are digit-spelled in this vocabulary: argmax)\n"
            : "\n")
    << "loaded in " << impl_->load_ms << " ms\n";
  return s.str();
}

// The frame's part of every question's prompt: the ids up to the end of its image tokens, their
// positions, and the vision features at its image pads.
struct EncodedFrame::State {
  const Session::Impl* owner = nullptr;
  uint64_t serial = 0;  // which frame the decoder's cache holds (Impl::cached_frame)
  InputGeometry geometry;
  PatchGrid grid;
  VisionFeatures features;
  std::vector<int64_t> prefix;
  double preprocess_ms = 0, vision_ms = 0, prefix_prefill_ms = 0;
  int64_t questions = 0;
};

EncodedFrame::EncodedFrame(std::unique_ptr<State> state) : state_(std::move(state)) {}
EncodedFrame::~EncodedFrame() = default;
const InputGeometry& EncodedFrame::geometry() const { return state_->geometry; }
int64_t EncodedFrame::image_tokens() const { return state_->features.tokens; }

Result Session::run(const Request& request) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  EncodedFrame::State frame = impl_->encode_frame(request);
  return impl_->ask(frame, request.question());
}

std::shared_ptr<EncodedFrame> Session::encode_frame(const Request& request) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return std::shared_ptr<EncodedFrame>(
      new EncodedFrame(std::make_unique<EncodedFrame::State>(impl_->encode_frame(request))));
}

Result Session::ask(EncodedFrame& frame, const Question& question) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  if (frame.state_->owner != impl_.get()) throw Error("the frame was encoded by another session");
  return impl_->ask(*frame.state_, question);
}

std::vector<tok::ChatMessage> Session::Impl::chat(int64_t image_tokens, const std::string& prompt_text) const {
  // spec/taihri.md §3: system prompt, one user turn with the image then the text.
  const ModelConfig& config = file.config();
  std::vector<tok::ChatMessage> messages;
  if (!config.task.system_prompt.empty()) {
    messages.push_back({tok::ChatRole::System, {tok::ChatItem::Text(config.task.system_prompt)}});
  }
  messages.push_back({tok::ChatRole::User,
                      {tok::ChatItem::Image(int32_t(image_tokens)), tok::ChatItem::Text(prompt_text)}});
  return messages;
}

void Session::Impl::prefill_prefix(EncodedFrame::State& frame) {
  const auto start = Clock::now();
  text->truncate(0);
  const RopeIndex rope = get_rope_index(frame.prefix, std::span(&frame.grid, 1), file.config().vision.spatial_merge_size,
                                        file.config().tokens.image_token_id);
  text->run(frame.prefix, &frame.features, rope, TextSession::LogitRequest{0, {}});
  cached_frame = frame.serial;
  frame.prefix_prefill_ms = ms_since(start);
}

EncodedFrame::State Session::Impl::encode_frame(const Request& request) {
  auto start = Clock::now();
  const ModelConfig& config = file.config();
  const RequestOptions& options = request.options;
  const ImageView& view = request.image;
  if (!view.data) throw Error("the request has no image");
  if (view.width <= 0 || view.height <= 0) throw Error("the image has no pixels");
  size_t row_bytes = size_t(view.width) * size_t(channels(view.layout));
  size_t stride = view.stride ? view.stride : row_bytes;
  if (stride < row_bytes) throw Error("the image stride is smaller than a row of pixels");
  validate_intrinsics(request.intrinsics);
  if (options.crop < 0) throw Error("the crop size must not be negative");

  EncodedFrame::State frame;
  frame.owner = this;
  frame.serial = ++frames_encoded;
  // spec/taihri.md §2: focal unification, crop, then Qwen3-VL preprocessing with TAIHRI's limits.
  RgbImage rgb = to_rgb8(PixelBuffer{view.data, view.width, view.height, stride, pixel_format(view.layout)});
  ModelInput input = unify_focal_and_crop(rgb, request.intrinsics, geometry_options(config.task, options.crop));
  frame.geometry = input.geometry;
  int64_t min_pixels = options.min_pixels ? options.min_pixels : config.task.task_min_pixels;
  int64_t max_pixels = options.max_pixels ? options.max_pixels : config.task.task_max_pixels;
  PreprocessConfig pre = with_pixel_limits(config.preprocess, min_pixels, max_pixels);
  PixelValues pixels = preprocess_image(input.image, pre);
  frame.preprocess_ms = ms_since(start);

  auto t_vision = Clock::now();
  frame.grid = PatchGrid{pixels.grid_t, pixels.grid_h, pixels.grid_w};
  frame.features = vision->encode(pixels.data.data(), pixels.num_patches, std::span(&frame.grid, 1));
  frame.vision_ms = ms_since(t_vision);

  // Every question's prompt starts with the same ids up to the image's end: build one with an
  // empty question and keep them.
  const tok::ChatPrompt prompt = tok::build_chat_prompt(*tokenizer, chat(frame.features.tokens, ""));
  const auto end = std::find(prompt.ids.begin(), prompt.ids.end(), int32_t(config.tokens.vision_end_token_id));
  if (end == prompt.ids.end()) throw Error("the chat prompt has no end-of-image token");
  frame.prefix.assign(prompt.ids.begin(), end + 1);
  prefill_prefix(frame);
  return frame;
}

Result Session::Impl::ask(EncodedFrame::State& frame, const Question& question) {
  auto start = Clock::now();
  const ModelConfig& config = file.config();
  const RequestOptions& options = question.options;
  Result result;
  result.geometry = frame.geometry;
  if (options.max_new_tokens < 0) throw Error("max_new_tokens must not be negative");
  if (!question.instruction.empty() && !question.joints.empty()) {
    throw Error("give either an instruction or a joint list, not both");
  }
  std::vector<int> joints;
  std::string prompt_text;
  if (!question.joints.empty()) {
    for (const auto& name : question.joints) joints.push_back(joint_index(name));
    std::vector<int> sorted = joints;
    std::sort(sorted.begin(), sorted.end());
    if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) throw Error("a joint is requested twice");
    prompt_text = keypoint_prompt(joints);
  } else {
    std::string trimmed = question.instruction;
    trimmed.erase(0, trimmed.find_first_not_of(" \t\r\n"));
    if (trimmed.empty()) throw Error("the instruction is empty");
    prompt_text = question.instruction;
    if (auto listed = joints_from_prompt(question.instruction)) joints = *listed;
  }
  result.requested_joints = joints;
  result.model = model;

  const tok::ChatPrompt prompt = tok::build_chat_prompt(*tokenizer, chat(frame.features.tokens, prompt_text));
  std::vector<int64_t> ids(prompt.ids.begin(), prompt.ids.end());
  const int64_t cached = int64_t(frame.prefix.size());
  if (int64_t(ids.size()) <= cached || !std::equal(frame.prefix.begin(), frame.prefix.end(), ids.begin())) {
    throw Error("internal error: the question's prompt does not continue the frame's prefix");
  }
  result.timings.prompt_tokens = int64_t(ids.size());
  result.timings.image_tokens = frame.features.tokens;
  int64_t max_new = options.max_new_tokens ? options.max_new_tokens : config.generation.max_new_tokens;
  if (int64_t(ids.size()) + max_new > config.text.max_position_embeddings) {
    throw Error("the prompt (" + std::to_string(ids.size()) + " tokens) plus " + std::to_string(max_new) +
                " new tokens exceeds the model's context of " + std::to_string(config.text.max_position_embeddings));
  }
  float penalty = float(options.repetition_penalty < 0 ? config.generation.repetition_penalty : options.repetition_penalty);
  if (!(penalty > 0) || !std::isfinite(penalty)) throw Error("the repetition penalty must be positive");

  // The frame's first question reports its preprocessing, vision and prefix prefill; later ones
  // start from the cached prefix (prefilled again if another frame ran in between).
  result.timings.frame_reused = frame.questions++ > 0;
  double prefix_ms = 0;
  double frame_ms = 0;  // spent in encode_frame on this question's behalf
  if (result.timings.frame_reused) {
    if (cached_frame != frame.serial) {
      prefill_prefix(frame);
      prefix_ms = frame.prefix_prefill_ms;
    }
  } else {
    result.timings.preprocess_ms = frame.preprocess_ms;
    result.timings.vision_ms = frame.vision_ms;
    prefix_ms = frame.prefix_prefill_ms;
    frame_ms = frame.preprocess_ms + frame.vision_ms + frame.prefix_prefill_ms;
  }
  text->truncate(cached);
  text->reserve(int64_t(ids.size()) + max_new);
  const RopeIndex rope = rope_tail(
      get_rope_index(ids, std::span(&frame.grid, 1), config.vision.spatial_merge_size, config.tokens.image_token_id),
      cached);
  const std::span<const int64_t> uncached = std::span<const int64_t>(ids).subspan(size_t(cached));
  std::vector<int64_t> generated;
  std::vector<BinDistribution> written_bins;
  if (options.constrained) {
    // The question's prefill is the first pass of the constrained decoder (its logits can be
    // sparse too).
    ConstrainedOptions c;
    c.request.joints = joints;
    c.request.any_order = options.any_order;
    c.request.box = grammar_box(options.box);
    c.request.max_new_tokens = max_new;
    c.repetition_penalty = penalty;
    const BinDecoding bins = options.bin_decoding != BinDecoding::kModelDefault ? options.bin_decoding
                             : config.task.bin_decoding == "median"             ? BinDecoding::kMedian
                                                                                : BinDecoding::kArgmax;
    c.bins = bins == BinDecoding::kMedian ? BinChoice::kMedian : BinChoice::kArgmax;
    c.jump_forward = options.jump_forward;
    c.sparse_logits = options.sparse_logits;
    ConstrainedStats stats;
    ConstrainedAnswer answer = decode_constrained(*text, grammar, bin_value, ids, nullptr, rope, c, stats);
    generated = std::move(answer.tokens);
    written_bins = std::move(answer.bins);
    result.timings.prefill_ms = prefix_ms + stats.prefill_ms;
    result.timings.decode_ms = stats.decode_ms;
    result.timings.forward_passes = stats.forward_passes;
    result.timings.sparse_heads = stats.sparse_heads;
  } else {
    auto t_prefill = Clock::now();
    std::vector<float> logits = text->prefill(uncached, nullptr, rope);
    result.timings.prefill_ms = prefix_ms + ms_since(t_prefill);
    auto t_decode = Clock::now();
    GenerateOptions g;
    g.max_new_tokens = max_new;
    g.repetition_penalty = penalty;
    g.stop_ids = config.generation.eos_token_ids;
    generated = generate_greedy(*text, ids, std::move(logits), g).tokens;
    result.timings.forward_passes = int64_t(generated.size()) - 1;
    result.timings.decode_ms = ms_since(t_decode);
  }
  result.timings.generated_tokens = int64_t(generated.size());

  std::vector<int32_t> out_ids(generated.begin(), generated.end());
  std::string raw = tokenizer->decode(out_ids, false);
  const ParsedAnswer parsed = parse_answer(raw);
  const InteractionVolume volume = interaction_volume(config.task);
  result.keypoints = decode_answer(parsed, raw, result.geometry, volume, joints);
  if (options.constrained) {
    // A constrained answer is canonical, so its bins are the recorded ones one for one; a
    // vocabulary whose tokens hide digits from the recorder leaves the joints without spreads
    // rather than with wrong ones (has_distributions false).
    if (auto by_joint = distributions_of_joints(parsed, result.keypoints, written_bins)) {
      result.distributions = std::move(*by_joint);
      apply_distributions(result.keypoints, result.distributions, result.geometry, volume);
    }
  }
  result.timings.total_ms = frame_ms + ms_since(start);
  return result;
}

}  // namespace taihri
