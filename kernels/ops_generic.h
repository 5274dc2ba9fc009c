// The scalar reference definitions of every kernels/ops.h function, under the same signatures
// with a `_generic` suffix. SIMD variants are tested against these on awkward shapes.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace taihri::kernels {

void matmul_f32_generic(const float* x, const float* w, const float* bias, float* y, int64_t M,
                        int64_t N, int64_t K);
void matmul_bf16w_generic(const float* x, const uint16_t* w, const float* bias, float* y, int64_t M,
                          int64_t N, int64_t K);
void rmsnorm_generic(const float* x, const float* weight, float* y, int64_t rows, int64_t dim,
                     float eps);
void layernorm_generic(const float* x, const float* weight, const float* bias, float* y,
                       int64_t rows, int64_t dim, float eps);
void softmax_generic(float* x, int64_t n);
float exp_minus_max_generic(float* x, int64_t n);
void gelu_tanh_generic(float* x, int64_t n);
void gelu_erf_generic(float* x, int64_t n);
void silu_generic(float* x, int64_t n);
void silu_mul_generic(const float* gate, const float* up, float* out, int64_t n);
void add_inplace_generic(float* y, const float* x, int64_t n);
void rope_rotate_half_generic(float* x, const float* cos, const float* sin, int64_t head_dim);
void attention_f32_generic(const float* q, int64_t q_stride, const float* k, const float* v,
                           int64_t kv_stride, float* out, int64_t out_stride, int64_t n_q,
                           int64_t n_k, int64_t head_dim, float scale, bool causal, int64_t q_pos0);
void attention_f16kv_generic(const float* q, int64_t q_stride, const uint16_t* k, const uint16_t* v,
                             int64_t kv_stride, float* out, int64_t out_stride, int64_t n_q,
                             int64_t n_k, int64_t head_dim, float scale, bool causal, int64_t q_pos0);
void f32_to_f16_row_generic(const float* src, uint16_t* dst, int64_t n);

// e^t as exp_minus_max and gelu_tanh compute it: t, clamped to [-87, 88] (e^t stays a normal
// float), times log2(e) = n + f with n an integer (rounded to nearest even) and |f| <= 1/2; 2^f
// from its Taylor polynomial of degree 6 (Horner, one fused multiply-add per term, from the
// highest), times 2^n. The SIMD twins use the same constants.
inline constexpr float kExpFloor = -87.0f, kExpCeiling = 88.0f;
inline constexpr float kExp2Taylor[7] = {1.0f,           0.693147181f,    0.240226507f,   0.0555041087f,
                                         0.00961812911f, 0.00133335581f,  0.000154035304f};
inline float exp_poly_generic(float t) {
  const float x = std::clamp(t, kExpFloor, kExpCeiling) * float(M_LOG2E);
  const float n = std::nearbyint(x);
  const float f = x - n;
  float p = kExp2Taylor[6];
  for (int i = 5; i >= 0; --i) p = std::fma(p, f, kExp2Taylor[i]);
  return std::ldexp(p, int(n));
}

}  // namespace taihri::kernels
