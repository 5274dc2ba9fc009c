// Peak loops for avx2: the int8 dot sequence of the non-VNNI q8_0/q4_0 tiles and f32 FMA.
#include <immintrin.h>

#include "bench/roofline/roofline_loops.h"

namespace taihri::roofline::avx2 {

// 12 independent chains, each feeding its own bytes back into the product so that no two
// chains compute the same value (which the compiler would share).
double int8_dot_peak_loop(int64_t iterations) {
  __m256i acc[12];
  for (int i = 0; i < 12; ++i) acc[i] = _mm256_set1_epi32(i);
  const __m256i w = _mm256_set1_epi8(3), ones = _mm256_set1_epi16(1);
  for (int64_t it = 0; it < iterations; ++it) {
    for (int i = 0; i < 12; ++i) {
      acc[i] = _mm256_add_epi32(acc[i], _mm256_madd_epi16(_mm256_maddubs_epi16(w, acc[i]), ones));
    }
  }
  __m256i s = acc[0];
  for (int i = 1; i < 12; ++i) s = _mm256_add_epi32(s, acc[i]);
  volatile int sink = _mm256_cvtsi256_si32(s);
  (void)sink;
  return double(iterations) * 12 * (256 / 8) * 2;
}

double fma_peak_loop(int64_t iterations) {
  __m256 acc[12];
  for (int i = 0; i < 12; ++i) acc[i] = _mm256_set1_ps(float(i));
  const __m256 a = _mm256_set1_ps(0.999f), b = _mm256_set1_ps(0.001f);
  for (int64_t it = 0; it < iterations; ++it) {
    for (int i = 0; i < 12; ++i) acc[i] = _mm256_fmadd_ps(acc[i], a, b);
  }
  __m256 s = acc[0];
  for (int i = 1; i < 12; ++i) s = _mm256_add_ps(s, acc[i]);
  volatile float sink = _mm256_cvtss_f32(s);
  (void)sink;
  return double(iterations) * 12 * (256 / 32) * 2;
}

}  // namespace taihri::roofline::avx2
