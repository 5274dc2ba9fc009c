// Peak loop for vdpbf16ps (32 bf16 multiply-adds per instruction).
#include <immintrin.h>

#include "bench/roofline/roofline_loops.h"

namespace taihri::roofline::avx512bf16 {

double bf16_dot_peak_loop(int64_t iterations) {
  __m512 acc[12];
  for (int i = 0; i < 12; ++i) acc[i] = _mm512_set1_ps(float(i));
  const __m512bh a = (__m512bh)_mm512_set1_epi16(0x3F80), b = (__m512bh)_mm512_set1_epi16(0x3A83);
  for (int64_t it = 0; it < iterations; ++it) {
    for (int i = 0; i < 12; ++i) acc[i] = _mm512_dpbf16_ps(acc[i], a, b);
  }
  __m512 s = acc[0];
  for (int i = 1; i < 12; ++i) s = _mm512_add_ps(s, acc[i]);
  volatile float sink = _mm512_cvtss_f32(s);
  (void)sink;
  return double(iterations) * 12 * 32 * 2;
}

}  // namespace taihri::roofline::avx512bf16
