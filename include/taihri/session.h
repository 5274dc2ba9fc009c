// The library API for robot code: a Session loads a .taihri model once and answers many
// requests (an RGB frame, its intrinsics and an instruction) with metric 3D keypoints.
//
// Threads: a Session may be shared by threads; run() calls are serialised by the Session (one
// request at a time uses all of its worker threads). For parallel requests open one Session per
// thread: they share the mapped model file pages through the OS page cache but nothing else.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "taihri/geometry.h"
#include "taihri/keypoints.h"
#include "taihri/kv_cache.h"
#include "taihri/model_identity.h"

namespace taihri {

struct SessionOptions {
  int threads = 0;       // worker threads for kernels; 0: the physical cores
  bool verbose = false;  // log the kernel paths and model summary to stderr at open
  KvCache kv_cache = KvCache::kModelDefault;
};

// Channel layout of a caller's image buffer.
enum class ImageLayout { kRgb8, kRgba8, kBgr8, kGray8 };

// A view of the caller's pixels; nothing is copied until the request runs.
struct ImageView {
  const uint8_t* data = nullptr;
  int width = 0, height = 0;
  size_t stride = 0;  // bytes per row; 0: tightly packed
  ImageLayout layout = ImageLayout::kRgb8;
};

enum class BoxMode { kOff, kOn, kOptional };

// How a constrained answer chooses a coordinate bin where the vocabulary has whole-bin tokens
// (<0>..<999>): the argmax, as transformers' greedy decoding, or the median of the bins'
// distribution (docs/grammar.md, "Bin decoding"). Elsewhere, and for digit-spelled bins, the
// argmax.
enum class BinDecoding { kModelDefault, kArgmax, kMedian };

struct RequestOptions {
  BoxMode box = BoxMode::kOptional;
  int64_t max_new_tokens = 0;       // 0: the model's generation default
  double repetition_penalty = -1;   // < 0: the model's default (TAIHRI: 1.05); 1 disables it
  int crop = 0;                     // centre crop of the focal-unified image; 0: none
  int64_t min_pixels = 0;           // 0: TAIHRI's limits from the model file
  int64_t max_pixels = 0;
  bool any_order = false;           // requested joints may come in any order
  bool constrained = true;          // grammar-constrained decoding (false: free text)
  bool jump_forward = true;         // run forced tokens in one batched forward pass
  bool sparse_logits = true;        // constrained: compute only the allowed lm_head rows
  BinDecoding bin_decoding = BinDecoding::kModelDefault;  // the model file's task.bin_decoding
};

// What is asked about a frame: either an instruction ("shake my right hand", or the
// keypoint-list template), or joints.
struct Question {
  std::string instruction;
  std::vector<std::string> joints;
  RequestOptions options;  // its crop, min_pixels and max_pixels belong to the frame
};

struct Request {
  ImageView image;
  Intrinsics intrinsics;
  std::string instruction;
  std::vector<std::string> joints;
  RequestOptions options;

  Question question() const { return {instruction, joints, options}; }
};

struct Timings {
  // A reused frame's questions pay neither preprocessing nor the vision encoder (both 0), and
  // their prefill is that of the question alone.
  double preprocess_ms = 0, vision_ms = 0, prefill_ms = 0, decode_ms = 0, total_ms = 0;
  int64_t image_tokens = 0, prompt_tokens = 0, generated_tokens = 0;
  int64_t forward_passes = 0;  // decoder invocations after the prefill
  int64_t sparse_heads = 0;    // passes (the prefill included) whose lm_head ran on allowed rows only
  bool frame_reused = false;   // answered from an EncodedFrame that an earlier question used
};

struct Result {
  KeypointResult keypoints;  // raw text, box, 2D pixels and 3D metres, confidence, problems
  // Per joint of keypoints (same order), each written coordinate's distribution over the bins;
  // empty for free-text decoding, which keeps none.
  std::vector<JointDistributions> distributions;
  InputGeometry geometry;    // how the original image became the model input
  Timings timings;
  std::vector<int> requested_joints;
  ModelIdentity model;       // the model file that answered
};

// A frame encoded once for several questions: focal unification, crop, preprocessing, the
// vision encoder, and the prompt up to the end of the image tokens in the decoder's KV cache.
// Made by Session::encode_frame and valid with that Session only.
class EncodedFrame {
 public:
  ~EncodedFrame();
  const InputGeometry& geometry() const;
  int64_t image_tokens() const;

  struct State;

 private:
  friend class Session;
  explicit EncodedFrame(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

class Session {
 public:
  // Throws taihri::Error for a missing, corrupt or unsupported model file.
  static std::unique_ptr<Session> open(const std::string& model_path, const SessionOptions& options = {});
  ~Session();

  // Throws taihri::Error for bad input (image, intrinsics, unknown joint, empty prompt, a prompt
  // longer than the context). The same as ask(*encode_frame(request), request.question()).
  Result run(const Request& request);

  // Encodes the frame of `request` (its image, intrinsics, and options.crop, min_pixels and
  // max_pixels); its instruction and joints are not read.
  std::shared_ptr<EncodedFrame> encode_frame(const Request& request);
  // Answers one question about the frame, continuing from its prefix in the KV cache (prefilled
  // again only when another frame ran in between). Each answer is token for token the one run()
  // gives for the frame and that question.
  Result ask(EncodedFrame& frame, const Question& question);

  // Human-readable summary of the model and the kernel paths in use.
  std::string describe() const;

  struct Impl;

 private:
  explicit Session(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace taihri
