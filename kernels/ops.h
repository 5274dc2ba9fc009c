// f32 building blocks of the forward pass. Row-major buffers; shapes are written next to each
// argument. Each function has a scalar `_generic` definition (kernels/ops_generic.cpp); SIMD
// variants are chosen by the kernel dispatcher without changing these signatures.
#pragma once

#include <cstddef>
#include <cstdint>

namespace taihri::kernels {

// bf16 <-> f32 (bf16 is the upper half of an f32; rounding to nearest even on the way down).
float bf16_to_f32(uint16_t v);
uint16_t f32_to_bf16(float v);
float f16_to_f32(uint16_t v);
uint16_t f32_to_f16(float v);

// y[M, N] = x[M, K] · w[N, K]^T (+ bias[N] when non-null). w is stored as in PyTorch Linear.
void matmul_f32(const float* x, const float* w, const float* bias, float* y, int64_t M, int64_t N,
                int64_t K);
// Same with bf16 weights w[N, K].
void matmul_bf16w(const float* x, const uint16_t* w, const float* bias, float* y, int64_t M,
                  int64_t N, int64_t K);

// RMSNorm over rows: y[r, :] = x[r, :] / sqrt(mean(x^2) + eps) * weight[:]; in-place allowed.
void rmsnorm(const float* x, const float* weight, float* y, int64_t rows, int64_t dim, float eps);
// LayerNorm over rows with weight and bias; in-place allowed.
void layernorm(const float* x, const float* weight, const float* bias, float* y, int64_t rows,
               int64_t dim, float eps);
// Softmax of one row, in place.
void softmax(float* x, int64_t n);
// x[i] = e^(x[i] - max x) over one row, in place, returning the sum: the softmax before its
// division, for attention_q8, whose int8 probabilities are the same for any positive factor, so
// the division goes into their scales. e^t comes from a degree-6 polynomial of 2^f (relative
// error about 2e-7 near t = 0 and 5e-6 at t = -87; t below -87 counts as -87), not libm's exp
// (exp_poly_generic, kernels/ops_generic.h).
float exp_minus_max(float* x, int64_t n);
// Elementwise activations, in place over n values. gelu_tanh's SIMD paths take e^t as
// exp_minus_max does.
void gelu_tanh(float* x, int64_t n);
void gelu_erf(float* x, int64_t n);
void silu(float* x, int64_t n);
// out[i] = silu(gate[i]) * up[i].
void silu_mul(const float* gate, const float* up, float* out, int64_t n);
// y[i] += x[i].
void add_inplace(float* y, const float* x, int64_t n);

// Rotate-half rotary embedding of one head vector x[head_dim] in place:
// x' = x * cos + rotate_half(x) * sin, cos/sin[head_dim] (already duplicated over both halves).
void rope_rotate_half(float* x, const float* cos, const float* sin, int64_t head_dim);

// Scaled dot-product attention of one head with bounded memory: keys are visited in tiles with
// an online (running max / running sum) softmax, so no [n_q, n_k] score matrix is formed.
// q[n_q, head_dim] (row i at q + i * q_stride), k, v[n_k, head_dim] (row j at k/v + j * kv_stride),
// out[n_q, head_dim] (row i at out + i * out_stride):
//   out[i] = sum_j softmax_j(scale * q[i]·k[j]) v[j].
// causal: query i sits at absolute position q_pos0 + i and sees only keys j <= q_pos0 + i
// (keys are positions 0..n_k-1); otherwise every key is visible.
void attention_f32(const float* q, int64_t q_stride, const float* k, const float* v,
                   int64_t kv_stride, float* out, int64_t out_stride, int64_t n_q, int64_t n_k,
                   int64_t head_dim, float scale, bool causal, int64_t q_pos0);
// attention_f32 over a KV cache of IEEE binary16 values (k, v as written by f32_to_f16_row);
// products and sums stay f32.
void attention_f16kv(const float* q, int64_t q_stride, const uint16_t* k, const uint16_t* v,
                     int64_t kv_stride, float* out, int64_t out_stride, int64_t n_q, int64_t n_k,
                     int64_t head_dim, float scale, bool causal, int64_t q_pos0);
// dst[i] = f32_to_f16(src[i]): round to nearest even, overflow to infinity.
void f32_to_f16_row(const float* src, uint16_t* dst, int64_t n);

}  // namespace taihri::kernels
