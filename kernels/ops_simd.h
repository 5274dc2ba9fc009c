// The f32 ops of kernels/ops.h written once over an xsimd architecture; ops__<isa>.cpp
// instantiate them with their own batch type and the ISA's f16 <-> f32 conversion of one batch
// (Half: `register_type load(const uint16_t*)`, `void store(register_type, uint16_t*)`, exact
// IEEE conversions with rounding to nearest even). Included only by those files; everything is
// in an anonymous namespace so no instantiation is shared between files with different ISA flags.
#pragma once

#include <xsimd/xsimd.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "kernels/ops.h"
#include "kernels/ops_generic.h"
#include "kernels/ops_table.h"

namespace taihri::kernels {
namespace {

template <class Arch, class Half>
struct SimdOps {
  using B = xsimd::batch<float, Arch>;
  static constexpr int64_t W = int64_t(B::size);

  // One batch of K/V values, stored as f32 or f16.
  static B load(const float* p) { return B::load_unaligned(p); }
  static B load(const uint16_t* p) { return B(Half::load(p)); }
  static float widen(float v) { return v; }
  static float widen(uint16_t v) { return f16_to_f32(v); }

  static void f32_to_f16_row(const float* src, uint16_t* dst, int64_t n) {
    int64_t i = 0;
    for (; i + W <= n; i += W) Half::store(B::load_unaligned(src + i), dst + i);
    for (; i < n; ++i) dst[i] = f32_to_f16(src[i]);
  }

  // f over x[0..n) in place; the tail goes through a zero-padded batch.
  template <class F>
  static void map(float* x, int64_t n, F f) {
    int64_t i = 0;
    for (; i + W <= n; i += W) f(B::load_unaligned(x + i)).store_unaligned(x + i);
    if (i < n) {
      alignas(64) float buf[W] = {};
      std::copy(x + i, x + n, buf);
      f(B::load_unaligned(buf)).store_unaligned(buf);
      std::copy(buf, buf + (n - i), x + i);
    }
  }

  // out[r][c] = a[r]·b[c] over n for R x C pairs at once, each summed in one order whatever R
  // and C (two vector chains, then the tail): R * C * 2 independent chains sharing each load,
  // and dot() is the 1 x 1 case, so a blocked product gives each output a single dot's bits.
  template <int R, int C, class T>
  static void dots(const float* const* a, const T* const* b, int64_t n, float (&out)[R][C]) {
    B acc0[R][C], acc1[R][C];
    for (int r = 0; r < R; ++r) {
      for (int c = 0; c < C; ++c) acc0[r][c] = acc1[r][c] = B(0.0f);
    }
    int64_t i = 0;
    for (; i + 2 * W <= n; i += 2 * W) {
      B b0[C], b1[C];
      for (int c = 0; c < C; ++c) {
        b0[c] = load(b[c] + i);
        b1[c] = load(b[c] + i + W);
      }
      for (int r = 0; r < R; ++r) {
        const B a0 = B::load_unaligned(a[r] + i), a1 = B::load_unaligned(a[r] + i + W);
        for (int c = 0; c < C; ++c) {
          acc0[r][c] = xsimd::fma(a0, b0[c], acc0[r][c]);
          acc1[r][c] = xsimd::fma(a1, b1[c], acc1[r][c]);
        }
      }
    }
    for (; i + W <= n; i += W) {
      for (int r = 0; r < R; ++r) {
        for (int c = 0; c < C; ++c) acc0[r][c] = xsimd::fma(B::load_unaligned(a[r] + i), load(b[c] + i), acc0[r][c]);
      }
    }
    for (int r = 0; r < R; ++r) {
      for (int c = 0; c < C; ++c) {
        float s = xsimd::reduce_add(acc0[r][c] + acc1[r][c]);
        for (int64_t k = i; k < n; ++k) s += a[r][k] * widen(b[c][k]);
        out[r][c] = s;
      }
    }
  }

  template <class T>
  static float dot(const float* a, const T* b, int64_t n) {
    float s[1][1];
    dots<1, 1>(&a, &b, n, s);
    return s[0][0];
  }

  static float sum_squares(const float* x, int64_t n) { return dot(x, x, n); }

  static void rmsnorm(const float* x, const float* weight, float* y, int64_t rows, int64_t dim, float eps) {
    for (int64_t r = 0; r < rows; ++r) {
      const float* xr = x + r * dim;
      float* yr = y + r * dim;
      const B inv(1.0f / std::sqrt(sum_squares(xr, dim) / float(dim) + eps));
      int64_t i = 0;
      for (; i + W <= dim; i += W) {
        (B::load_unaligned(weight + i) * (B::load_unaligned(xr + i) * inv)).store_unaligned(yr + i);
      }
      for (; i < dim; ++i) yr[i] = weight[i] * (xr[i] * inv.get(0));
    }
  }

  static void layernorm(const float* x, const float* weight, const float* bias, float* y, int64_t rows,
                        int64_t dim, float eps) {
    for (int64_t r = 0; r < rows; ++r) {
      const float* xr = x + r * dim;
      float* yr = y + r * dim;
      B s(0.0f);
      int64_t i = 0;
      for (; i + W <= dim; i += W) s += B::load_unaligned(xr + i);
      float sum = xsimd::reduce_add(s);
      for (; i < dim; ++i) sum += xr[i];
      const float mean = sum / float(dim);
      const B mb(mean);
      B v(0.0f);
      for (i = 0; i + W <= dim; i += W) {
        const B d = B::load_unaligned(xr + i) - mb;
        v = xsimd::fma(d, d, v);
      }
      float var = xsimd::reduce_add(v);
      for (; i < dim; ++i) var += (xr[i] - mean) * (xr[i] - mean);
      const float inv_std = 1.0f / std::sqrt(var / float(dim) + eps);
      const B ib(inv_std);
      for (i = 0; i + W <= dim; i += W) {
        const B t = (B::load_unaligned(xr + i) - mb) * ib;
        xsimd::fma(t, B::load_unaligned(weight + i), B::load_unaligned(bias + i)).store_unaligned(yr + i);
      }
      for (; i < dim; ++i) yr[i] = (xr[i] - mean) * inv_std * weight[i] + bias[i];
    }
  }

  static void softmax(float* x, int64_t n) {
    if (n <= 0) return;
    float max_v = -std::numeric_limits<float>::infinity();
    int64_t i = 0;
    B mv(max_v);
    for (; i + W <= n; i += W) mv = xsimd::max(mv, B::load_unaligned(x + i));
    max_v = xsimd::reduce_max(mv);
    for (; i < n; ++i) max_v = std::max(max_v, x[i]);
    const B mb(max_v);
    B sb(0.0f);
    for (i = 0; i + W <= n; i += W) {
      const B e = xsimd::exp(B::load_unaligned(x + i) - mb);
      e.store_unaligned(x + i);
      sb += e;
    }
    float sum = xsimd::reduce_add(sb);
    for (; i < n; ++i) {
      x[i] = std::exp(x[i] - max_v);
      sum += x[i];
    }
    const float inv = 1.0f / sum;
    map(x, n, [&](B v) { return v * B(inv); });
  }

  // exp_poly_generic on a batch.
  static B exp_poly(B t) {
    const B x = xsimd::clip(t, B(kExpFloor), B(kExpCeiling)) * B(float(M_LOG2E));
    const B n = xsimd::nearbyint(x);
    const B f = x - n;
    B p(kExp2Taylor[6]);
    for (int i = 5; i >= 0; --i) p = xsimd::fma(p, f, B(kExp2Taylor[i]));
    return xsimd::ldexp(p, xsimd::nearbyint_as_int(n));
  }

  static float exp_minus_max(float* x, int64_t n) {
    if (n <= 0) return 0.0f;
    int64_t i = 0;
    B mv(-std::numeric_limits<float>::infinity());
    for (; i + W <= n; i += W) mv = xsimd::max(mv, B::load_unaligned(x + i));
    float max_v = xsimd::reduce_max(mv);
    for (; i < n; ++i) max_v = std::max(max_v, x[i]);
    const B mb(max_v);
    B sb(0.0f);
    for (i = 0; i + W <= n; i += W) {
      const B e = exp_poly(B::load_unaligned(x + i) - mb);
      e.store_unaligned(x + i);
      sb += e;
    }
    float sum = xsimd::reduce_add(sb);
    for (; i < n; ++i) {
      x[i] = exp_poly_generic(x[i] - max_v);
      sum += x[i];
    }
    return sum;
  }

  static void gelu_tanh(float* x, int64_t n) {
    // As gelu_tanh_generic: v / (1 + e^(-2u)), e^t from exp_poly.
    const B minus_two_beta(float(-M_SQRT2 * M_2_SQRTPI)), kappa(0.044715f), one(1.0f);
    map(x, n, [&](B v) { return v / (one + exp_poly(minus_two_beta * xsimd::fma(kappa * v, v * v, v))); });
  }

  static void gelu_erf(float* x, int64_t n) {
    const B r(float(M_SQRT1_2)), half(0.5f), one(1.0f);
    map(x, n, [&](B v) { return half * v * (one + xsimd::erf(v * r)); });
  }

  static B silu_batch(B v) { return v / (B(1.0f) + xsimd::exp(-v)); }

  static void silu(float* x, int64_t n) { map(x, n, silu_batch); }

  static void silu_mul(const float* gate, const float* up, float* out, int64_t n) {
    int64_t i = 0;
    for (; i + W <= n; i += W) {
      (silu_batch(B::load_unaligned(gate + i)) * B::load_unaligned(up + i)).store_unaligned(out + i);
    }
    for (; i < n; ++i) out[i] = gate[i] / (1.0f + std::exp(-gate[i])) * up[i];
  }

  static void add_inplace(float* y, const float* x, int64_t n) {
    int64_t i = 0;
    for (; i + W <= n; i += W) (B::load_unaligned(y + i) + B::load_unaligned(x + i)).store_unaligned(y + i);
    for (; i < n; ++i) y[i] += x[i];
  }

  static void rope_rotate_half(float* x, const float* cos, const float* sin, int64_t head_dim) {
    const int64_t half = head_dim / 2;
    int64_t i = 0;
    for (; i + W <= half; i += W) {
      const B a = B::load_unaligned(x + i), b = B::load_unaligned(x + i + half);
      xsimd::fms(a, B::load_unaligned(cos + i), b * B::load_unaligned(sin + i)).store_unaligned(x + i);
      xsimd::fma(b, B::load_unaligned(cos + i + half), a * B::load_unaligned(sin + i + half))
          .store_unaligned(x + i + half);
    }
    for (; i < half; ++i) {
      const float a = x[i], b = x[i + half];
      x[i] = a * cos[i] - b * sin[i];
      x[i + half] = b * cos[i + half] + a * sin[i + half];
    }
  }

  // The attention of ops_generic.cpp vectorised, over K/V rows of T = float or f16 (uint16_t), by
  // one of three paths: many queries in register tiles (attention_blocked); rows that all see
  // every key together (attention_shared: the query heads of one KV head in a decode step);
  // otherwise row by row with the online softmax.
  template <class T>
  static void attention(const float* q, int64_t q_stride, const T* k, const T* v, int64_t kv_stride,
                        float* out, int64_t out_stride, int64_t n_q, int64_t n_k, int64_t head_dim,
                        float scale, bool causal, int64_t q_pos0) {
    if (n_q >= kBlockedMinQueries && head_dim % W == 0 && head_dim <= kMaxBlockedHeadDim) {
      attention_blocked(q, q_stride, k, v, kv_stride, out, out_stride, n_q, n_k, head_dim, scale, causal, q_pos0);
      return;
    }
    if (!causal || q_pos0 + 1 >= n_k) {
      for (int64_t i0 = 0; i0 < n_q; i0 += kSharedRows) {
        const float* qi = q + i0 * q_stride;
        float* oi = out + i0 * out_stride;
        switch (std::min(kSharedRows, n_q - i0)) {
          case 1: attention_shared<1>(qi, q_stride, k, v, kv_stride, oi, out_stride, n_k, head_dim, scale); break;
          case 2: attention_shared<2>(qi, q_stride, k, v, kv_stride, oi, out_stride, n_k, head_dim, scale); break;
          case 3: attention_shared<3>(qi, q_stride, k, v, kv_stride, oi, out_stride, n_k, head_dim, scale); break;
          default: attention_shared<4>(qi, q_stride, k, v, kv_stride, oi, out_stride, n_k, head_dim, scale); break;
        }
      }
      return;
    }
    constexpr int64_t kKeyTile = 64;
    alignas(64) float scores[kKeyTile];
    thread_local std::vector<float> acc_buf;
    if (acc_buf.size() < size_t(head_dim)) acc_buf.resize(size_t(head_dim));
    float* acc = acc_buf.data();
    for (int64_t i = 0; i < n_q; ++i) {
      const float* qi = q + i * q_stride;
      const int64_t visible = causal ? std::min(n_k, q_pos0 + i + 1) : n_k;
      float running_max = -std::numeric_limits<float>::infinity(), running_sum = 0.0f;
      std::fill(acc, acc + head_dim, 0.0f);
      for (int64_t j0 = 0; j0 < visible; j0 += kKeyTile) {
        const int64_t tile = std::min(kKeyTile, visible - j0);
        float tile_max = -std::numeric_limits<float>::infinity();
        for (int64_t t = 0; t < tile; ++t) {
          scores[t] = dot(qi, k + (j0 + t) * kv_stride, head_dim) * scale;
          tile_max = std::max(tile_max, scores[t]);
        }
        const float new_max = std::max(running_max, tile_max);
        const float correction = std::exp(running_max - new_max);
        running_sum *= correction;
        map(acc, head_dim, [&](B a) { return a * B(correction); });
        map(scores, tile, [&](B s) { return xsimd::exp(s - B(new_max)); });
        for (int64_t t = 0; t < tile; ++t) running_sum += scores[t];
        int64_t d = 0;
        for (; d + 8 * W <= head_dim; d += 8 * W) accumulate_row<8>(v, kv_stride, j0, tile, d, scores, acc);
        if (d + 4 * W <= head_dim) {
          accumulate_row<4>(v, kv_stride, j0, tile, d, scores, acc);
          d += 4 * W;
        }
        if (d + 2 * W <= head_dim) {
          accumulate_row<2>(v, kv_stride, j0, tile, d, scores, acc);
          d += 2 * W;
        }
        if (d + W <= head_dim) {
          accumulate_row<1>(v, kv_stride, j0, tile, d, scores, acc);
          d += W;
        }
        for (; d < head_dim; ++d) {
          for (int64_t t = 0; t < tile; ++t) acc[d] += scores[t] * widen(v[(j0 + t) * kv_stride + d]);
        }
        running_max = new_max;
      }
      float* oi = out + i * out_stride;
      const float inv = visible > 0 ? 1.0f / running_sum : 0.0f;
      for (int64_t d = 0; d < head_dim; ++d) oi[d] = acc[d] * inv;
    }
  }

  // Lane t of the result is the sum of the lanes of rows[t] (W batches). xsimd 13's AVX-512
  // haddp returns the sums of rows 0 1 4 5 2 3 6 7 8 9 12 13 10 11 14 15 in that order, a
  // permutation that is its own inverse, so the rows go in permuted (EveryIsa.Attention fails
  // should a later xsimd return them in order).
  static B lane_sums(const B* rows) {
    if constexpr (W == 16) {
      constexpr int kOrder[16] = {0, 1, 4, 5, 2, 3, 6, 7, 8, 9, 12, 13, 10, 11, 14, 15};
      B reordered[16];
      for (int t = 0; t < 16; ++t) reordered[t] = rows[kOrder[t]];
      return xsimd::haddp(reordered);
    } else {
      return xsimd::haddp(rows);
    }
  }

  // Rows that see every key (the query heads of one KV head in a decode step): each K and V row
  // is loaded and widened once for all of them. The scores of all keys are kept ([R, n_k]), so
  // the softmax is the plain two-pass one, and the value pass keeps R x C output vectors in
  // registers over every key.
  static constexpr int64_t kSharedRows = 4;

  template <int64_t R, class T>
  static void attention_shared(const float* q, int64_t q_stride, const T* k, const T* v, int64_t kv_stride,
                               float* out, int64_t out_stride, int64_t n_k, int64_t hd, float scale) {
    if (n_k <= 0) {
      for (int64_t r = 0; r < R; ++r) std::fill(out + r * out_stride, out + r * out_stride + hd, 0.0f);
      return;
    }
    thread_local std::vector<float> score_buf;  // [R, n_k]
    if (score_buf.size() < size_t(R * n_k)) score_buf.resize(size_t(R * n_k));
    float* p = score_buf.data();
    const int64_t hd_vec = hd / W * W;
    // Scores of W keys at a time, one row at a time: W accumulators, then one transposing sum
    // (haddp) instead of a horizontal sum per key; the block's K rows stay in L1 across rows.
    int64_t j0 = 0;
    for (; j0 + W <= n_k; j0 += W) {
      // The cache streams from DRAM in decode: the next block of K, and this block of V for the
      // value pass (decode attention 45 -> 37 us per layer of the 2B at 300 tokens).
      for (int64_t line = 0; line < W * hd * int64_t(sizeof(T)); line += 64) {
        if (j0 + 2 * W <= n_k) __builtin_prefetch(reinterpret_cast<const char*>(k + (j0 + W) * kv_stride) + line);
        __builtin_prefetch(reinterpret_cast<const char*>(v + j0 * kv_stride) + line);
      }
      for (int64_t r = 0; r < R; ++r) {
        const float* qr = q + r * q_stride;
        B acc[W];
        for (int64_t t = 0; t < W; ++t) acc[t] = B(0.0f);
        for (int64_t d = 0; d < hd_vec; d += W) {
          const B qb = B::load_unaligned(qr + d);
          for (int64_t t = 0; t < W; ++t) acc[t] = xsimd::fma(qb, load(k + (j0 + t) * kv_stride + d), acc[t]);
        }
        alignas(64) float tail[W] = {};
        for (int64_t t = 0; t < W && hd_vec < hd; ++t) {
          const T* kj = k + (j0 + t) * kv_stride;
          for (int64_t d = hd_vec; d < hd; ++d) tail[t] += qr[d] * widen(kj[d]);
        }
        ((lane_sums(acc) + B::load_aligned(tail)) * B(scale)).store_unaligned(p + r * n_k + j0);
      }
    }
    for (int64_t j = j0; j < n_k; ++j) {
      const T* kj = k + j * kv_stride;
      for (int64_t r = 0; r < R; ++r) p[r * n_k + j] = dot(q + r * q_stride, kj, hd) * scale;
    }
    for (int64_t r = 0; r < R; ++r) softmax(p + r * n_k, n_k);
    constexpr int64_t C = R <= 2 ? 8 : 4;
    int64_t dc = 0;
    for (; dc + C * W <= hd; dc += C * W) shared_values<R, C>(v, kv_stride, n_k, dc, p, out, out_stride);
    for (; dc + W <= hd; dc += W) shared_values<R, 1>(v, kv_stride, n_k, dc, p, out, out_stride);
    for (; dc < hd; ++dc) {
      for (int64_t r = 0; r < R; ++r) {
        float s = 0.0f;
        for (int64_t j = 0; j < n_k; ++j) s += p[r * n_k + j] * widen(v[j * kv_stride + dc]);
        out[r * out_stride + dc] = s;
      }
    }
  }

  // out[r, dc .. dc + C*W) = sum over all keys j of p[r, j] v[j].
  template <int64_t R, int64_t C, class T>
  static void shared_values(const T* v, int64_t kv_stride, int64_t n_k, int64_t dc, const float* p, float* out,
                            int64_t out_stride) {
    B acc[R][C];
    for (int64_t r = 0; r < R; ++r) {
      for (int64_t c = 0; c < C; ++c) acc[r][c] = B(0.0f);
    }
    for (int64_t j = 0; j < n_k; ++j) {
      const T* vj = v + j * kv_stride + dc;
      B vv[C];
      for (int64_t c = 0; c < C; ++c) vv[c] = load(vj + c * W);
      for (int64_t r = 0; r < R; ++r) {
        const B pb(p[r * n_k + j]);
        for (int64_t c = 0; c < C; ++c) acc[r][c] = xsimd::fma(pb, vv[c], acc[r][c]);
      }
    }
    for (int64_t r = 0; r < R; ++r) {
      for (int64_t c = 0; c < C; ++c) acc[r][c].store_unaligned(out + r * out_stride + dc + c * W);
    }
  }

  // acc[dc .. dc + C*W) += sum over the tile's keys of p[t] v[j0 + t]: the C output vectors stay
  // in registers for the whole tile, so consecutive keys do not wait on a store and a reload.
  template <int64_t C, class T>
  static void accumulate_row(const T* v, int64_t kv_stride, int64_t j0, int64_t tile, int64_t dc, const float* p,
                             float* acc) {
    B a[C];
    for (int64_t c = 0; c < C; ++c) a[c] = B::load_unaligned(acc + dc + c * W);
    for (int64_t t = 0; t < tile; ++t) {
      const T* vj = v + (j0 + t) * kv_stride + dc;
      const B pb(p[t]);
      for (int64_t c = 0; c < C; ++c) a[c] = xsimd::fma(pb, load(vj + c * W), a[c]);
    }
    for (int64_t c = 0; c < C; ++c) a[c].store_unaligned(acc + dc + c * W);
  }

  // Many queries (the ViT, prefill): register tiles of kBlockQueries queries x kBlockKeys keys,
  // the same online softmax per key tile. K is transposed once per call into tiles of
  // [head_dim][kBlockKeys], so a score tile is a set of FMA chains over head_dim (one broadcast
  // query element times a vector of keys) with no horizontal sums; the value update streams rows
  // of V against broadcast probabilities into the output rows, kept in registers per chunk.
  static constexpr int64_t kBlockQueries = 4;
  static constexpr int64_t kBlockVectors = 4;
  static constexpr int64_t kBlockKeys = kBlockVectors * W;
  static constexpr int64_t kMaxBlockedHeadDim = 256;
  // Transposing K costs about 1 / (2 n_q) of the score products: a few queries against a long
  // KV cache (jump-forward runs) go through the row-by-row path instead.
  static constexpr int64_t kBlockedMinQueries = 16;

  template <class T>
  static void attention_blocked(const float* q, int64_t q_stride, const T* k, const T* v,
                                int64_t kv_stride, float* out, int64_t out_stride, int64_t n_q, int64_t n_k,
                                int64_t head_dim, float scale, bool causal, int64_t q_pos0) {
    constexpr int64_t QB = kBlockQueries, NV = kBlockVectors, KB = kBlockKeys;
    const int64_t hd = head_dim;
    const int64_t tiles = (n_k + KB - 1) / KB;
    thread_local std::vector<float> kt_buf;  // [tiles][head_dim][KB], zero past n_k
    if (kt_buf.size() < size_t(tiles * hd * KB)) kt_buf.resize(size_t(tiles * hd * KB));
    float* kt = kt_buf.data();
    alignas(64) float key[kMaxBlockedHeadDim];  // one key row in f32
    for (int64_t t = 0; t < tiles; ++t) {
      float* tile = kt + t * hd * KB;
      for (int64_t c = 0; c < KB; ++c) {
        const int64_t j = t * KB + c;
        if (j < n_k) {
          for (int64_t d = 0; d < hd; d += W) load(k + j * kv_stride + d).store_aligned(key + d);
          for (int64_t d = 0; d < hd; ++d) tile[d * KB + c] = key[d];
        } else {
          for (int64_t d = 0; d < hd; ++d) tile[d * KB + c] = 0.0f;
        }
      }
    }
    alignas(64) float lane_index[W];
    for (int64_t i = 0; i < W; ++i) lane_index[i] = float(i);
    const B lanes = B::load_aligned(lane_index);
    const B neg_inf(-std::numeric_limits<float>::infinity());
    alignas(64) float o[QB * kMaxBlockedHeadDim];  // [QB, head_dim], unnormalised
    alignas(64) float p[QB][KB];                   // probabilities of the current key tile
    for (int64_t i0 = 0; i0 < n_q; i0 += QB) {
      const int64_t rows = std::min(QB, n_q - i0);
      const float* qr[QB];
      int64_t last_key[QB];  // last visible key of each row
      for (int64_t r = 0; r < QB; ++r) {
        const int64_t i = std::min(i0 + r, n_q - 1);  // rows past n_q repeat the last one
        qr[r] = q + i * q_stride;
        last_key[r] = causal ? std::min(n_k, q_pos0 + i + 1) - 1 : n_k - 1;
      }
      const int64_t key_end = *std::max_element(last_key, last_key + QB) + 1;
      float row_max[QB], row_sum[QB], correction[QB];
      for (int64_t r = 0; r < QB; ++r) {
        row_max[r] = -std::numeric_limits<float>::infinity();
        row_sum[r] = 0.0f;
      }
      std::fill(o, o + QB * hd, 0.0f);
      for (int64_t t = 0; t * KB < key_end; ++t) {
        const int64_t j0 = t * KB;
        const float* tile = kt + t * hd * KB;
        B s[QB][NV];
        for (int64_t r = 0; r < QB; ++r) {
          for (int64_t c = 0; c < NV; ++c) s[r][c] = B(0.0f);
        }
        for (int64_t d = 0; d < hd; ++d) {
          B kv[NV];
          for (int64_t c = 0; c < NV; ++c) kv[c] = B::load_unaligned(tile + d * KB + c * W);
          for (int64_t r = 0; r < QB; ++r) {
            const B qb(qr[r][d]);
            for (int64_t c = 0; c < NV; ++c) s[r][c] = xsimd::fma(qb, kv[c], s[r][c]);
          }
        }
        const bool needs_mask = j0 + KB - 1 > *std::min_element(last_key, last_key + QB);
        for (int64_t r = 0; r < QB; ++r) {
          B m = neg_inf;
          for (int64_t c = 0; c < NV; ++c) {
            s[r][c] = s[r][c] * B(scale);
            if (needs_mask) {
              const B index = lanes + B(float(j0 + c * W));
              s[r][c] = xsimd::select(index <= B(float(last_key[r])), s[r][c], neg_inf);
            }
            m = xsimd::max(m, s[r][c]);
          }
          const float new_max = std::max(row_max[r], xsimd::reduce_max(m));
          correction[r] = std::exp(row_max[r] - new_max);
          B sum(0.0f);
          for (int64_t c = 0; c < NV; ++c) {
            const B e = xsimd::exp(s[r][c] - B(new_max));
            e.store_aligned(&p[r][c * W]);
            sum += e;
          }
          row_sum[r] = row_sum[r] * correction[r] + xsimd::reduce_add(sum);
          row_max[r] = new_max;
        }
        const int64_t keys = std::min(KB, key_end - j0);
        int64_t dc = 0;
        for (; dc + NV * W <= hd; dc += NV * W) accumulate_values<NV>(v, kv_stride, j0, keys, dc, p, correction, o, hd);
        switch ((hd - dc) / W) {
          case 1: accumulate_values<1>(v, kv_stride, j0, keys, dc, p, correction, o, hd); break;
          case 2: accumulate_values<2>(v, kv_stride, j0, keys, dc, p, correction, o, hd); break;
          case 3: accumulate_values<3>(v, kv_stride, j0, keys, dc, p, correction, o, hd); break;
          default: break;
        }
      }
      for (int64_t r = 0; r < rows; ++r) {
        const B inv(1.0f / row_sum[r]);
        float* oi = out + (i0 + r) * out_stride;
        for (int64_t d = 0; d < hd; d += W) (B::load_aligned(o + r * hd + d) * inv).store_unaligned(oi + d);
      }
    }
  }

  // o[r, dc .. dc + C*W) = o * correction[r] + sum over the tile's keys of p[r][j] v[j0 + j].
  template <int64_t C, class T>
  static void accumulate_values(const T* v, int64_t kv_stride, int64_t j0, int64_t keys, int64_t dc,
                                const float (*p)[kBlockKeys], const float* correction, float* o, int64_t hd) {
    B acc[kBlockQueries][C];
    for (int64_t r = 0; r < kBlockQueries; ++r) {
      const B corr(correction[r]);
      for (int64_t c = 0; c < C; ++c) acc[r][c] = B::load_aligned(o + r * hd + dc + c * W) * corr;
    }
    for (int64_t j = 0; j < keys; ++j) {
      const T* vj = v + (j0 + j) * kv_stride + dc;
      B vv[C];
      for (int64_t c = 0; c < C; ++c) vv[c] = load(vj + c * W);
      for (int64_t r = 0; r < kBlockQueries; ++r) {
        const B pb(p[r][j]);
        for (int64_t c = 0; c < C; ++c) acc[r][c] = xsimd::fma(pb, vv[c], acc[r][c]);
      }
    }
    for (int64_t r = 0; r < kBlockQueries; ++r) {
      for (int64_t c = 0; c < C; ++c) acc[r][c].store_aligned(o + r * hd + dc + c * W);
    }
  }

  // Activation rows per block of the row-major matmuls: a block (256 KB) stays in L2 while every
  // weight row passes it. Over all rows at once, the patch embedding's 1,650 rows per thread
  // (10 MB at K = 1,536) came from memory once per weight row.
  static int64_t row_block(int64_t K) { return std::max<int64_t>(1, (int64_t(256) << 10) / (K * 4)); }

  // Row-major weights: kDotCols weight rows against every activation row of a block while they
  // are in L1, two activation rows at a time (dots<2, kDotCols>: each x vector loaded from L2
  // feeds kDotCols chains); the last rows and columns through dot().
  static constexpr int kDotCols = 4;
  static void matmul_f32(const float* x, const float* w, const float* bias, float* y, int64_t M, int64_t N,
                         int64_t K) {
    const int64_t rows = row_block(K);
    auto put = [&](int64_t m, int64_t n, float s) { y[m * N + n] = bias ? s + bias[n] : s; };
    for (int64_t m0 = 0; m0 < M; m0 += rows) {
      const int64_t m1 = std::min(M, m0 + rows);
      int64_t n = 0;
      for (; n + kDotCols <= N; n += kDotCols) {
        const float* wr[kDotCols];
        for (int c = 0; c < kDotCols; ++c) wr[c] = w + (n + c) * K;
        int64_t m = m0;
        for (; m + 2 <= m1; m += 2) {
          const float* xr[2] = {x + m * K, x + (m + 1) * K};
          float s[2][kDotCols];
          dots<2, kDotCols>(xr, wr, K, s);
          for (int r = 0; r < 2; ++r) {
            for (int c = 0; c < kDotCols; ++c) put(m + r, n + c, s[r][c]);
          }
        }
        for (; m < m1; ++m) {
          for (int c = 0; c < kDotCols; ++c) put(m, n + c, dot(x + m * K, wr[c], K));
        }
      }
      for (; n < N; ++n) {
        for (int64_t m = m0; m < m1; ++m) put(m, n, dot(x + m * K, w + n * K, K));
      }
    }
  }

  static void matmul_bf16w(const float* x, const uint16_t* w, const float* bias, float* y, int64_t M,
                           int64_t N, int64_t K) {
    thread_local std::vector<float> row;
    if (row.size() < size_t(K)) row.resize(size_t(K));
    const int64_t rows = row_block(K);
    for (int64_t m0 = 0; m0 < M; m0 += rows) {
      const int64_t m1 = std::min(M, m0 + rows);
      for (int64_t n = 0; n < N; ++n) {
        const uint16_t* wr = w + n * K;
        for (int64_t k = 0; k < K; ++k) {
          const uint32_t bits = uint32_t(wr[k]) << 16;
          std::memcpy(&row[size_t(k)], &bits, 4);
        }
        for (int64_t m = m0; m < m1; ++m) {
          const float s = dot(x + m * K, row.data(), K);
          y[m * N + n] = bias ? s + bias[n] : s;
        }
      }
    }
  }

  static OpsTable table(const char* name) {
    OpsTable t;
    t.name = name;
    t.matmul_f32 = matmul_f32;
    t.matmul_bf16w = matmul_bf16w;
    t.rmsnorm = rmsnorm;
    t.layernorm = layernorm;
    t.softmax = softmax;
    t.exp_minus_max = exp_minus_max;
    t.gelu_tanh = gelu_tanh;
    t.gelu_erf = gelu_erf;
    t.silu = silu;
    t.silu_mul = silu_mul;
    t.add_inplace = add_inplace;
    t.rope_rotate_half = rope_rotate_half;
    t.attention_f32 = attention<float>;
    t.attention_f16kv = attention<uint16_t>;
    t.f32_to_f16_row = f32_to_f16_row;
    return t;
  }
};

}  // namespace
}  // namespace taihri::kernels
