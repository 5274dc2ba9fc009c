// Mirrors transformers' modeling_qwen3_vl.py (Qwen3VLModel.get_rope_index, Qwen3VLTextModel and
// its submodules, Qwen3VLForConditionalGeneration.lm_head).
#include "runtime/qwen3vl/text.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "kernels/ops.h"
#include "kernels/profile.h"
#include "kernels/thread_pool.h"
#include "taihri/error.h"

namespace taihri {

const char* kv_cache_type_name(KvCache type) { return type == KvCache::kF16 ? "f16" : "f32"; }

KvCache parse_kv_cache_type(const std::string& name) {
  if (name == "f32") return KvCache::kF32;
  if (name == "f16") return KvCache::kF16;
  throw Error("--kv-cache must be f32 or f16, not '" + name + "'");
}

TextSession::TextSession(const Weights& weights, KvCache kv_cache)
    : weights_(weights), config_(weights.config().text), tokens_(weights.config().tokens),
      kv_cache_(kv_cache) {
  const TextConfig& c = config_;
  if (c.num_attention_heads <= 0 || c.num_key_value_heads <= 0 ||
      c.num_attention_heads % c.num_key_value_heads || c.head_dim <= 0 || c.head_dim % 2) {
    throw Error("text attention heads " + std::to_string(c.num_attention_heads) + " / kv heads " +
                std::to_string(c.num_key_value_heads) + " / head_dim " +
                std::to_string(c.head_dim) + " are inconsistent");
  }
  if (c.hidden_act != "silu") throw Error("unsupported text hidden_act '" + c.hidden_act + "'");
  const int64_t d = c.hidden_size;
  vocab_ = c.vocab_size;
  q_dim_ = c.num_attention_heads * c.head_dim;
  kv_dim_ = c.num_key_value_heads * c.head_dim;
  const TextTensors tensors = text_tensors(c);
  const std::string& embed_name = tensors.embed_tokens.name;
  embed_packed_ = weights_.find_packed(embed_name);
  if (embed_packed_) {
    if (embed_packed_->rows() != vocab_ || embed_packed_->cols() != d) {
      throw Error("model tensor " + embed_name + " is not packed as [vocab, hidden]");
    }
  } else {
    embed_tokens_ = weights_.get(tensors.embed_tokens).data;
  }
  if (weights_.contains(tensors.lm_head.weight.name)) {
    lm_head_ = Linear::resolve(weights_, tensors.lm_head);
  } else if (c.tie_word_embeddings) {
    lm_head_ = Linear::resolve(weights_, LinearSpec{tensors.embed_tokens, std::nullopt, vocab_, d});
  } else {
    throw Error(tensors.lm_head.weight.name + " is missing and tie_word_embeddings is false");
  }
  final_norm_ = weights_.get(tensors.norm.weight).data;
  for (const TextLayerTensors& t : tensors.layers) {
    Layer l;
    l.input_norm = weights_.get(t.input_norm.weight).data;
    l.q_proj = Linear::resolve(weights_, t.q_proj);
    l.k_proj = Linear::resolve(weights_, t.k_proj);
    l.v_proj = Linear::resolve(weights_, t.v_proj);
    l.o_proj = Linear::resolve(weights_, t.o_proj);
    l.q_norm = weights_.get(t.q_norm.weight).data;
    l.k_norm = weights_.get(t.k_norm.weight).data;
    l.post_norm = weights_.get(t.post_norm.weight).data;
    l.gate_proj = Linear::resolve(weights_, t.gate_proj);
    l.up_proj = Linear::resolve(weights_, t.up_proj);
    l.down_proj = Linear::resolve(weights_, t.down_proj);
    layers_.push_back(l);
  }
  if (kv_cache_ == KvCache::kModelDefault) {
    kv_cache_ = layers_.front().q_proj.packed() ? KvCache::kF16 : KvCache::kF32;
  }
}

uint64_t TextSession::kv_cache_bytes() const {
  const uint64_t value_bytes = kv_cache_ == KvCache::kF16 ? 2 : 4;
  return 2 * uint64_t(layers_.size()) * uint64_t(cache_len_) * uint64_t(kv_dim_) * value_bytes;
}

uint64_t TextSession::decode_weight_bytes() const {
  uint64_t bytes = lm_head_.weight_bytes();
  for (const Layer& l : layers_) {
    for (const Linear* m : {&l.q_proj, &l.k_proj, &l.v_proj, &l.o_proj, &l.gate_proj, &l.up_proj,
                            &l.down_proj}) {
      bytes += m->weight_bytes();
    }
  }
  return bytes;
}

void TextSession::embed(int64_t id, float* out) const {
  const int64_t d = config_.hidden_size;
  if (embed_packed_) {
    embed_packed_->dequantize_row(id, out);
  } else {
    std::copy_n(embed_tokens_ + id * d, d, out);
  }
}

void TextSession::truncate(int64_t length) {
  if (length < 0 || length > cache_len_) {
    throw Error("cannot truncate a KV cache of " + std::to_string(cache_len_) + " tokens to " +
                std::to_string(length));
  }
  cache_len_ = length;
}

template <class T>
void TextSession::grow(KvSlots<T>& slots, int64_t capacity) {
  const size_t n_slots = layers_.size() * size_t(config_.num_key_value_heads);
  const size_t slot_values = size_t(capacity * config_.head_dim);
  const size_t kept = size_t(cache_len_ * config_.head_dim);
  KvSlots<T> grown{std::unique_ptr<T[]>(new T[n_slots * slot_values]),
                   std::unique_ptr<T[]>(new T[n_slots * slot_values])};
  for (size_t s = 0; s < n_slots && kept; ++s) {
    std::copy_n(slot(slots.k, s), kept, grown.k.get() + s * slot_values);
    std::copy_n(slot(slots.v, s), kept, grown.v.get() + s * slot_values);
  }
  slots = std::move(grown);
}

void TextSession::reserve(int64_t tokens) {
  if (tokens <= kv_capacity_) return;
  if (kv_cache_ == KvCache::kF16) {
    grow(kv_f16_, tokens);
  } else {
    grow(kv_f32_, tokens);
  }
  kv_capacity_ = tokens;
}

namespace {

// v.data() with room for n values; v only grows.
template <class T>
T* at_least(std::vector<T>& v, int64_t n) {
  if (v.size() < size_t(n)) v.resize(size_t(n));
  return v.data();
}

// Writes n rows of head_dim values (row i at src + i * src_stride) into one head's cache slot
// [capacity, head_dim] from row `past` on, converting to f16 where the cache holds it.
void write_rows(float* slot, int64_t past, const float* src, int64_t src_stride, int64_t n, int64_t head_dim) {
  for (int64_t i = 0; i < n; ++i) std::copy_n(src + i * src_stride, head_dim, slot + (past + i) * head_dim);
}

void write_rows(uint16_t* slot, int64_t past, const float* src, int64_t src_stride, int64_t n, int64_t head_dim) {
  for (int64_t i = 0; i < n; ++i) kernels::f32_to_f16_row(src + i * src_stride, slot + (past + i) * head_dim, head_dim);
}

}  // namespace

std::vector<float> TextSession::prefill(std::span<const int64_t> ids, const VisionFeatures* image,
                                        const RopeIndex& rope, int64_t logit_rows,
                                        TextTrace* trace) {
  const std::span<const float> logits = run(ids, image, rope, {logit_rows, {}}, trace);
  return std::vector<float>(logits.begin(), logits.end());
}

std::span<const float> TextSession::run(std::span<const int64_t> ids, const VisionFeatures* image,
                                        const RopeIndex& rope, const LogitRequest& want,
                                        TextTrace* trace) {
  const int64_t n = int64_t(ids.size());
  const int64_t d = config_.hidden_size;
  if (n == 0) throw Error("prefill needs at least one token");
  if (rope.length != n || int64_t(rope.positions.size()) != 3 * n) {
    throw Error("prefill positions do not cover the " + std::to_string(n) + " tokens");
  }
  if (want.rows < 0 || want.rows > n) {
    throw Error("prefill logit_rows must be within 0.." + std::to_string(n));
  }
  if (!want.only_ids.empty() && want.rows != 1) {
    throw Error("sparse logits are for the last token only");
  }
  // Qwen3VLModel.forward: embed_tokens, then masked_scatter of the image embeds at the pads.
  profile::Scope embed_scope("token embedding + image scatter");
  float* hidden = at_least(buffers_.hidden, n * d);  // [n, hidden]
  std::vector<int64_t>& image_rows = buffers_.image_rows;
  image_rows.clear();
  for (int64_t i = 0; i < n; ++i) {
    const int64_t id = ids[size_t(i)];
    if (id < 0 || id >= vocab_) throw Error("token id " + std::to_string(id) + " is out of range");
    embed(id, hidden + i * d);
    if (id == tokens_.image_token_id) image_rows.push_back(i);
  }
  const int64_t image_tokens = image ? image->tokens : 0;
  if (int64_t(image_rows.size()) != image_tokens) {
    throw Error(
        "Image features and image tokens do not match: " + std::to_string(image_rows.size()) +
        " <|image_pad|> tokens, " + std::to_string(image_tokens) + " image embeddings");
  }
  if (image && image_tokens) {
    if (image->width != d) {
      throw Error("image embeddings are " + std::to_string(image->width) +
                  " wide, the text hidden size is " + std::to_string(d));
    }
    if (image->deepstack.size() > layers_.size()) {
      throw Error("more DeepStack features than text layers");
    }
    for (size_t k = 0; k < image_rows.size(); ++k) {
      std::copy_n(image->image_embeds.data() + k * d, d, hidden + image_rows[k] * d);
    }
  }
  embed_scope.close();
  if (trace) trace->inputs_embeds.assign(hidden, hidden + n * d);
  rope_delta_ = rope.rope_delta;
  return forward(n, rope.positions, image_rows, image, want, trace);
}

std::span<const float> TextSession::decode_step(int64_t id) {
  // Qwen3VLModel.forward (cached step): position = cache_position + rope_deltas on all axes.
  const int64_t pos = cache_len_ + rope_delta_;
  RopeIndex rope;
  rope.length = 1;
  rope.rope_delta = rope_delta_;
  rope.positions = {pos, pos, pos};
  return run(std::span(&id, 1), nullptr, rope, {1, {}});
}

void TextSession::attention(const Layer& layer, int64_t index, LinearInput& normed, int64_t n,
                            const float* cos, const float* sin, float* out) {
  const int64_t hd = config_.head_dim;
  const int64_t heads = config_.num_attention_heads;
  const int64_t kv_heads = config_.num_key_value_heads;
  const float eps = float(config_.rms_norm_eps);
  // Qwen3VLTextAttention: q/k projections, per-head q_norm / k_norm, then the rotation.
  float* q = at_least(buffers_.q, n * q_dim_);  // [n, heads * head_dim]
  const bool f16 = kv_cache_ == KvCache::kF16;
  const int64_t past = cache_len_;
  if (past + n > kv_capacity_) reserve(std::max({past + n, 2 * kv_capacity_, int64_t(64)}));
  float* k = at_least(buffers_.k, n * kv_dim_);  // [n, kv_heads * head_dim]
  float* v = at_least(buffers_.v, n * kv_dim_);
  const Linear::Output qkv[] = {{&layer.q_proj, q}, {&layer.k_proj, k}, {&layer.v_proj, v}};
  {
    const profile::Scope scope("q, k, v products");
    Linear::run_together(normed, qkv, pool_);
  }
  profile::Scope rotary_scope("q/k norms + rotary embedding");
  kernels::for_row_chunks(pool_, n, [&](int64_t r0, int64_t r1) {
    kernels::rmsnorm(q + r0 * q_dim_, layer.q_norm, q + r0 * q_dim_, (r1 - r0) * heads, hd, eps);
    kernels::rmsnorm(k + r0 * kv_dim_, layer.k_norm, k + r0 * kv_dim_, (r1 - r0) * kv_heads, hd, eps);
    // apply_rotary_pos_emb.
    for (int64_t i = r0; i < r1; ++i) {
      for (int64_t h = 0; h < heads; ++h) {
        kernels::rope_rotate_half(q + i * q_dim_ + h * hd, cos + i * hd, sin + i * hd, hd);
      }
      for (int64_t h = 0; h < kv_heads; ++h) {
        kernels::rope_rotate_half(k + i * kv_dim_ + h * hd, cos + i * hd, sin + i * hd, hd);
      }
    }
  });
  rotary_scope.close();
  const size_t first_head = size_t(index * kv_heads);
  profile::Scope cache_scope("KV cache write");
  for (int64_t g = 0; g < kv_heads; ++g) {
    const size_t s = first_head + size_t(g);
    if (f16) {
      write_rows(slot(kv_f16_.k, s), past, k + g * hd, kv_dim_, n, hd);
      write_rows(slot(kv_f16_.v, s), past, v + g * hd, kv_dim_, n, hd);
    } else {
      write_rows(slot(kv_f32_.k, s), past, k + g * hd, kv_dim_, n, hd);
      write_rows(slot(kv_f32_.v, s), past, v + g * hd, kv_dim_, n, hd);
    }
  }
  cache_scope.close();
  // eager_attention_forward: causal softmax(q·kᵀ · head_dim^-0.5) v, GQA via repeat_kv.
  profile::Scope attention_scope("attention");
  // Query i sees past + i + 1 keys, in the score and in the value product.
  profile::add_ops(4.0 * double(heads) * double(hd) * (double(n) * double(past) + double(n) * double(n + 1) / 2));
  float* attn = at_least(buffers_.attn, n * q_dim_);  // [n, heads * head_dim]
  const float scale = float(std::pow(double(hd), -0.5));
  const int64_t group = heads / kv_heads;
  // One token sees the whole cache: the group's query heads are one call (rows of head_dim),
  // so each K/V row is read once for all of them. Otherwise one causal call per query head.
  const bool one_token = n == 1;
  auto task = [&](int64_t t) {
    const int64_t h = one_token ? t * group : t;
    const size_t s = first_head + size_t(h / group);
    const int64_t rows = one_token ? group : n;
    const int64_t stride = one_token ? hd : q_dim_;
    if (f16) {
      kernels::attention_f16kv(q + h * hd, stride, slot(kv_f16_.k, s), slot(kv_f16_.v, s), hd, attn + h * hd,
                               stride, rows, past + n, hd, scale, !one_token, past);
    } else {
      kernels::attention_f32(q + h * hd, stride, slot(kv_f32_.k, s), slot(kv_f32_.v, s), hd, attn + h * hd,
                             stride, rows, past + n, hd, scale, !one_token, past);
    }
  };
  const int64_t tasks = one_token ? kv_heads : heads;
  if (pool_) {
    pool_->parallel_for(tasks, task);
  } else {
    for (int64_t t = 0; t < tasks; ++t) task(t);
  }
  attention_scope.close();
  buffers_.attn_in.set(attn, n, q_dim_);
  const profile::Scope scope("attention output product");
  layer.o_proj.run(buffers_.attn_in, out, pool_);
}

std::span<const float> TextSession::forward(int64_t n, std::span<const int64_t> positions,
                                            const std::vector<int64_t>& image_rows,
                                            const VisionFeatures* image, const LogitRequest& want,
                                            TextTrace* trace) {
  const int64_t d = config_.hidden_size;
  const int64_t hd = config_.head_dim;
  const int64_t inter = config_.intermediate_size;
  const float eps = float(config_.rms_norm_eps);
  Buffers& b = buffers_;
  float* hidden = b.hidden.data();               // [n, hidden]
  float* cos = at_least(b.cos, n * hd);          // [n, head_dim]
  float* sin = at_least(b.sin, n * hd);
  {
    const profile::Scope scope("MRoPE tables");
    mrope_cos_sin(positions, n, hd, config_.rope_theta, config_.mrope_section, cos, sin);
  }
  if (trace) {
    trace->rope_cos.assign(cos, cos + n * hd);
    trace->rope_sin.assign(sin, sin + n * hd);
    trace->layer_out.clear();
    trace->layer_after_deepstack.clear();
  }
  float* normed = at_least(b.normed, n * d);     // [n, hidden]
  float* branch = at_least(b.branch, n * d);     // [n, hidden]
  float* gate = at_least(b.gate, n * inter);     // [n, intermediate]
  // [n, intermediate], only where gate and up are not fused (the reference path).
  const bool all_fused = std::all_of(layers_.begin(), layers_.end(), [](const Layer& layer) {
    return Linear::fuses_silu_mul(layer.gate_proj, layer.up_proj);
  });
  float* up = all_fused ? nullptr : at_least(b.up, n * inter);
  for (size_t l = 0; l < layers_.size(); ++l) {
    const Layer& layer = layers_[l];
    // Qwen3VLTextDecoderLayer: pre-norm attention and SwiGLU MLP, each with a residual.
    {
      const profile::Scope scope("RMS norm");
      kernels::for_row_chunks(pool_, n, [&](int64_t r0, int64_t r1) {
        kernels::rmsnorm(hidden + r0 * d, layer.input_norm, normed + r0 * d, r1 - r0, d, eps);
      });
    }
    b.normed_in.set(normed, n, d);
    attention(layer, int64_t(l), b.normed_in, n, cos, sin, branch);
    {
      const profile::Scope scope("residual add + RMS norm");
      kernels::for_row_chunks(pool_, n, [&](int64_t r0, int64_t r1) {
        kernels::add_inplace(hidden + r0 * d, branch + r0 * d, (r1 - r0) * d);
        kernels::rmsnorm(hidden + r0 * d, layer.post_norm, normed + r0 * d, r1 - r0, d, eps);
      });
    }
    b.normed_in.set(normed, n, d);
    {
      const profile::Scope scope("gate, up products + SiLU");
      Linear::run_silu_mul(b.normed_in, layer.gate_proj, layer.up_proj, gate, up, pool_);
    }
    b.inner_in.set(gate, n, inter);
    {
      const profile::Scope scope("down product");
      layer.down_proj.run(b.inner_in, branch, pool_);
    }
    profile::Scope residual_scope("residual add + DeepStack");
    kernels::for_row_chunks(pool_, n, [&](int64_t r0, int64_t r1) {
      kernels::add_inplace(hidden + r0 * d, branch + r0 * d, (r1 - r0) * d);
    });
    if (trace) trace->layer_out.emplace_back(hidden, hidden + n * d);
    // Qwen3VLTextModel._deepstack_process: feature l added at the image positions after layer l.
    if (image && l < image->deepstack.size()) {
      const std::vector<float>& feature = image->deepstack[l];  // [image tokens, hidden]
      for (size_t k = 0; k < image_rows.size(); ++k) {
        kernels::add_inplace(hidden + image_rows[k] * d, feature.data() + k * d, d);
      }
      if (trace) trace->layer_after_deepstack.emplace_back(hidden, hidden + n * d);
    }
  }
  cache_len_ += n;
  if (want.rows == 0 && !trace) return {};
  const profile::Scope scope("final norm + lm_head");
  // Final norm, then lm_head over the rows (or only the ids) whose logits are wanted.
  const int64_t first = trace ? 0 : n - want.rows;
  kernels::rmsnorm(hidden + first * d, final_norm_, normed + first * d, n - first, d, eps);
  if (trace) trace->final_hidden.assign(normed, normed + n * d);
  b.head_in.set(normed + (n - want.rows) * d, want.rows, d);
  if (!want.only_ids.empty()) {
    float* logits = at_least(b.logits, int64_t(want.only_ids.size()));
    lm_head_.run_rows(b.head_in, want.only_ids, logits, pool_);
    return {logits, want.only_ids.size()};
  }
  float* logits = at_least(b.logits, want.rows * vocab_);  // [rows, vocab]
  lm_head_.run(b.head_in, logits, pool_);
  return {logits, size_t(want.rows * vocab_)};
}

}  // namespace taihri
