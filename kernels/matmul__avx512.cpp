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

namespace {

// Lane b of the result is op over the 16 lanes of v[b] (op on bit patterns: f32 max or int32
// add), in four rounds of shuffles that halve the lanes per vector and double the vectors per
// register. The rounds leave vector 4k + l in lane 4l + k, a transposition of the 4 x 4 indices
// that is its own inverse, so the inputs go in transposed.
template <class Op>
__m512 reduce_each_of_16(const __m512* v, Op op) {
  __m512 half[8], quarter[4], eighth[2];
  auto in = [&](int b) { return v[(b % 4) * 4 + b / 4]; };
  for (int i = 0; i < 8; ++i) {
    const __m512 a = in(2 * i), b = in(2 * i + 1);
    half[i] = op(_mm512_shuffle_f32x4(a, b, 0x44), _mm512_shuffle_f32x4(a, b, 0xEE));
  }
  for (int i = 0; i < 4; ++i) {
    const __m512 a = half[2 * i], b = half[2 * i + 1];
    quarter[i] = op(_mm512_shuffle_f32x4(a, b, 0x88), _mm512_shuffle_f32x4(a, b, 0xDD));
  }
  for (int i = 0; i < 2; ++i) {
    const __m512 a = quarter[2 * i], b = quarter[2 * i + 1];
    eighth[i] = op(_mm512_shuffle_ps(a, b, 0x44), _mm512_shuffle_ps(a, b, 0xEE));
  }
  return op(_mm512_shuffle_ps(eighth[0], eighth[1], 0x88), _mm512_shuffle_ps(eighth[0], eighth[1], 0xDD));
}

// Blocks [b0, b0 + n) of one row (n <= 16; x at the row's start, K its length): the scalar twin's
// scale = max|x| / 127 and 1 / scale, sixteen at a time as vector divisions (the same IEEE
// results), and each block's sum from one reduction of sixteen.
void quantize_blocks(const float* x, int64_t K, int64_t b0, int n, int8_t* q, float* d, int32_t* sum) {
  const __m512 sign_off = _mm512_castsi512_ps(_mm512_set1_epi32(0x7FFFFFFF));
  // Block b's two vectors (b < n), zero past the row's end: only its last block can be short.
  const bool full = (b0 + n) * kQBlock <= K;
  auto load_block = [&](int b, __m512& lo, __m512& hi) {
    const float* xb = x + (b0 + b) * kQBlock;
    const int64_t len = full ? kQBlock : std::min(kQBlock, K - (b0 + b) * kQBlock);
    const __mmask16 m0 = len >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << len) - 1);
    const __mmask16 m1 = len >= 32 ? __mmask16(0xFFFF) : len > 16 ? __mmask16((1u << (len - 16)) - 1) : 0;
    lo = _mm512_maskz_loadu_ps(m0, xb);
    hi = _mm512_maskz_loadu_ps(m1, xb + 16);
  };
  __m512 amax[16];
  for (int b = 0; b < 16; ++b) {
    __m512 lo = _mm512_setzero_ps(), hi = lo;
    if (b < n) load_block(b, lo, hi);
    amax[b] = _mm512_max_ps(_mm512_and_ps(lo, sign_off), _mm512_and_ps(hi, sign_off));
  }
  const __m512 block_max = reduce_each_of_16(amax, [](__m512 a, __m512 b) { return _mm512_max_ps(a, b); });
  const __m512 scale = _mm512_div_ps(block_max, _mm512_set1_ps(127.0f));
  const __mmask16 nonzero = _mm512_cmp_ps_mask(scale, _mm512_setzero_ps(), _CMP_NEQ_OQ);
  alignas(64) float inv[16];
  _mm512_store_ps(inv, _mm512_maskz_div_ps(nonzero, _mm512_set1_ps(1.0f), scale));
  const __mmask16 valid = __mmask16((1u << n) - 1);
  _mm512_mask_storeu_ps(d + b0, valid, scale);
  __m512 block_sum[16];
  for (int b = 0; b < 16; ++b) {
    if (b >= n) {
      block_sum[b] = _mm512_setzero_ps();
      continue;
    }
    __m512 lo, hi;
    load_block(b, lo, hi);
    const __m512 s = _mm512_set1_ps(inv[b]);
    const __m512i q0 = _mm512_cvtps_epi32(_mm512_mul_ps(lo, s));
    const __m512i q1 = _mm512_cvtps_epi32(_mm512_mul_ps(hi, s));
    int8_t* qb = q + (b0 + b) * kQBlock;
    _mm_storeu_si128(reinterpret_cast<__m128i*>(qb), _mm512_cvtepi32_epi8(q0));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(qb + 16), _mm512_cvtepi32_epi8(q1));
    block_sum[b] = _mm512_castsi512_ps(_mm512_add_epi32(q0, q1));
  }
  const __m512 sums = reduce_each_of_16(block_sum, [](__m512 a, __m512 b) {
    return _mm512_castsi512_ps(_mm512_add_epi32(_mm512_castps_si512(a), _mm512_castps_si512(b)));
  });
  _mm512_mask_storeu_epi32(sum + b0, valid, _mm512_castps_si512(sums));
}

}  // namespace

void quantize_rows(const float* x, int64_t rows, int64_t K, int8_t* q, float* d, int32_t* sum) {
  const int64_t blocks = q_blocks(K);
  for (int64_t m = 0; m < rows; ++m) {
    for (int64_t b0 = 0; b0 < blocks; b0 += 16) {
      quantize_blocks(x + m * K, K, b0, int(std::min<int64_t>(16, blocks - b0)), q + m * blocks * kQBlock,
                      d + m * blocks, sum + m * blocks);
    }
  }
}

}  // namespace taihri::kernels::avx512
