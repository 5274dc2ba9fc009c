// The f32 ops for avx512 (xsimd::avx512bw batches).
#include "kernels/ops_simd.h"

namespace taihri::kernels::avx512 {

OpsTable ops_table() { return SimdOps<xsimd::avx512bw>::table("avx512 (xsimd)"); }

}  // namespace taihri::kernels::avx512
