// Scalar, portable definitions of the f32 building blocks (kernels/ops.h). They are the
// reference the SIMD variants are checked against, so they favour plain loops over speed.
#include "kernels/ops_generic.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "kernels/ops.h"

namespace taihri::kernels {

namespace {

uint32_t float_bits(float v) {
  uint32_t bits;
  std::memcpy(&bits, &v, sizeof(bits));
  return bits;
}

float bits_float(uint32_t bits) {
  float v;
  std::memcpy(&v, &bits, sizeof(v));
  return v;
}

}  // namespace

float bf16_to_f32(uint16_t v) { return bits_float(uint32_t(v) << 16); }

uint16_t f32_to_bf16(float v) {
  uint32_t bits = float_bits(v);
  if (std::isnan(v)) {
    return uint16_t((bits >> 16) | 0x0040u);  // keep it a (quiet) NaN after truncation
  }
  const uint32_t rounding = 0x7FFFu + ((bits >> 16) & 1u);  // to nearest, ties to even
  return uint16_t((bits + rounding) >> 16);
}

float f16_to_f32(uint16_t v) {
  const uint32_t sign = uint32_t(v & 0x8000u) << 16;
  const uint32_t exponent = (v >> 10) & 0x1Fu;
  uint32_t mantissa = v & 0x3FFu;
  if (exponent == 0x1F) {
    return bits_float(sign | 0x7F800000u | (mantissa << 13));
  }
  if (exponent == 0) {
    if (mantissa == 0) return bits_float(sign);
    // Subnormal half: value = mantissa * 2^-24, exact in f32.
    const float magnitude = float(mantissa) * 5.9604644775390625e-08f;
    return sign ? -magnitude : magnitude;
  }
  return bits_float(sign | ((exponent + 112u) << 23) | (mantissa << 13));
}

uint16_t f32_to_f16(float v) {
  const uint32_t bits = float_bits(v);
  const uint16_t sign = uint16_t((bits >> 16) & 0x8000u);
  const uint32_t abs_bits = bits & 0x7FFFFFFFu;
  if (abs_bits >= 0x7F800000u) {  // inf or NaN
    return uint16_t(sign | 0x7C00u | (abs_bits > 0x7F800000u ? 0x200u : 0u));
  }
  if (abs_bits >= 0x477FF000u) {  // rounds to a magnitude beyond 65504
    return uint16_t(sign | 0x7C00u);
  }
  if (abs_bits < 0x38800000u) {  // below the smallest normal half: round to a subnormal
    // value / 2^-24, rounded to nearest even, is the subnormal mantissa (0..1024).
    const float scaled = bits_float(abs_bits) * 16777216.0f;
    return uint16_t(sign | uint16_t(std::nearbyint(scaled)));
  }
  const uint32_t rounding = 0xFFFu + ((abs_bits >> 13) & 1u);
  return uint16_t(sign | (((abs_bits + rounding) >> 13) - (112u << 10)));
}

void matmul_f32_generic(const float* x, const float* w, const float* bias, float* y, int64_t M,
                        int64_t N, int64_t K) {
  for (int64_t m = 0; m < M; ++m) {
    const float* xr = x + m * K;
    for (int64_t n = 0; n < N; ++n) {
      const float* wr = w + n * K;
      float acc = 0.0f;
      for (int64_t k = 0; k < K; ++k) acc += xr[k] * wr[k];
      y[m * N + n] = bias ? acc + bias[n] : acc;
    }
  }
}

void matmul_bf16w_generic(const float* x, const uint16_t* w, const float* bias, float* y, int64_t M,
                          int64_t N, int64_t K) {
  for (int64_t m = 0; m < M; ++m) {
    const float* xr = x + m * K;
    for (int64_t n = 0; n < N; ++n) {
      const uint16_t* wr = w + n * K;
      float acc = 0.0f;
      for (int64_t k = 0; k < K; ++k) acc += xr[k] * bf16_to_f32(wr[k]);
      y[m * N + n] = bias ? acc + bias[n] : acc;
    }
  }
}

void rmsnorm_generic(const float* x, const float* weight, float* y, int64_t rows, int64_t dim,
                     float eps) {
  for (int64_t r = 0; r < rows; ++r) {
    const float* xr = x + r * dim;
    float* yr = y + r * dim;
    double sum_sq = 0.0;
    for (int64_t i = 0; i < dim; ++i) sum_sq += double(xr[i]) * double(xr[i]);
    const float inv_rms = 1.0f / std::sqrt(float(sum_sq / double(dim)) + eps);
    for (int64_t i = 0; i < dim; ++i) yr[i] = weight[i] * (xr[i] * inv_rms);
  }
}

void layernorm_generic(const float* x, const float* weight, const float* bias, float* y,
                       int64_t rows, int64_t dim, float eps) {
  for (int64_t r = 0; r < rows; ++r) {
    const float* xr = x + r * dim;
    float* yr = y + r * dim;
    double sum = 0.0;
    for (int64_t i = 0; i < dim; ++i) sum += xr[i];
    const double mean = sum / double(dim);
    double sum_sq = 0.0;
    for (int64_t i = 0; i < dim; ++i) sum_sq += (xr[i] - mean) * (xr[i] - mean);
    const float inv_std = float(1.0 / std::sqrt(sum_sq / double(dim) + double(eps)));
    const float mean_f = float(mean);
    for (int64_t i = 0; i < dim; ++i) yr[i] = (xr[i] - mean_f) * inv_std * weight[i] + bias[i];
  }
}

void softmax_generic(float* x, int64_t n) {
  float max_v = -std::numeric_limits<float>::infinity();
  for (int64_t i = 0; i < n; ++i) max_v = std::max(max_v, x[i]);
  float sum = 0.0f;
  for (int64_t i = 0; i < n; ++i) {
    x[i] = std::exp(x[i] - max_v);
    sum += x[i];
  }
  for (int64_t i = 0; i < n; ++i) x[i] /= sum;
}

float exp_minus_max_generic(float* x, int64_t n) {
  float max_v = -std::numeric_limits<float>::infinity();
  for (int64_t i = 0; i < n; ++i) max_v = std::max(max_v, x[i]);
  float sum = 0.0f;
  for (int64_t i = 0; i < n; ++i) {
    x[i] = exp_poly_generic(x[i] - max_v);
    sum += x[i];
  }
  return sum;
}

void gelu_tanh_generic(float* x, int64_t n) {
  // PyTorch's approximate='tanh' formula, 0.5 v (1 + tanh(u)), as v / (1 + e^(-2u)): the same
  // function, without the cancellation of 1 + tanh(u) for negative u.
  const float kBeta = float(M_SQRT2 * M_2_SQRTPI * 0.5);
  const float kKappa = 0.044715f;
  for (int64_t i = 0; i < n; ++i) {
    const float v = x[i];
    const float inner = kBeta * (v + kKappa * v * v * v);
    x[i] = v / (1.0f + std::exp(-2.0f * inner));
  }
}

void gelu_erf_generic(float* x, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    const float v = x[i];
    x[i] = 0.5f * v * (1.0f + std::erf(v * float(M_SQRT1_2)));
  }
}

void silu_generic(float* x, int64_t n) {
  for (int64_t i = 0; i < n; ++i) x[i] = x[i] / (1.0f + std::exp(-x[i]));
}

void silu_mul_generic(const float* gate, const float* up, float* out, int64_t n) {
  for (int64_t i = 0; i < n; ++i) out[i] = gate[i] / (1.0f + std::exp(-gate[i])) * up[i];
}

void add_inplace_generic(float* y, const float* x, int64_t n) {
  for (int64_t i = 0; i < n; ++i) y[i] += x[i];
}

void rope_rotate_half_generic(float* x, const float* cos, const float* sin, int64_t head_dim) {
  const int64_t half = head_dim / 2;
  for (int64_t i = 0; i < half; ++i) {
    const float a = x[i];
    const float b = x[i + half];
    x[i] = a * cos[i] - b * sin[i];
    x[i + half] = b * cos[i + half] + a * sin[i + half];
  }
}

namespace {

float widen(float v) { return v; }
float widen(uint16_t v) { return f16_to_f32(v); }

// The online softmax over K/V rows of f32 or of f16 values.
template <class T>
void attention_generic(const float* q, int64_t q_stride, const T* k, const T* v, int64_t kv_stride,
                       float* out, int64_t out_stride, int64_t n_q, int64_t n_k, int64_t head_dim,
                       float scale, bool causal, int64_t q_pos0) {
  constexpr int64_t kKeyTile = 64;
  std::vector<float> scores(kKeyTile);  // [tile]
  std::vector<float> acc(head_dim);     // [head_dim] un-normalised output
  for (int64_t i = 0; i < n_q; ++i) {
    const float* qi = q + i * q_stride;
    const int64_t visible = causal ? std::min(n_k, q_pos0 + i + 1) : n_k;
    float running_max = -std::numeric_limits<float>::infinity();
    float running_sum = 0.0f;
    std::fill(acc.begin(), acc.end(), 0.0f);
    for (int64_t j0 = 0; j0 < visible; j0 += kKeyTile) {
      const int64_t tile = std::min(kKeyTile, visible - j0);
      float tile_max = -std::numeric_limits<float>::infinity();
      for (int64_t t = 0; t < tile; ++t) {
        const T* kj = k + (j0 + t) * kv_stride;
        float dot = 0.0f;
        for (int64_t d = 0; d < head_dim; ++d) dot += qi[d] * widen(kj[d]);
        scores[t] = dot * scale;
        tile_max = std::max(tile_max, scores[t]);
      }
      const float new_max = std::max(running_max, tile_max);
      // Rescale what was accumulated under the old maximum (exp(-inf) = 0 on the first tile).
      const float correction = std::exp(running_max - new_max);
      running_sum *= correction;
      for (int64_t d = 0; d < head_dim; ++d) acc[d] *= correction;
      for (int64_t t = 0; t < tile; ++t) {
        const float p = std::exp(scores[t] - new_max);
        running_sum += p;
        const T* vj = v + (j0 + t) * kv_stride;
        for (int64_t d = 0; d < head_dim; ++d) acc[d] += p * widen(vj[d]);
      }
      running_max = new_max;
    }
    float* oi = out + i * out_stride;
    for (int64_t d = 0; d < head_dim; ++d) oi[d] = visible > 0 ? acc[d] / running_sum : 0.0f;
  }
}

}  // namespace

void attention_f32_generic(const float* q, int64_t q_stride, const float* k, const float* v,
                           int64_t kv_stride, float* out, int64_t out_stride, int64_t n_q,
                           int64_t n_k, int64_t head_dim, float scale, bool causal,
                           int64_t q_pos0) {
  attention_generic(q, q_stride, k, v, kv_stride, out, out_stride, n_q, n_k, head_dim, scale, causal, q_pos0);
}

void attention_f16kv_generic(const float* q, int64_t q_stride, const uint16_t* k, const uint16_t* v,
                             int64_t kv_stride, float* out, int64_t out_stride, int64_t n_q,
                             int64_t n_k, int64_t head_dim, float scale, bool causal,
                             int64_t q_pos0) {
  attention_generic(q, q_stride, k, v, kv_stride, out, out_stride, n_q, n_k, head_dim, scale, causal, q_pos0);
}

void f32_to_f16_row_generic(const float* src, uint16_t* dst, int64_t n) {
  for (int64_t i = 0; i < n; ++i) dst[i] = f32_to_f16(src[i]);
}

}  // namespace taihri::kernels
