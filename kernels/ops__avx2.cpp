// The f32 ops for avx2 (xsimd::fma3<xsimd::avx2> batches), f16 through F16C.
#include <immintrin.h>

#include "kernels/ops_simd.h"

namespace taihri::kernels::avx2 {
namespace {

struct HalfF16c {
  static __m256 load(const uint16_t* p) { return _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p))); }
  static void store(__m256 x, uint16_t* p) {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(p), _mm256_cvtps_ph(x, _MM_FROUND_TO_NEAREST_INT));
  }
};

}  // namespace

OpsTable ops_table() { return SimdOps<xsimd::fma3<xsimd::avx2>, HalfF16c>::table("avx2 (xsimd)"); }

}  // namespace taihri::kernels::avx2
