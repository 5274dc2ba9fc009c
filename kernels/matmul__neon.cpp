// AArch64 baseline (Advanced SIMD) tiles. A rows16 group is four quarters of 4 rows: quarter q of
// every 64-byte chunk holds rows 4q..4q+3, 4 consecutive k each, which is one 128-bit register.
// Without dotprod the byte products go through vmull_s8 and two pairwise adds.
#include <arm_neon.h>

#include <algorithm>
#include <cstring>

#include "kernels/kernel_table.h"
#include "kernels/mca_markers.h"

namespace taihri::kernels::neon {
namespace {

constexpr int kQRows = 2;  // activation rows of a q8_0/q4_0 register tile

int8x16_t broadcast4(const int8_t* p) {
  int32_t v;
  std::memcpy(&v, p, 4);
  return vreinterpretq_s8_s32(vdupq_n_s32(v));
}

// Per 32-bit lane: the sum of the 4 products of w and x.
int32x4_t add_dot(int32x4_t acc, int8x16_t w, int8x16_t x) {
  const int16x8_t lo = vmull_s8(vget_low_s8(w), vget_low_s8(x));
  const int16x8_t hi = vmull_high_s8(w, x);
  return vaddq_s32(acc, vpaddq_s32(vpaddlq_s16(lo), vpaddlq_s16(hi)));
}

float32x4_t load_scales(const uint8_t* p) {
  uint16_t h[4];
  std::memcpy(h, p, 8);
  return vcvt_f32_f16(vreinterpret_f16_u16(vld1_u16(h)));
}

// One group against MR <= kQRows activation rows (4 quarters x MR int32 and f32 accumulators).
// q8 weights are re-signed (stored +128), so the q8 sum needs no offset correction.
template <bool kQ4, int MR>
void q_group(const PreparedActivations& a, int64_t m0, const uint8_t* group, float* out, int64_t ld) {
  constexpr int64_t kBlockBytes = rows16_block_bytes(kQ4 ? WeightFormat::Q4_0 : WeightFormat::Q8_0);
  constexpr int32_t kOffset = kQ4 ? 8 : 0;
  const int64_t blocks = a.blocks;
  float32x4_t acc[MR][4];
  for (int m = 0; m < MR; ++m) {
    for (int q = 0; q < 4; ++q) acc[m][q] = vdupq_n_f32(0.0f);
  }
  for (int64_t b = 0; b < blocks; ++b) {
    const uint8_t* blk = group + b * kBlockBytes;
    int32x4_t isum[MR][4];
    const int8_t* xb[MR];
    for (int m = 0; m < MR; ++m) {
      const int64_t row = (m0 + m) * blocks + b;
      for (int q = 0; q < 4; ++q) isum[m][q] = vdupq_n_s32(-kOffset * a.sum[row]);
      xb[m] = a.q + row * kQBlock;
    }
    if constexpr (kQ4) {
      for (int j = 0; j < 4; ++j) {
        TAIHRI_MCA_BEGIN("neon", 4, MR, kGroupRows, 8);
        for (int q = 0; q < 4; ++q) {
          const uint8x16_t packed = vld1q_u8(blk + rows16_chunk_offset(j) + q * 16);
          const int8x16_t wlo = vreinterpretq_s8_u8(vandq_u8(packed, vdupq_n_u8(0x0F)));
          const int8x16_t whi = vreinterpretq_s8_u8(vshrq_n_u8(packed, 4));
          for (int m = 0; m < MR; ++m) {
            isum[m][q] = add_dot(isum[m][q], wlo, broadcast4(xb[m] + 4 * j));
            isum[m][q] = add_dot(isum[m][q], whi, broadcast4(xb[m] + 16 + 4 * j));
          }
        }
        TAIHRI_MCA_END();
      }
    } else {
      for (int j = 0; j < 8; ++j) {
        TAIHRI_MCA_BEGIN("neon", 8, MR, kGroupRows, 4);
        for (int q = 0; q < 4; ++q) {
          const int8x16_t w = vreinterpretq_s8_u8(veorq_u8(vld1q_u8(blk + rows16_chunk_offset(j) + q * 16), vdupq_n_u8(0x80)));
          for (int m = 0; m < MR; ++m) isum[m][q] = add_dot(isum[m][q], w, broadcast4(xb[m] + 4 * j));
        }
        TAIHRI_MCA_END();
      }
    }
    for (int q = 0; q < 4; ++q) {
      const float32x4_t ws = load_scales(blk + rows16_scale_offset(4 * q));
      for (int m = 0; m < MR; ++m) {
        const float32x4_t s = vmulq_n_f32(ws, a.d[(m0 + m) * blocks + b]);
        acc[m][q] = vfmaq_f32(acc[m][q], vcvtq_f32_s32(isum[m][q]), s);
      }
    }
  }
  for (int m = 0; m < MR; ++m) {
    for (int q = 0; q < 4; ++q) vst1q_f32(out + m * ld + 4 * q, acc[m][q]);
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
  float32x4_t acc[MR][4];
  for (int m = 0; m < MR; ++m) {
    for (int q = 0; q < 4; ++q) acc[m][q] = vdupq_n_f32(0.0f);
  }
  for (int64_t k = 0; k < K; ++k) {
    float32x4_t wk[4];
    for (int q = 0; q < 4; ++q) wk[q] = vld1q_f32(w + k * kGroupRows + 4 * q);
    for (int m = 0; m < MR; ++m) {
      const float xk = a.x[(m0 + m) * K + k];
      for (int q = 0; q < 4; ++q) acc[m][q] = vfmaq_n_f32(acc[m][q], wk[q], xk);
    }
  }
  for (int m = 0; m < MR; ++m) {
    for (int q = 0; q < 4; ++q) vst1q_f32(out + m * ld + 4 * q, acc[m][q]);
  }
}

template <int MR>
void bf16_group(const PreparedActivations& a, int64_t m0, const uint8_t* group, float* out, int64_t ld) {
  const int64_t K = a.K, pairs = (K + 1) / 2;
  float32x4_t acc[MR][4];
  for (int m = 0; m < MR; ++m) {
    for (int q = 0; q < 4; ++q) acc[m][q] = vdupq_n_f32(0.0f);
  }
  for (int64_t p = 0; p < pairs; ++p) {
    const bool odd_tail = 2 * p + 1 == K;
    for (int q = 0; q < 4; ++q) {
      const uint32x4_t w = vld1q_u32(reinterpret_cast<const uint32_t*>(group + rows16_block_offset(WeightFormat::BF16, p) + q * 16));
      const float32x4_t we = vreinterpretq_f32_u32(vshlq_n_u32(w, 16));
      const float32x4_t wo = vreinterpretq_f32_u32(vandq_u32(w, vdupq_n_u32(0xFFFF0000u)));
      for (int m = 0; m < MR; ++m) {
        const float* x = a.x + (m0 + m) * K;
        acc[m][q] = vfmaq_n_f32(acc[m][q], we, x[2 * p]);
        if (!odd_tail) acc[m][q] = vfmaq_n_f32(acc[m][q], wo, x[2 * p + 1]);
      }
    }
  }
  for (int m = 0; m < MR; ++m) {
    for (int q = 0; q < 4; ++q) vst1q_f32(out + m * ld + 4 * q, acc[m][q]);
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
  for (int64_t m = 0; m < rows; ++m) {
    for (int64_t b = 0; b < blocks; ++b) {
      const int64_t n = std::min(kQBlock, K - b * kQBlock);
      float tail[kQBlock] = {};
      const float* xb = x + m * K + b * kQBlock;
      if (n < kQBlock) {
        std::copy(xb, xb + n, tail);
        xb = tail;
      }
      float32x4_t v[8];
      float32x4_t amax = vdupq_n_f32(0.0f);
      for (int i = 0; i < 8; ++i) {
        v[i] = vld1q_f32(xb + 4 * i);
        amax = vmaxq_f32(amax, vabsq_f32(v[i]));
      }
      const float scale = vmaxvq_f32(amax) / 127.0f;
      const float inv = scale != 0.0f ? 1.0f / scale : 0.0f;
      int8_t* qb = q + (m * blocks + b) * kQBlock;
      int32x4_t s = vdupq_n_s32(0);
      for (int i = 0; i < 8; i += 2) {
        // vcvtnq rounds to nearest, ties to even, like the generic nearbyint.
        const int32x4_t q0 = vcvtnq_s32_f32(vmulq_n_f32(v[i], inv));
        const int32x4_t q1 = vcvtnq_s32_f32(vmulq_n_f32(v[i + 1], inv));
        s = vaddq_s32(s, vaddq_s32(q0, q1));
        vst1_s8(qb + 4 * i, vqmovn_s16(vcombine_s16(vqmovn_s32(q0), vqmovn_s32(q1))));
      }
      d[m * blocks + b] = scale;
      sum[m * blocks + b] = vaddvq_s32(s);
    }
  }
}

}  // namespace taihri::kernels::neon
