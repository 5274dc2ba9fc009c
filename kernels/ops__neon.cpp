// The f32 ops for neon (xsimd::neon64 batches), f16 through the base AArch64 conversions.
#include <arm_neon.h>

#include "kernels/ops_simd.h"

namespace taihri::kernels::neon {
namespace {

struct HalfNeon {
  static float32x4_t load(const uint16_t* p) { return vcvt_f32_f16(vreinterpret_f16_u16(vld1_u16(p))); }
  static void store(float32x4_t x, uint16_t* p) { vst1_u16(p, vreinterpret_u16_f16(vcvt_f16_f32(x))); }
};

}  // namespace

OpsTable ops_table() { return SimdOps<xsimd::neon64, HalfNeon>::table("neon (xsimd)"); }

}  // namespace taihri::kernels::neon
