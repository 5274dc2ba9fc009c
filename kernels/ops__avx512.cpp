// The f32 ops for avx512 (xsimd::avx512bw batches), f16 through AVX-512F's conversions.
#include <immintrin.h>

#include "kernels/ops_simd.h"

namespace taihri::kernels::avx512 {
namespace {

struct HalfAvx512 {
  static __m512 load(const uint16_t* p) {
    return _mm512_cvtph_ps(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)));
  }
  static void store(__m512 x, uint16_t* p) {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), _mm512_cvtps_ph(x, _MM_FROUND_TO_NEAREST_INT));
  }
};

}  // namespace

OpsTable ops_table() { return SimdOps<xsimd::avx512bw, HalfAvx512>::table("avx512 (xsimd)"); }

}  // namespace taihri::kernels::avx512
