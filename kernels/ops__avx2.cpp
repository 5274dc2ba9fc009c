// The f32 ops for avx2 (xsimd::fma3<xsimd::avx2> batches).
#include "kernels/ops_simd.h"

namespace taihri::kernels::avx2 {

OpsTable ops_table() { return SimdOps<xsimd::fma3<xsimd::avx2>>::table("avx2 (xsimd)"); }

}  // namespace taihri::kernels::avx2
