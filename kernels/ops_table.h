// Internal: the function table behind the f32 ops of kernels/ops.h. The generic entries are the
// scalar twins of kernels/ops_generic.h; each SIMD ISA file exports its own table.
#pragma once

#include <cstdint>

#include "kernels/dispatch.h"

namespace taihri::kernels {

struct OpsTable {
  const char* name = nullptr;
  void (*matmul_f32)(const float*, const float*, const float*, float*, int64_t, int64_t, int64_t) = nullptr;
  void (*matmul_bf16w)(const float*, const uint16_t*, const float*, float*, int64_t, int64_t, int64_t) = nullptr;
  void (*rmsnorm)(const float*, const float*, float*, int64_t, int64_t, float) = nullptr;
  void (*layernorm)(const float*, const float*, const float*, float*, int64_t, int64_t, float) = nullptr;
  void (*softmax)(float*, int64_t) = nullptr;
  float (*exp_minus_max)(float*, int64_t) = nullptr;
  void (*gelu_tanh)(float*, int64_t) = nullptr;
  void (*gelu_erf)(float*, int64_t) = nullptr;
  void (*silu)(float*, int64_t) = nullptr;
  void (*silu_mul)(const float*, const float*, float*, int64_t) = nullptr;
  void (*add_inplace)(float*, const float*, int64_t) = nullptr;
  void (*rope_rotate_half)(float*, const float*, const float*, int64_t) = nullptr;
  void (*attention_f32)(const float*, int64_t, const float*, const float*, int64_t, float*, int64_t,
                        int64_t, int64_t, int64_t, float, bool, int64_t) = nullptr;
  void (*attention_f16kv)(const float*, int64_t, const uint16_t*, const uint16_t*, int64_t, float*, int64_t,
                          int64_t, int64_t, int64_t, float, bool, int64_t) = nullptr;
  void (*f32_to_f16_row)(const float*, uint16_t*, int64_t) = nullptr;
};

// The ops of the active ISA (kernels/dispatch.h).
const OpsTable& active_ops();

#if defined(__x86_64__)
namespace avx2 { OpsTable ops_table(); }
namespace avx512 { OpsTable ops_table(); }
#elif defined(__aarch64__)
namespace neon { OpsTable ops_table(); }
#endif

}  // namespace taihri::kernels
