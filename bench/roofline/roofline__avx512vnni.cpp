// Peak loop for vpdpbusd (64 byte multiply-adds per instruction).
#include <immintrin.h>

#include "bench/roofline/roofline_loops.h"

namespace taihri::roofline::avx512vnni {

double int8_dot_peak_loop(int64_t iterations) {
  __m512i acc[12];
  for (int i = 0; i < 12; ++i) acc[i] = _mm512_set1_epi32(i);
  const __m512i w = _mm512_set1_epi8(3), x = _mm512_set1_epi8(-2);
  for (int64_t it = 0; it < iterations; ++it) {
    for (int i = 0; i < 12; ++i) acc[i] = _mm512_dpbusd_epi32(acc[i], w, x);
  }
  __m512i s = acc[0];
  for (int i = 1; i < 12; ++i) s = _mm512_add_epi32(s, acc[i]);
  volatile int sink = _mm512_cvtsi512_si32(s);
  (void)sink;
  return double(iterations) * 12 * 64 * 2;
}

}  // namespace taihri::roofline::avx512vnni
