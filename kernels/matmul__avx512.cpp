// AVX-512 (F/BW/DQ/VL) tiles: q8_0/q4_0 through vpmaddubsw + vpmaddwd (no VNNI), f32 and bf16
// weights through FMA, and the activation quantizer.
#include <algorithm>
#include <cmath>

#include "kernels/q_tile_avx512.h"

namespace taihri::kernels::avx512 {
namespace {

// vpmaddubsw saturates its int16 pair sums: q4 nibbles (<= 15) times |x| <= 127 cannot, but
// q8 bytes stored +128 could, so q8 weights are re-signed and multiplied as |x| * (sign(x) w),
// whose pair sums stay within 2 * 127 * 127.
struct BwDot {
  static constexpr bool kWholeBytes = false;
  static constexpr int32_t q8_offset = 0;
  static __m512i q8_weights(__m512i w) { return _mm512_xor_si512(w, _mm512_set1_epi8(char(0x80))); }
  static __m512i add(__m512i acc, __m512i w, __m512i x) {
    const __m512i pairs = _mm512_maddubs_epi16(w, x);
    return _mm512_add_epi32(acc, _mm512_madd_epi16(pairs, _mm512_set1_epi16(1)));
  }
  static __m512i add_q8(__m512i acc, __m512i w, __m512i x) {
    const __m512i w_signed = _mm512_mask_sub_epi8(w, _mm512_movepi8_mask(x), _mm512_setzero_si512(), w);
    return add(acc, _mm512_abs_epi8(x), w_signed);
  }
};

template <int MR, int NG>
void f32_tile_fixed(const PreparedActivations& a, int64_t m0, const uint8_t* const* groups,
                    float* out, int64_t ld) {
  const int64_t K = a.K;
  const float* x[MR];
  for (int m = 0; m < MR; ++m) x[m] = a.x + (m0 + m) * K;
  const float* w[NG];
  for (int g = 0; g < NG; ++g) w[g] = reinterpret_cast<const float*>(groups[g]);
  __m512 acc[MR][NG];
  for (int m = 0; m < MR; ++m) {
    for (int g = 0; g < NG; ++g) acc[m][g] = _mm512_setzero_ps();
  }
  for (int64_t k = 0; k < K; ++k) {
    __m512 wk[NG];
    for (int g = 0; g < NG; ++g) wk[g] = _mm512_loadu_ps(w[g] + k * kGroupRows);
    for (int m = 0; m < MR; ++m) {
      const __m512 xk = _mm512_set1_ps(x[m][k]);
      for (int g = 0; g < NG; ++g) acc[m][g] = _mm512_fmadd_ps(xk, wk[g], acc[m][g]);
    }
  }
  for (int m = 0; m < MR; ++m) {
    for (int g = 0; g < NG; ++g) _mm512_storeu_ps(out + m * ld + g * kGroupRows, acc[m][g]);
  }
}

// bf16 pairs {w[k], w[k+1]} per 32-bit lane become two f32 vectors with one shift and one AND.
template <int MR, int NG>
void bf16_tile_fixed(const PreparedActivations& a, int64_t m0, const uint8_t* const* groups,
                     float* out, int64_t ld) {
  const int64_t K = a.K, full_pairs = K / 2;
  const float* x[MR];
  for (int m = 0; m < MR; ++m) x[m] = a.x + (m0 + m) * K;
  __m512 acc[MR][NG];
  for (int m = 0; m < MR; ++m) {
    for (int g = 0; g < NG; ++g) acc[m][g] = _mm512_setzero_ps();
  }
  const __m512i high_half = _mm512_set1_epi32(int32_t(0xFFFF0000u));
  auto load_pair = [&](int g, int64_t p, __m512* even, __m512* odd) {
    const __m512i w = _mm512_loadu_si512(groups[g] + rows16_block_offset(WeightFormat::BF16, p));
    *even = _mm512_castsi512_ps(_mm512_slli_epi32(w, 16));
    *odd = _mm512_castsi512_ps(_mm512_and_si512(w, high_half));
  };
  for (int64_t p = 0; p < full_pairs; ++p) {
    __m512 we[NG], wo[NG];
    for (int g = 0; g < NG; ++g) load_pair(g, p, &we[g], &wo[g]);
    for (int m = 0; m < MR; ++m) {
      const __m512 x0 = _mm512_set1_ps(x[m][2 * p]), x1 = _mm512_set1_ps(x[m][2 * p + 1]);
      for (int g = 0; g < NG; ++g) {
        acc[m][g] = _mm512_fmadd_ps(x0, we[g], acc[m][g]);
        acc[m][g] = _mm512_fmadd_ps(x1, wo[g], acc[m][g]);
      }
    }
  }
  if (K % 2) {
    __m512 we[NG], wo[NG];
    for (int g = 0; g < NG; ++g) load_pair(g, full_pairs, &we[g], &wo[g]);
    for (int m = 0; m < MR; ++m) {
      const __m512 x0 = _mm512_set1_ps(x[m][K - 1]);
      for (int g = 0; g < NG; ++g) acc[m][g] = _mm512_fmadd_ps(x0, we[g], acc[m][g]);
    }
  }
  for (int m = 0; m < MR; ++m) {
    for (int g = 0; g < NG; ++g) _mm512_storeu_ps(out + m * ld + g * kGroupRows, acc[m][g]);
  }
}

}  // namespace

// with_tile_shape's widest shapes: up to kTileRows rows by kTileGroups groups, one row by
// kGemvGroups groups.
constexpr TileShape q8_gemv_tile{1, kGemvGroups * kGroupRows}, q8_gemm_tile{kTileRows, kTileGroups * kGroupRows};
constexpr TileShape q4_gemv_tile{1, kGemvGroups * kGroupRows}, q4_gemm_tile{kTileRows, kTileGroups * kGroupRows};
constexpr TileShape f32_gemv_tile{1, kGemvGroups * kGroupRows}, f32_gemm_tile{kTileRows, kTileGroups * kGroupRows};
constexpr TileShape bf16_gemv_tile{1, kGemvGroups * kGroupRows}, bf16_gemm_tile{kTileRows, kTileGroups * kGroupRows};

void q8_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<BwDot, false>(a, m0, mr, groups, ng, out, ld);
}

void q4_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<BwDot, true>(a, m0, mr, groups, ng, out, ld);
}

void f32_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
              int ng, float* out, int64_t ld) {
  with_tile_shape(mr, ng, [&]<int MR, int NG>() { f32_tile_fixed<MR, NG>(a, m0, groups, out, ld); });
}

void bf16_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
               int ng, float* out, int64_t ld) {
  with_tile_shape(mr, ng, [&]<int MR, int NG>() { bf16_tile_fixed<MR, NG>(a, m0, groups, out, ld); });
}

void quantize_rows(const float* x, int64_t rows, int64_t K, int8_t* q, float* d, int32_t* sum) {
  const int64_t blocks = q_blocks(K);
  const __m512 sign_off = _mm512_castsi512_ps(_mm512_set1_epi32(0x7FFFFFFF));
  for (int64_t m = 0; m < rows; ++m) {
    for (int64_t b = 0; b < blocks; ++b) {
      const float* xb = x + m * K + b * kQBlock;
      const int64_t n = std::min(kQBlock, K - b * kQBlock);
      const __mmask16 m0 = n >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << n) - 1);
      const __mmask16 m1 = n >= 32 ? __mmask16(0xFFFF) : n > 16 ? __mmask16((1u << (n - 16)) - 1) : 0;
      const __m512 v0 = _mm512_maskz_loadu_ps(m0, xb), v1 = _mm512_maskz_loadu_ps(m1, xb + 16);
      const float amax = _mm512_reduce_max_ps(
          _mm512_max_ps(_mm512_and_ps(v0, sign_off), _mm512_and_ps(v1, sign_off)));
      const float scale = amax / 127.0f;
      const __m512 inv = _mm512_set1_ps(scale != 0.0f ? 1.0f / scale : 0.0f);
      const __m512i q0 = _mm512_cvtps_epi32(_mm512_mul_ps(v0, inv));
      const __m512i q1 = _mm512_cvtps_epi32(_mm512_mul_ps(v1, inv));
      int8_t* qb = q + (m * blocks + b) * kQBlock;
      _mm_storeu_si128(reinterpret_cast<__m128i*>(qb), _mm512_cvtepi32_epi8(q0));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(qb + 16), _mm512_cvtepi32_epi8(q1));
      d[m * blocks + b] = scale;
      sum[m * blocks + b] = _mm512_reduce_add_epi32(_mm512_add_epi32(q0, q1));
    }
  }
}

}  // namespace taihri::kernels::avx512
