// The f32 ops for neon (xsimd::neon64 batches).
#include "kernels/ops_simd.h"

namespace taihri::kernels::neon {

OpsTable ops_table() { return SimdOps<xsimd::neon64>::table("neon (xsimd)"); }

}  // namespace taihri::kernels::neon
