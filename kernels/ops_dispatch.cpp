// The public f32 ops of kernels/ops.h: each forwards to the active ISA's table
// (kernels/dispatch.h); the generic entries are the scalar twins of ops_generic.cpp.
#include "kernels/ops.h"
#include "kernels/ops_table.h"

namespace taihri::kernels {

void matmul_f32(const float* x, const float* w, const float* bias, float* y, int64_t M, int64_t N,
                int64_t K) {
  active_ops().matmul_f32(x, w, bias, y, M, N, K);
}
void matmul_bf16w(const float* x, const uint16_t* w, const float* bias, float* y, int64_t M,
                  int64_t N, int64_t K) {
  active_ops().matmul_bf16w(x, w, bias, y, M, N, K);
}
void rmsnorm(const float* x, const float* weight, float* y, int64_t rows, int64_t dim, float eps) {
  active_ops().rmsnorm(x, weight, y, rows, dim, eps);
}
void layernorm(const float* x, const float* weight, const float* bias, float* y, int64_t rows,
               int64_t dim, float eps) {
  active_ops().layernorm(x, weight, bias, y, rows, dim, eps);
}
void softmax(float* x, int64_t n) { active_ops().softmax(x, n); }
float exp_minus_max(float* x, int64_t n) { return active_ops().exp_minus_max(x, n); }
void gelu_tanh(float* x, int64_t n) { active_ops().gelu_tanh(x, n); }
void gelu_erf(float* x, int64_t n) { active_ops().gelu_erf(x, n); }
void silu(float* x, int64_t n) { active_ops().silu(x, n); }
void silu_mul(const float* gate, const float* up, float* out, int64_t n) {
  active_ops().silu_mul(gate, up, out, n);
}
void add_inplace(float* y, const float* x, int64_t n) { active_ops().add_inplace(y, x, n); }
void rope_rotate_half(float* x, const float* cos, const float* sin, int64_t head_dim) {
  active_ops().rope_rotate_half(x, cos, sin, head_dim);
}
void attention_f32(const float* q, int64_t q_stride, const float* k, const float* v,
                   int64_t kv_stride, float* out, int64_t out_stride, int64_t n_q, int64_t n_k,
                   int64_t head_dim, float scale, bool causal, int64_t q_pos0) {
  active_ops().attention_f32(q, q_stride, k, v, kv_stride, out, out_stride, n_q, n_k, head_dim,
                             scale, causal, q_pos0);
}
void attention_f16kv(const float* q, int64_t q_stride, const uint16_t* k, const uint16_t* v,
                     int64_t kv_stride, float* out, int64_t out_stride, int64_t n_q, int64_t n_k,
                     int64_t head_dim, float scale, bool causal, int64_t q_pos0) {
  active_ops().attention_f16kv(q, q_stride, k, v, kv_stride, out, out_stride, n_q, n_k, head_dim,
                               scale, causal, q_pos0);
}
void f32_to_f16_row(const float* src, uint16_t* dst, int64_t n) { active_ops().f32_to_f16_row(src, dst, n); }

}  // namespace taihri::kernels
