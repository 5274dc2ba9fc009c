// Attention as two int8 products, for the ViT of q8_0/q4_0 models: the score and value products
// of a long non-causal segment (1,024 to 3,300 patches) are the bulk of the encoder's work, and
// the q8_0 GEMM runs them at 3-4x the f32 FMA rate on every ISA with an int8 dot product.
#pragma once

#include <cstdint>

namespace taihri::kernels {

// out[i] = sum_j softmax_j(scale * q[i]·k[j]) v[j] over every key (no mask), with q and k
// quantized per row and block of 32 as q8_0 activations and weights, the probabilities as
// activations and v per dimension and block of 32 keys as a weight: the products are
// kernels::matmul on QuantizedActivations and a PackedWeight, the softmax f32.
// q[n_q, head_dim] (row i at q + i * q_stride), k, v[n_k, head_dim] (row j at k/v + j * kv_stride),
// out[n_q, head_dim] (row i at out + i * out_stride). Single-threaded (callers split heads);
// buffers are per thread and only grow.
void attention_q8(const float* q, int64_t q_stride, const float* k, const float* v, int64_t kv_stride,
                  float* out, int64_t out_stride, int64_t n_q, int64_t n_k, int64_t head_dim, float scale);

}  // namespace taihri::kernels
