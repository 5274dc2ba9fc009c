// AArch64 i8mm tiles: smmla multiplies a 2x8 by an 8x2 int8 block (32 products) per
// instruction, so two activation rows are handled together. The rows16 layout keeps 4 k per
// row per chunk; zipping the 32-bit lanes of chunks j and j+1 gives 8 consecutive k of two rows,
// the operand smmla wants. Accumulators hold 2x2 blocks {(m, r), (m, r+1), (m+1, r), (m+1, r+1)}.
#include <arm_neon.h>

#include <cstring>

#include "kernels/kernel_table.h"
#include "kernels/mca_markers.h"

namespace taihri::kernels::i8mm {
namespace {

float32x4_t load_scales(const uint8_t* p) {
  uint16_t h[4];
  std::memcpy(h, p, 8);
  return vcvt_f32_f16(vreinterpret_f16_u16(vld1_u16(h)));
}

// Rows m and m + 1 (the same row twice when only one is left) against one group.
template <bool kQ4>
void q_group_pair(const PreparedActivations& a, int64_t m, int64_t m_next, const uint8_t* group,
                  float* out, float* out_next) {
  constexpr int64_t kBlockBytes = rows16_block_bytes(kQ4 ? WeightFormat::Q4_0 : WeightFormat::Q8_0);
  constexpr int32_t kOffset = kQ4 ? 8 : 0;  // q8 bytes are re-signed below
  const int64_t blocks = a.blocks;
  // acc[q][h]: quarter q (rows 4q..4q+3), h = 0 for rows 4q, 4q+1 and 1 for 4q+2, 4q+3.
  float32x4_t acc[4][2];
  for (int q = 0; q < 4; ++q) acc[q][0] = acc[q][1] = vdupq_n_f32(0.0f);
  for (int64_t b = 0; b < blocks; ++b) {
    TAIHRI_MCA_BEGIN("i8mm", kQ4 ? 4 : 8, 2, kGroupRows, kQBlock);
    const uint8_t* blk = group + b * kBlockBytes;
    __builtin_prefetch(blk + 8 * kBlockBytes);
    const int64_t row0 = m * blocks + b, row1 = m_next * blocks + b;
    const int8_t* x0 = a.q + row0 * kQBlock;
    const int8_t* x1 = a.q + row1 * kQBlock;
    const int32x4_t init = vcombine_s32(vdup_n_s32(-kOffset * a.sum[row0]), vdup_n_s32(-kOffset * a.sum[row1]));
    int32x4_t isum[4][2];
    for (int q = 0; q < 4; ++q) isum[q][0] = isum[q][1] = init;
    // k octets 0..3 of the block; for q4, octet o comes from chunks (2(o%2), 2(o%2)+1), low
    // nibbles for o < 2 and high nibbles for o >= 2.
    for (int o = 0; o < 4; ++o) {
      const int8x16_t xo = vcombine_s8(vld1_s8(x0 + 8 * o), vld1_s8(x1 + 8 * o));
      for (int q = 0; q < 4; ++q) {
        int8x16_t c0, c1;
        if constexpr (kQ4) {
          const int j = 2 * (o % 2);
          const uint8x16_t p0 = vld1q_u8(blk + rows16_chunk_offset(j) + q * 16);
          const uint8x16_t p1 = vld1q_u8(blk + rows16_chunk_offset(j + 1) + q * 16);
          if (o < 2) {
            c0 = vreinterpretq_s8_u8(vandq_u8(p0, vdupq_n_u8(0x0F)));
            c1 = vreinterpretq_s8_u8(vandq_u8(p1, vdupq_n_u8(0x0F)));
          } else {
            c0 = vreinterpretq_s8_u8(vshrq_n_u8(p0, 4));
            c1 = vreinterpretq_s8_u8(vshrq_n_u8(p1, 4));
          }
        } else {
          c0 = vreinterpretq_s8_u8(veorq_u8(vld1q_u8(blk + rows16_chunk_offset(2 * o) + q * 16), vdupq_n_u8(0x80)));
          c1 = vreinterpretq_s8_u8(veorq_u8(vld1q_u8(blk + rows16_chunk_offset(2 * o + 1) + q * 16), vdupq_n_u8(0x80)));
        }
        const int32x4_t z0 = vreinterpretq_s32_s8(c0), z1 = vreinterpretq_s32_s8(c1);
        isum[q][0] = vmmlaq_s32(isum[q][0], xo, vreinterpretq_s8_s32(vzip1q_s32(z0, z1)));
        isum[q][1] = vmmlaq_s32(isum[q][1], xo, vreinterpretq_s8_s32(vzip2q_s32(z0, z1)));
      }
    }
    const float32x4_t xs = vcombine_f32(vdup_n_f32(a.d[row0]), vdup_n_f32(a.d[row1]));
    for (int q = 0; q < 4; ++q) {
      const float32x4_t ws = load_scales(blk + rows16_scale_offset(4 * q));
      const float32x4_t s0 = vmulq_f32(vcombine_f32(vget_low_f32(ws), vget_low_f32(ws)), xs);
      const float32x4_t s1 = vmulq_f32(vcombine_f32(vget_high_f32(ws), vget_high_f32(ws)), xs);
      acc[q][0] = vfmaq_f32(acc[q][0], vcvtq_f32_s32(isum[q][0]), s0);
      acc[q][1] = vfmaq_f32(acc[q][1], vcvtq_f32_s32(isum[q][1]), s1);
    }
    TAIHRI_MCA_END();
  }
  for (int q = 0; q < 4; ++q) {
    vst1_f32(out + 4 * q, vget_low_f32(acc[q][0]));
    vst1_f32(out + 4 * q + 2, vget_low_f32(acc[q][1]));
    if (out_next) {
      vst1_f32(out_next + 4 * q, vget_high_f32(acc[q][0]));
      vst1_f32(out_next + 4 * q + 2, vget_high_f32(acc[q][1]));
    }
  }
}

template <bool kQ4>
void q_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups, int ng,
            float* out, int64_t ld) {
  for (int g = 0; g < ng; ++g) {
    for (int m = 0; m < mr; m += 2) {
      float* o = out + m * ld + g * kGroupRows;
      const bool pair = mr - m >= 2;
      q_group_pair<kQ4>(a, m0 + m, pair ? m0 + m + 1 : m0 + m, groups[g], o, pair ? o + ld : nullptr);
    }
  }
}

}  // namespace

// smmla covers two activation rows; the odd last row of a tile (mr = 3) is computed twice and
// stored once. Tiles of one row (decode) are dotprod's (dispatch.cpp), which wastes nothing.
constexpr TileShape q8_gemm_tile{2, kGroupRows}, q4_gemm_tile{2, kGroupRows};

void q8_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<false>(a, m0, mr, groups, ng, out, ld);
}

void q4_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<true>(a, m0, mr, groups, ng, out, ld);
}

}  // namespace taihri::kernels::i8mm
