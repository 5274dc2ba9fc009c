// Mirrors transformers' modeling_qwen3_vl.py (Qwen3VLVisionModel and its submodules).
#include "runtime/qwen3vl/vision.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "kernels/attention_q8.h"
#include "kernels/ops.h"
#include "kernels/profile.h"
#include "kernels/thread_pool.h"
#include "taihri/error.h"

namespace taihri {

namespace {

// torch.linspace(start, end, steps)[i] on CPU in float32: the first half counts up from start,
// the second half down from end, so both endpoints are exact.
float torch_linspace(float start, float end, int64_t steps, int64_t i) {
  if (steps == 1) return start;
  const float step = (end - start) / float(steps - 1);
  return i < steps / 2 ? start + step * float(i) : end - step * float(steps - 1 - i);
}

}  // namespace

std::vector<float> interpolate_pos_embed(const float* table, int64_t side, int64_t dim,
                                         const PatchGrid& grid, int64_t merge) {
  validate_grid(grid, merge);
  std::vector<float> out(size_t(grid.patches() * dim));  // [t * h * w, dim], merge order
  const float last = float(side - 1);
  for (int64_t r = 0; r < grid.h; ++r) {
    const float u = torch_linspace(0.0f, last, grid.h, r);
    const int64_t i0 = int64_t(u);
    const int64_t i1 = std::min(i0 + 1, side - 1);
    const float dh = u - float(i0);
    for (int64_t c = 0; c < grid.w; ++c) {
      const float v = torch_linspace(0.0f, last, grid.w, c);
      const int64_t j0 = int64_t(v);
      const int64_t j1 = std::min(j0 + 1, side - 1);
      const float dw = v - float(j0);
      const float w00 = (1.0f - dh) * (1.0f - dw);
      const float w01 = (1.0f - dh) * dw;
      const float w10 = dh * (1.0f - dw);
      const float w11 = dh * dw;
      const float* e00 = table + (i0 * side + j0) * dim;
      const float* e01 = table + (i0 * side + j1) * dim;
      const float* e10 = table + (i1 * side + j0) * dim;
      const float* e11 = table + (i1 * side + j1) * dim;
      for (int64_t f = 0; f < grid.t; ++f) {
        float* dst = out.data() + merge_order_index(grid, merge, f, r, c) * dim;
        for (int64_t d = 0; d < dim; ++d) {
          dst[d] = w00 * e00[d] + w01 * e01[d] + w10 * e10[d] + w11 * e11[d];
        }
      }
    }
  }
  return out;
}

VisionEncoder::Norm VisionEncoder::norm(const NormSpec& spec) const {
  return Norm{weights_.get(spec.weight).data, weights_.get(spec.bias.value()).data};
}

VisionEncoder::Merger VisionEncoder::merger(const MergerTensors& tensors, bool postshuffle_norm) const {
  Merger m;
  m.postshuffle_norm = postshuffle_norm;
  m.norm = norm(tensors.norm);
  m.fc1 = Linear::resolve(weights_, tensors.fc1);
  m.fc2 = Linear::resolve(weights_, tensors.fc2);
  return m;
}

VisionEncoder::VisionEncoder(const Weights& weights)
    : weights_(weights), config_(weights.config().vision) {
  const VisionConfig& c = config_;
  if (c.hidden_size <= 0 || c.num_heads <= 0 || c.hidden_size % c.num_heads) {
    throw Error("vision hidden_size " + std::to_string(c.hidden_size) +
                " is not a positive multiple of num_heads " + std::to_string(c.num_heads));
  }
  head_dim_ = c.hidden_size / c.num_heads;
  if (head_dim_ % 4) {
    throw Error("vision head_dim " + std::to_string(head_dim_) +
                " must be a multiple of 4 for the 2-D rotary embedding");
  }
  const VisionTensors tensors = vision_tensors(c);
  patch_dim_ = tensors.patch_embed.in;
  patch_embed_ = Linear::resolve(weights_, tensors.patch_embed);
  pos_side_ = int64_t(std::lround(std::sqrt(double(c.num_position_embeddings))));
  if (pos_side_ * pos_side_ != c.num_position_embeddings) {
    throw Error("num_position_embeddings " + std::to_string(c.num_position_embeddings) +
                " is not a square grid");
  }
  pos_table_ = weights_.get(tensors.pos_embed).data;
  for (const VisionBlockTensors& t : tensors.blocks) {
    blocks_.push_back({norm(t.norm1), norm(t.norm2), Linear::resolve(weights_, t.qkv),
                       Linear::resolve(weights_, t.proj), Linear::resolve(weights_, t.fc1),
                       Linear::resolve(weights_, t.fc2)});
  }
  merger_ = merger(tensors.merger, false);
  for (size_t j = 0; j < c.deepstack_visual_indexes.size(); ++j) {
    const int64_t index = c.deepstack_visual_indexes[j];
    if (index < 0 || index >= c.depth) {
      throw Error("deepstack_visual_indexes entry " + std::to_string(index) +
                  " is outside the vision depth " + std::to_string(c.depth));
    }
    deepstack_mergers_.push_back(merger(tensors.deepstack_mergers[j], true));
  }
}

namespace {

// The MLPs (blocks and mergers) run in chunks of this many rows: their [rows, 4096]
// intermediate activations were the encoder's largest buffer (54 MB f32 and 13.5 MB int8 at
// 3,300 patches), and a chunk still splits into two GEMM row tasks of many column tiles each.
constexpr int64_t kMlpRows = 512;

// v.data() with room for n floats; v only grows.
float* at_least(std::vector<float>& v, int64_t n) {
  if (v.size() < size_t(n)) v.resize(size_t(n));
  return v.data();
}

}  // namespace

void VisionEncoder::run_linear(const Linear& l, LinearInput& in, const float* x, float* y,
                               int64_t rows, kernels::Activation act) const {
  in.set(x, rows, l.in());
  l.run(in, y, pool_, act);
}

void VisionEncoder::run_mlp(const Linear& fc1, const Linear& fc2, kernels::Activation act, const float* x,
                            float* y, int64_t rows, const MlpStages& stages) const {
  BlockBuffers& buf = buffers_;
  float* inner = at_least(buf.inner, std::min(rows, kMlpRows) * fc1.out());  // [kMlpRows, fc1.out]
  for (int64_t r0 = 0; r0 < rows; r0 += kMlpRows) {
    const int64_t n = std::min(kMlpRows, rows - r0);
    {
      const profile::Scope scope(stages.fc1);
      run_linear(fc1, buf.normed_in, x + r0 * fc1.in(), inner, n, act);
    }
    const profile::Scope scope(stages.fc2);
    run_linear(fc2, buf.inner_in, inner, y + r0 * fc2.out(), n);
  }
}

void VisionEncoder::run_block(const Block& b, std::vector<float>& hidden, int64_t rows,
                              std::span<const PatchGrid> grids, const std::vector<float>& cos,
                              const std::vector<float>& sin) const {
  const int64_t dim = config_.hidden_size;
  const int64_t heads = config_.num_heads;
  const float eps = float(config_.layer_norm_eps);
  // Qwen3VLVisionBlock: hidden + attn(norm1(hidden)), then hidden + mlp(norm2(hidden)).
  BlockBuffers& buf = buffers_;
  float* normed = at_least(buf.normed, rows * dim);  // [rows, dim]
  {
    const profile::Scope scope("layer norms");
    kernels::for_row_chunks(pool_, rows, [&](int64_t r0, int64_t r1) {
      kernels::layernorm(hidden.data() + r0 * dim, b.norm1.weight, b.norm1.bias, normed + r0 * dim, r1 - r0,
                         dim, eps);
    });
  }
  // Qwen3VLVisionAttention: fused qkv, columns [q | k | v], each heads × head_dim.
  float* qkv = at_least(buf.qkv, rows * 3 * dim);  // [rows, 3 * dim]
  {
    const profile::Scope scope("qkv product");
    run_linear(b.qkv, buf.normed_in, normed, qkv, rows);
  }
  // apply_rotary_pos_emb_vision on q and k of every head.
  {
    const profile::Scope scope("rotary embedding");
    kernels::for_row_chunks(pool_, rows, [&](int64_t r0, int64_t r1) {
      for (int64_t r = r0; r < r1; ++r) {
        for (int64_t part = 0; part < 2; ++part) {
          for (int64_t h = 0; h < heads; ++h) {
            kernels::rope_rotate_half(qkv + r * 3 * dim + part * dim + h * head_dim_,
                                      cos.data() + r * head_dim_, sin.data() + r * head_dim_,
                                      head_dim_);
          }
        }
      }
    });
  }
  // Non-causal attention inside each frame of each image (the cu_seqlens segments).
  float* attn = at_least(buf.attn, rows * dim);  // [rows, heads * head_dim]
  const float scale = float(std::pow(double(head_dim_), -0.5));
  int64_t start = 0;
  for (const PatchGrid& g : grids) {
    for (int64_t f = 0; f < g.t; ++f) {
      const int64_t len = g.h * g.w;
      const profile::Scope scope("attention");
      profile::add_ops(4.0 * double(heads) * double(len) * double(len) * double(head_dim_));
      // Quantized models run the scores and the values as int8 products as well (their
      // Linear layers already round the activations so), f32 models the reference's f32.
      const bool int8 = b.qkv.integer_packed();
      auto head = [&](int64_t h) {
        const float* q = qkv + start * 3 * dim + h * head_dim_;
        float* o = attn + start * dim + h * head_dim_;
        if (int8) {
          kernels::attention_q8(q, 3 * dim, q + dim, q + 2 * dim, 3 * dim, o, dim, len, len, head_dim_, scale);
        } else {
          kernels::attention_f32(q, 3 * dim, q + dim, q + 2 * dim, 3 * dim, o, dim, len, len, head_dim_, scale,
                                 false, 0);
        }
      };
      if (pool_) {
        pool_->parallel_for(heads, head);
      } else {
        for (int64_t h = 0; h < heads; ++h) head(h);
      }
      start += len;
    }
  }
  float* projected = at_least(buf.projected, rows * dim);  // [rows, dim]
  {
    const profile::Scope scope("attention output product");
    run_linear(b.proj, buf.attn_in, attn, projected, rows);
  }
  // Qwen3VLVisionMLP: linear_fc2(act(linear_fc1(x))), on norm2 of the residual sum.
  {
    const profile::Scope scope("residual add + layer norm");
    kernels::for_row_chunks(pool_, rows, [&](int64_t r0, int64_t r1) {
      kernels::add_inplace(hidden.data() + r0 * dim, projected + r0 * dim, (r1 - r0) * dim);
      kernels::layernorm(hidden.data() + r0 * dim, b.norm2.weight, b.norm2.bias, normed + r0 * dim, r1 - r0,
                         dim, eps);
    });
  }
  run_mlp(b.fc1, b.fc2, kernels::Activation::GeluTanh, normed, projected, rows,
          {"MLP fc1 + GELU", "MLP fc2"});
  const profile::Scope scope("residual add");
  kernels::for_row_chunks(pool_, rows, [&](int64_t r0, int64_t r1) {
    kernels::add_inplace(hidden.data() + r0 * dim, projected + r0 * dim, (r1 - r0) * dim);
  });
}

std::vector<float> VisionEncoder::run_merger(const Merger& m, const std::vector<float>& hidden,
                                             int64_t rows) const {
  // Qwen3VLVisionPatchMerger: LayerNorm before (merger) or after (deepstack) the view of each
  // 2×2 block of patches as one row, then linear_fc2(GELU(linear_fc1(x))) with exact erf GELU.
  const int64_t dim = config_.hidden_size;
  const int64_t merged = m.fc1.in();
  const int64_t tokens = rows * dim / merged;
  const float eps = float(config_.layer_norm_eps);
  BlockBuffers& buf = buffers_;
  float* normed = at_least(buf.normed, rows * dim);  // [tokens, merged] == [rows, dim]
  {
    const profile::Scope scope("merger layer norms");
    if (m.postshuffle_norm) {
      kernels::layernorm(hidden.data(), m.norm.weight, m.norm.bias, normed, tokens, merged, eps);
    } else {
      kernels::layernorm(hidden.data(), m.norm.weight, m.norm.bias, normed, rows, dim, eps);
    }
  }
  std::vector<float> out(size_t(tokens * m.fc2.out()));  // [tokens, out_hidden]
  run_mlp(m.fc1, m.fc2, kernels::Activation::GeluErf, normed, out.data(), tokens,
          {"merger fc1 + GELU", "merger fc2"});
  return out;
}

VisionFeatures VisionEncoder::encode(const float* pixel_values, int64_t rows,
                                     std::span<const PatchGrid> grids, VisionTrace* trace) const {
  const int64_t dim = config_.hidden_size;
  const int64_t merge = config_.spatial_merge_size;
  if (grids.empty()) throw Error("vision encoder: no image grid given");
  int64_t expected = 0;
  for (const PatchGrid& g : grids) {
    validate_grid(g, merge);
    expected += g.patches();
  }
  if (expected != rows) {
    throw Error("pixel_values has " + std::to_string(rows) +
                " patch rows but the image grids need " + std::to_string(expected));
  }
  // Qwen3VLVisionPatchEmbed: the Conv3d with kernel = stride is a matmul over each patch row.
  std::vector<float> hidden(size_t(rows * dim));  // [rows, dim]
  {
    const profile::Scope scope("patch embedding");
    run_linear(patch_embed_, buffers_.input, pixel_values, hidden.data(), rows);
  }
  if (trace) trace->patch_embed = hidden;
  profile::Scope position_scope("position embedding + rotary tables");

  // Qwen3VLVisionModel.forward: hidden + fast_pos_embed_interpolate, then rot_pos_emb.
  std::vector<float> pos_embeds;  // [rows, dim]
  std::vector<float> angles;      // [rows, head_dim / 2]
  for (const PatchGrid& g : grids) {
    const std::vector<float> p = interpolate_pos_embed(pos_table_, pos_side_, dim, g, merge);
    pos_embeds.insert(pos_embeds.end(), p.begin(), p.end());
    const std::vector<float> a = vision_rotary_angles(g, head_dim_, merge, float(config_.rope_theta));
    angles.insert(angles.end(), a.begin(), a.end());
  }
  kernels::add_inplace(hidden.data(), pos_embeds.data(), rows * dim);
  // emb = cat(angles, angles); position_embeddings = (emb.cos(), emb.sin()).
  const int64_t half = head_dim_ / 2;
  std::vector<float> cos(size_t(rows * head_dim_)), sin(size_t(rows * head_dim_));  // [rows, hd]
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t i = 0; i < head_dim_; ++i) {
      const float a = angles[size_t(r * half + i % half)];
      cos[size_t(r * head_dim_ + i)] = std::cos(a);
      sin[size_t(r * head_dim_ + i)] = std::sin(a);
    }
  }
  position_scope.close();
  if (trace) {
    trace->pos_embeds = std::move(pos_embeds);
    trace->rotary_angles = angles;
    trace->blocks.clear();
  }

  VisionFeatures features;
  features.tokens = rows / (merge * merge);
  features.width = config_.out_hidden_size;
  for (size_t i = 0; i < blocks_.size(); ++i) {
    run_block(blocks_[i], hidden, rows, grids, cos, sin);
    if (trace) trace->blocks.push_back(hidden);
    // DeepStack: the output of block deepstack_visual_indexes[j] goes through merger j.
    for (size_t j = 0; j < config_.deepstack_visual_indexes.size(); ++j) {
      if (config_.deepstack_visual_indexes[j] == int64_t(i)) {
        if (features.deepstack.size() <= j) features.deepstack.resize(j + 1);
        features.deepstack[j] = run_merger(deepstack_mergers_[j], hidden, rows);
      }
    }
  }
  features.image_embeds = run_merger(merger_, hidden, rows);
  return features;
}

}  // namespace taihri
