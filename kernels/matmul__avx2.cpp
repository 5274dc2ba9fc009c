// AVX2 tiles. 256-bit vectors see a rows16 group as two halves of 8 rows (the low and high 32
// bytes of every 64-byte chunk); q8_0/q4_0 go through vpmaddubsw + vpmaddwd, f32 and bf16
// weights through FMA.
#include <immintrin.h>

#include <algorithm>
#include <cstring>

#include "kernels/kernel_table.h"

namespace taihri::kernels::avx2 {
namespace {

constexpr int kQRows = 2;  // activation rows of a q8_0/q4_0 register tile

__m256i broadcast4(const int8_t* p) {
  int32_t v;
  std::memcpy(&v, p, 4);
  return _mm256_set1_epi32(v);
}

__m256i add_dot(__m256i acc, __m256i w_unsigned, __m256i x_signed) {
  const __m256i pairs = _mm256_maddubs_epi16(w_unsigned, x_signed);
  return _mm256_add_epi32(acc, _mm256_madd_epi16(pairs, _mm256_set1_epi16(1)));
}

// One group (both halves) against MR <= kQRows activation rows; 16 ymm registers allow no more.
// q8 weights are re-signed and multiplied as |x| * (sign(x) w) so the int16 pair sums of
// vpmaddubsw cannot saturate (see matmul__avx512.cpp); the q4 nibbles need no such care.
template <bool kQ4, int MR>
void q_group(const PreparedActivations& a, int64_t m0, const uint8_t* group, float* out, int64_t ld) {
  constexpr int64_t kBlockBytes = rows16_block_bytes(kQ4 ? WeightFormat::Q4_0 : WeightFormat::Q8_0);
  constexpr int32_t kOffset = kQ4 ? 8 : 0;
  const int64_t blocks = a.blocks;
  __m256 acc[MR][2];
  for (int m = 0; m < MR; ++m) acc[m][0] = acc[m][1] = _mm256_setzero_ps();
  const __m256i low4 = _mm256_set1_epi8(0x0F), sign_bit = _mm256_set1_epi8(char(0x80));
  for (int64_t b = 0; b < blocks; ++b) {
    const uint8_t* blk = group + b * kBlockBytes;
    _mm_prefetch(reinterpret_cast<const char*>(blk + 8 * kBlockBytes), _MM_HINT_T0);
    __m256i isum[MR][2];
    const int8_t* xb[MR];
    for (int m = 0; m < MR; ++m) {
      const int64_t row = (m0 + m) * blocks + b;
      isum[m][0] = isum[m][1] = _mm256_set1_epi32(-kOffset * a.sum[row]);
      xb[m] = a.q + row * kQBlock;
    }
    if constexpr (kQ4) {
      for (int j = 0; j < 4; ++j) {
        __m256i wlo[2], whi[2];
        for (int h = 0; h < 2; ++h) {
          const __m256i packed = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(blk + rows16_chunk_offset(j) + h * 32));
          wlo[h] = _mm256_and_si256(packed, low4);
          whi[h] = _mm256_and_si256(_mm256_srli_epi16(packed, 4), low4);
        }
        for (int m = 0; m < MR; ++m) {
          const __m256i xlo = broadcast4(xb[m] + 4 * j), xhi = broadcast4(xb[m] + 16 + 4 * j);
          for (int h = 0; h < 2; ++h) {
            isum[m][h] = add_dot(isum[m][h], wlo[h], xlo);
            isum[m][h] = add_dot(isum[m][h], whi[h], xhi);
          }
        }
      }
    } else {
      for (int j = 0; j < 8; ++j) {
        __m256i w[2];
        for (int h = 0; h < 2; ++h) {
          w[h] = _mm256_xor_si256(
              _mm256_loadu_si256(reinterpret_cast<const __m256i*>(blk + rows16_chunk_offset(j) + h * 32)), sign_bit);
        }
        for (int m = 0; m < MR; ++m) {
          const __m256i x = broadcast4(xb[m] + 4 * j), xabs = _mm256_abs_epi8(x);
          for (int h = 0; h < 2; ++h) isum[m][h] = add_dot(isum[m][h], xabs, _mm256_sign_epi8(w[h], x));
        }
      }
    }
    __m256 wscale[2];
    for (int h = 0; h < 2; ++h) {
      wscale[h] = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(blk + rows16_scale_offset(8 * h))));
    }
    for (int m = 0; m < MR; ++m) {
      const __m256 xscale = _mm256_set1_ps(a.d[(m0 + m) * blocks + b]);
      for (int h = 0; h < 2; ++h) {
        acc[m][h] = _mm256_fmadd_ps(_mm256_cvtepi32_ps(isum[m][h]), _mm256_mul_ps(wscale[h], xscale), acc[m][h]);
      }
    }
  }
  for (int m = 0; m < MR; ++m) {
    for (int h = 0; h < 2; ++h) _mm256_storeu_ps(out + m * ld + h * 8, acc[m][h]);
  }
}

template <bool kQ4>
void q_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups, int ng,
            float* out, int64_t ld) {
  for (int g = 0; g < ng; ++g) {
    for (int m = 0; m < mr; m += kQRows) {
      float* o = out + m * ld + g * kGroupRows;
      if (mr - m >= kQRows) q_group<kQ4, kQRows>(a, m0 + m, groups[g], o, ld);
      else q_group<kQ4, 1>(a, m0 + m, groups[g], o, ld);
    }
  }
}

template <int MR>
void f32_group(const PreparedActivations& a, int64_t m0, const uint8_t* group, float* out, int64_t ld) {
  const int64_t K = a.K;
  const float* w = reinterpret_cast<const float*>(group);
  __m256 acc[MR][2];
  for (int m = 0; m < MR; ++m) acc[m][0] = acc[m][1] = _mm256_setzero_ps();
  for (int64_t k = 0; k < K; ++k) {
    const __m256 w0 = _mm256_loadu_ps(w + k * kGroupRows), w1 = _mm256_loadu_ps(w + k * kGroupRows + 8);
    for (int m = 0; m < MR; ++m) {
      const __m256 xk = _mm256_set1_ps(a.x[(m0 + m) * K + k]);
      acc[m][0] = _mm256_fmadd_ps(xk, w0, acc[m][0]);
      acc[m][1] = _mm256_fmadd_ps(xk, w1, acc[m][1]);
    }
  }
  for (int m = 0; m < MR; ++m) {
    _mm256_storeu_ps(out + m * ld, acc[m][0]);
    _mm256_storeu_ps(out + m * ld + 8, acc[m][1]);
  }
}

template <int MR>
void bf16_group(const PreparedActivations& a, int64_t m0, const uint8_t* group, float* out, int64_t ld) {
  const int64_t K = a.K, pairs = (K + 1) / 2;
  __m256 acc[MR][2];
  for (int m = 0; m < MR; ++m) acc[m][0] = acc[m][1] = _mm256_setzero_ps();
  const __m256i high_half = _mm256_set1_epi32(int32_t(0xFFFF0000u));
  for (int64_t p = 0; p < pairs; ++p) {
    __m256 we[2], wo[2];
    for (int h = 0; h < 2; ++h) {
      const __m256i w = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(group + rows16_block_offset(WeightFormat::BF16, p) + h * 32));
      we[h] = _mm256_castsi256_ps(_mm256_slli_epi32(w, 16));
      wo[h] = _mm256_castsi256_ps(_mm256_and_si256(w, high_half));
    }
    const bool odd_tail = 2 * p + 1 == K;
    for (int m = 0; m < MR; ++m) {
      const float* x = a.x + (m0 + m) * K;
      const __m256 x0 = _mm256_set1_ps(x[2 * p]);
      for (int h = 0; h < 2; ++h) acc[m][h] = _mm256_fmadd_ps(x0, we[h], acc[m][h]);
      if (!odd_tail) {
        const __m256 x1 = _mm256_set1_ps(x[2 * p + 1]);
        for (int h = 0; h < 2; ++h) acc[m][h] = _mm256_fmadd_ps(x1, wo[h], acc[m][h]);
      }
    }
  }
  for (int m = 0; m < MR; ++m) {
    _mm256_storeu_ps(out + m * ld, acc[m][0]);
    _mm256_storeu_ps(out + m * ld + 8, acc[m][1]);
  }
}

}  // namespace

// q8_0/q4_0: kQRows rows by one group; f32/bf16: up to kTileRows rows by one group.
constexpr TileShape q8_gemv_tile{1, kGroupRows}, q8_gemm_tile{kQRows, kGroupRows};
constexpr TileShape q4_gemv_tile{1, kGroupRows}, q4_gemm_tile{kQRows, kGroupRows};
constexpr TileShape f32_gemv_tile{1, kGroupRows}, f32_gemm_tile{kTileRows, kGroupRows};
constexpr TileShape bf16_gemv_tile{1, kGroupRows}, bf16_gemm_tile{kTileRows, kGroupRows};

void q8_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<false>(a, m0, mr, groups, ng, out, ld);
}

void q4_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<true>(a, m0, mr, groups, ng, out, ld);
}

void f32_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
              int ng, float* out, int64_t ld) {
  for (int g = 0; g < ng; ++g) {
    with_tile_shape(mr, 1, [&]<int MR, int>() { f32_group<MR>(a, m0, groups[g], out + g * kGroupRows, ld); });
  }
}

void bf16_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
               int ng, float* out, int64_t ld) {
  for (int g = 0; g < ng; ++g) {
    with_tile_shape(mr, 1, [&]<int MR, int>() { bf16_group<MR>(a, m0, groups[g], out + g * kGroupRows, ld); });
  }
}

void quantize_rows(const float* x, int64_t rows, int64_t K, int8_t* q, float* d, int32_t* sum) {
  const int64_t blocks = q_blocks(K);
  const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7FFFFFFF));
  for (int64_t m = 0; m < rows; ++m) {
    for (int64_t b = 0; b < blocks; ++b) {
      const int64_t n = std::min(kQBlock, K - b * kQBlock);
      alignas(32) float tail[kQBlock] = {};
      const float* xb = x + m * K + b * kQBlock;
      if (n < kQBlock) {
        std::copy(xb, xb + n, tail);
        xb = tail;
      }
      __m256 v[4], amax = _mm256_setzero_ps();
      for (int i = 0; i < 4; ++i) {
        v[i] = _mm256_loadu_ps(xb + 8 * i);
        amax = _mm256_max_ps(amax, _mm256_and_ps(v[i], abs_mask));
      }
      __m128 m4 = _mm_max_ps(_mm256_castps256_ps128(amax), _mm256_extractf128_ps(amax, 1));
      m4 = _mm_max_ps(m4, _mm_movehl_ps(m4, m4));
      m4 = _mm_max_ss(m4, _mm_shuffle_ps(m4, m4, 1));
      const float scale = _mm_cvtss_f32(m4) / 127.0f;
      const __m256 inv = _mm256_set1_ps(scale != 0.0f ? 1.0f / scale : 0.0f);
      __m256i qi[4];
      for (int i = 0; i < 4; ++i) qi[i] = _mm256_cvtps_epi32(_mm256_mul_ps(v[i], inv));
      // Narrow int32 -> int8 with saturating packs; the packs interleave 128-bit lanes, which
      // the final permute undoes.
      const __m256i w01 = _mm256_packs_epi32(qi[0], qi[1]), w23 = _mm256_packs_epi32(qi[2], qi[3]);
      const __m256i bytes = _mm256_permutevar8x32_epi32(_mm256_packs_epi16(w01, w23),
                                                        _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(q + (m * blocks + b) * kQBlock), bytes);
      const __m256i s = _mm256_add_epi32(_mm256_add_epi32(qi[0], qi[1]), _mm256_add_epi32(qi[2], qi[3]));
      __m128i s4 = _mm_add_epi32(_mm256_castsi256_si128(s), _mm256_extracti128_si256(s, 1));
      s4 = _mm_add_epi32(s4, _mm_shuffle_epi32(s4, 0x4E));
      s4 = _mm_add_epi32(s4, _mm_shuffle_epi32(s4, 0xB1));
      d[m * blocks + b] = scale;
      sum[m * blocks + b] = _mm_cvtsi128_si32(s4);
    }
  }
}

}  // namespace taihri::kernels::avx2
