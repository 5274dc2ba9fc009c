// The Qwen3-VL text decoder (Qwen3VLTextModel + lm_head) with an f32 or f16 KV cache; Linear layers run
// on the f32 reference path or the packed kernels, whichever the file stores (runtime/model/linear.h):
// prefill runs a prompt (with image features scattered at the <|image_pad|> positions and the
// DeepStack features added after the first layers), decode_step runs one token.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "runtime/model/linear.h"
#include "runtime/model/model_config.h"
#include "runtime/qwen3vl/rope.h"
#include "runtime/qwen3vl/vision.h"
#include "runtime/model/weights.h"
#include "taihri/kv_cache.h"

namespace taihri {

// Intermediate tensors of one prefill, for verify-fixture and tests.
struct TextTrace {
  std::vector<float> inputs_embeds;                       // [L, hidden]
  std::vector<float> rope_cos, rope_sin;                  // [L, head_dim]
  std::vector<std::vector<float>> layer_out;              // [layers][L, hidden], before DeepStack
  std::vector<std::vector<float>> layer_after_deepstack;  // [deepstack][L, hidden]
  std::vector<float> final_hidden;                        // [L, hidden]
};

// "f32" / "f16" of a resolved KvCache (include/taihri/kv_cache.h).
const char* kv_cache_type_name(KvCache type);
// "f32" / "f16" (--kv-cache); throws taihri::Error otherwise.
KvCache parse_kv_cache_type(const std::string& name);

class TextSession {
 public:
  // Resolves and shape-checks every text tensor; `weights` must outlive the session.
  // kModelDefault: an f16 cache when the decoder's Linear layers are packed (q8/q4 files), f32
  // for f32/bf16 files.
  explicit TextSession(const Weights& weights, KvCache kv_cache = KvCache::kModelDefault);

  // Runs `ids` at the end of the cache. `image` (may be null when no id is an image pad)
  // supplies one embedding row per image_token_id, in order, and its DeepStack features.
  // `rope` holds the positions of these ids ([3, ids.size()]) and the delta kept for
  // decode_step. Returns the logits of the last `logit_rows` ids, [logit_rows, vocab].
  std::vector<float> prefill(std::span<const int64_t> ids, const VisionFeatures* image,
                             const RopeIndex& rope, int64_t logit_rows = 1,
                             TextTrace* trace = nullptr);

  // One token at cache index cache_len(), position cache_len() + rope_delta on all three axes.
  // Returns [vocab] logits in the session's buffer, valid until the next pass.
  std::span<const float> decode_step(int64_t id);

  // Which logits a pass computes: every vocabulary row of the last `rows` ids (none with 0: a
  // prefix kept in the cache for later passes), or, when `only_ids` is not empty, just those ids
  // of the last one (a sparse lm_head: only the weight rows that hold
  // them are read; each value is bit for bit the dense one).
  struct LogitRequest {
    int64_t rows = 1;
    std::span<const int32_t> only_ids;
  };
  // prefill() without copies: the logits ([rows, vocab], or [only_ids.size()]) stay in a buffer
  // of the session, valid until the next pass. Decoding through this allocates nothing once the
  // buffers have seen the largest pass.
  std::span<const float> run(std::span<const int64_t> ids, const VisionFeatures* image,
                             const RopeIndex& rope, const LogitRequest& want,
                             TextTrace* trace = nullptr);

  int64_t cache_len() const { return cache_len_; }
  int64_t rope_delta() const { return rope_delta_; }
  int64_t vocab_size() const { return vocab_; }
  // Threads for the packed matmuls and attention (null: the calling thread).
  void set_thread_pool(kernels::ThreadPool* pool) { pool_ = pool; }
  // Bytes of weights one decode step reads (every matrix once, plus one embedding row).
  uint64_t decode_weight_bytes() const;
  // Drops cached tokens beyond `length` (to re-run generation from the same prompt).
  void truncate(int64_t length);
  // Makes room for `tokens` cached tokens, so passes up to that length allocate nothing. Without
  // it the cache grows by doubling, copying what it holds.
  void reserve(int64_t tokens);
  int64_t kv_capacity() const { return kv_capacity_; }
  KvCache kv_cache_type() const { return kv_cache_; }  // kF32 or kF16
  // Bytes the KV cache holds for its cache_len() tokens.
  uint64_t kv_cache_bytes() const;

 private:
  struct Layer {
    const float* input_norm = nullptr;  // [hidden]
    Linear q_proj;                      // [heads * head_dim, hidden]
    Linear k_proj;                      // [kv_heads * head_dim, hidden]
    Linear v_proj;                      // [kv_heads * head_dim, hidden]
    Linear o_proj;                      // [hidden, heads * head_dim]
    const float* q_norm = nullptr;      // [head_dim]
    const float* k_norm = nullptr;      // [head_dim]
    const float* post_norm = nullptr;   // [hidden]
    Linear gate_proj;                   // [intermediate, hidden]
    Linear up_proj;                     // [intermediate, hidden]
    Linear down_proj;                   // [hidden, intermediate]
  };

  // Runs n tokens whose embeddings are in buffers_.hidden ([n, hidden], overwritten) at
  // positions [3, n]; adds deepstack[l] rows at `image_rows` after layer l.
  std::span<const float> forward(int64_t n, std::span<const int64_t> positions,
                                 const std::vector<int64_t>& image_rows, const VisionFeatures* image,
                                 const LogitRequest& want, TextTrace* trace);
  void attention(const Layer& layer, int64_t index, LinearInput& normed, int64_t n,
                 const float* cos, const float* sin, float* out);

  // Activations of one pass, grown to the largest pass and reused (shapes for n tokens).
  struct Buffers {
    std::vector<float> hidden, normed, branch;  // [n, hidden]
    std::vector<float> gate, up;                // [n, intermediate]
    std::vector<float> q, attn;                 // [n, heads * head_dim]
    std::vector<float> k, v;                    // [n, kv_heads * head_dim], before the cache
    std::vector<float> cos, sin;                // [n, head_dim]
    std::vector<float> logits;                  // [rows, vocab] or [only_ids]
    std::vector<int64_t> image_rows;
    LinearInput normed_in, inner_in, attn_in, head_in;
  };
  void embed(int64_t id, float* out) const;

  const Weights& weights_;
  TextConfig config_;
  SpecialTokens tokens_;
  int64_t vocab_ = 0;
  int64_t q_dim_ = 0;                    // heads * head_dim
  int64_t kv_dim_ = 0;                   // kv_heads * head_dim
  kernels::ThreadPool* pool_ = nullptr;
  // [vocab, hidden]: plain f32 rows, or a packed matrix whose rows are dequantized per token.
  const float* embed_tokens_ = nullptr;
  const kernels::PackedWeight* embed_packed_ = nullptr;
  Linear lm_head_;                       // [vocab, hidden]; embed_tokens when tied
  const float* final_norm_ = nullptr;    // [hidden]
  std::vector<Layer> layers_;
  // K and V caches: per layer and KV head a slot of capacity rows of head_dim values,
  // [layers * kv_heads, capacity, head_dim] (slot layer * kv_heads + head), k after q/k-norm and
  // rotation. Head-major, so the keys one head attends to are contiguous: rows of [cache_len,
  // kv_heads * head_dim] sat 4 KiB apart for the 2B model, one cache miss per key at long
  // contexts. Left uninitialised, so pages past the tokens written are never touched.
  template <class T>
  struct KvSlots {
    std::unique_ptr<T[]> k, v;
  };
  template <class T>
  void grow(KvSlots<T>& slots, int64_t capacity);
  template <class T>
  T* slot(const std::unique_ptr<T[]>& cache, size_t index) const {
    return cache.get() + index * size_t(kv_capacity_ * config_.head_dim);
  }
  KvCache kv_cache_;
  KvSlots<float> kv_f32_;      // kF32
  KvSlots<uint16_t> kv_f16_;   // kF16: IEEE binary16
  int64_t kv_capacity_ = 0;
  int64_t cache_len_ = 0;
  int64_t rope_delta_ = 0;
  Buffers buffers_;
};

}  // namespace taihri
