// The Qwen3-VL vision encoder (Qwen3VLVisionModel): pixel_values and the patch grid of each image
// in, merged image embeddings and the DeepStack features out. Linear layers run on the f32
// reference path or the packed kernels, whichever the model file stores (runtime/model/linear.h).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "runtime/model/linear.h"
#include "runtime/model/model_config.h"
#include "runtime/model/weights.h"
#include "runtime/qwen3vl/rope.h"

namespace taihri {

struct VisionFeatures {
  int64_t tokens = 0;                         // merged tokens of all images, one per <|image_pad|>
  int64_t width = 0;                          // out_hidden_size
  std::vector<float> image_embeds;            // [tokens, width]
  std::vector<std::vector<float>> deepstack;  // [deepstack indexes][tokens, width]
};

// Intermediate tensors of one encode() call, for verify-fixture and tests (patch order).
struct VisionTrace {
  std::vector<float> patch_embed;          // [patches, hidden]
  std::vector<float> pos_embeds;           // [patches, hidden]
  std::vector<float> rotary_angles;        // [patches, head_dim / 2]
  std::vector<std::vector<float>> blocks;  // [depth][patches, hidden]
};

// Qwen3VLVisionModel.fast_pos_embed_interpolate: the learned table[side * side, dim] bilinearly
// resampled with align_corners=True to the grid's h × w, repeated over t and reordered into
// merge-block order. Returns [t * h * w, dim].
std::vector<float> interpolate_pos_embed(const float* table, int64_t side, int64_t dim,
                                         const PatchGrid& grid, int64_t merge);

class VisionEncoder {
 public:
  // Resolves and shape-checks every vision tensor; `weights` must outlive the encoder.
  explicit VisionEncoder(const Weights& weights);

  // pixel_values[rows, patch_dim()] with rows = sum of grids' patches, each image's rows in
  // merge-block order (the processor's layout). Throws taihri::Error on inconsistent input.
  VisionFeatures encode(const float* pixel_values, int64_t rows, std::span<const PatchGrid> grids,
                        VisionTrace* trace = nullptr) const;

  int64_t patch_dim() const { return patch_dim_; }
  // Threads for the packed matmuls (null: the calling thread); the pool must outlive its use.
  void set_thread_pool(kernels::ThreadPool* pool) { pool_ = pool; }

 private:
  struct Norm {
    const float* weight = nullptr;
    const float* bias = nullptr;
  };
  struct Block {
    Norm norm1, norm2;
    Linear qkv, proj, fc1, fc2;
  };
  struct Merger {
    Norm norm;
    Linear fc1, fc2;
    bool postshuffle_norm = false;  // deepstack mergers normalise after the 2×2 concat
  };

  Norm norm(const NormSpec& spec) const;
  Merger merger(const MergerTensors& tensors, bool postshuffle_norm) const;
  // Buffers of one block, grown to the largest image seen and then reused, so encoding does not
  // allocate (and fault in) tens of megabytes per layer. This makes encode() non-reentrant: one
  // encoder serves one request at a time.
  struct BlockBuffers {
    std::vector<float> normed, qkv, attn, projected, inner;
    LinearInput normed_in, attn_in, inner_in, input;
  };

  void run_linear(const Linear& l, LinearInput& in, const float* x, float* y, int64_t rows,
                  kernels::Activation act = kernels::Activation::None) const;
  // The stage-profile names of an MLP's two products (kernels/profile.h).
  struct MlpStages {
    const char* fc1;
    const char* fc2;
  };
  // y [rows, fc2.out] = fc2(act(fc1(x))) for x [rows, fc1.in], in chunks of rows.
  void run_mlp(const Linear& fc1, const Linear& fc2, kernels::Activation act, const float* x, float* y,
               int64_t rows, const MlpStages& stages) const;
  void run_block(const Block& b, std::vector<float>& hidden, int64_t rows,
                 std::span<const PatchGrid> grids, const std::vector<float>& cos,
                 const std::vector<float>& sin) const;
  std::vector<float> run_merger(const Merger& m, const std::vector<float>& hidden,
                                int64_t rows) const;

  const Weights& weights_;
  kernels::ThreadPool* pool_ = nullptr;
  VisionConfig config_;
  int64_t patch_dim_ = 0;
  int64_t head_dim_ = 0;
  int64_t pos_side_ = 0;
  Linear patch_embed_;
  const float* pos_table_ = nullptr;  // [pos_side * pos_side, hidden]
  std::vector<Block> blocks_;
  Merger merger_;
  std::vector<Merger> deepstack_mergers_;
  mutable BlockBuffers buffers_;
};

}  // namespace taihri
