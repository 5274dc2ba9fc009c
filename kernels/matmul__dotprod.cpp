// AArch64 dotprod tiles: sdot adds 4 byte products per 32-bit lane, so one instruction covers a
// quarter (4 rows x 4 k) of a rows16 chunk against a 4-byte broadcast of the activations.
#include <arm_neon.h>

#include <cstring>

#include "kernels/kernel_table.h"

namespace taihri::kernels::dotprod {
namespace {

constexpr int kQRows = 2;  // activation rows of a register tile

int8x16_t broadcast4(const int8_t* p) {
  int32_t v;
  std::memcpy(&v, p, 4);
  return vreinterpretq_s8_s32(vdupq_n_s32(v));
}

float32x4_t load_scales(const uint8_t* p) {
  uint16_t h[4];
  std::memcpy(h, p, 8);
  return vcvt_f32_f16(vreinterpret_f16_u16(vld1_u16(h)));
}

template <bool kQ4, int MR>
void q_group(const PreparedActivations& a, int64_t m0, const uint8_t* group, float* out, int64_t ld) {
  constexpr int64_t kBlockBytes = rows16_block_bytes(kQ4 ? WeightFormat::Q4_0 : WeightFormat::Q8_0);
  constexpr int32_t kOffset = kQ4 ? 8 : 0;  // q8 bytes are re-signed below
  const int64_t blocks = a.blocks;
  float32x4_t acc[MR][4];
  for (int m = 0; m < MR; ++m) {
    for (int q = 0; q < 4; ++q) acc[m][q] = vdupq_n_f32(0.0f);
  }
  for (int64_t b = 0; b < blocks; ++b) {
    const uint8_t* blk = group + b * kBlockBytes;
    __builtin_prefetch(blk + 8 * kBlockBytes);
    int32x4_t isum[MR][4];
    const int8_t* xb[MR];
    for (int m = 0; m < MR; ++m) {
      const int64_t row = (m0 + m) * blocks + b;
      for (int q = 0; q < 4; ++q) isum[m][q] = vdupq_n_s32(-kOffset * a.sum[row]);
      xb[m] = a.q + row * kQBlock;
    }
    if constexpr (kQ4) {
      for (int j = 0; j < 4; ++j) {
        int8x16_t xlo[MR], xhi[MR];
        for (int m = 0; m < MR; ++m) {
          xlo[m] = broadcast4(xb[m] + 4 * j);
          xhi[m] = broadcast4(xb[m] + 16 + 4 * j);
        }
        for (int q = 0; q < 4; ++q) {
          const uint8x16_t packed = vld1q_u8(blk + rows16_chunk_offset(j) + q * 16);
          const int8x16_t wlo = vreinterpretq_s8_u8(vandq_u8(packed, vdupq_n_u8(0x0F)));
          const int8x16_t whi = vreinterpretq_s8_u8(vshrq_n_u8(packed, 4));
          for (int m = 0; m < MR; ++m) {
            isum[m][q] = vdotq_s32(isum[m][q], wlo, xlo[m]);
            isum[m][q] = vdotq_s32(isum[m][q], whi, xhi[m]);
          }
        }
      }
    } else {
      for (int j = 0; j < 8; ++j) {
        int8x16_t x[MR];
        for (int m = 0; m < MR; ++m) x[m] = broadcast4(xb[m] + 4 * j);
        for (int q = 0; q < 4; ++q) {
          const int8x16_t w = vreinterpretq_s8_u8(veorq_u8(vld1q_u8(blk + rows16_chunk_offset(j) + q * 16), vdupq_n_u8(0x80)));
          for (int m = 0; m < MR; ++m) isum[m][q] = vdotq_s32(isum[m][q], w, x[m]);
        }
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

}  // namespace

constexpr TileShape q8_gemv_tile{1, kGroupRows}, q8_gemm_tile{kQRows, kGroupRows};
constexpr TileShape q4_gemv_tile{1, kGroupRows}, q4_gemm_tile{kQRows, kGroupRows};

void q8_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<false>(a, m0, mr, groups, ng, out, ld);
}

void q4_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<true>(a, m0, mr, groups, ng, out, ld);
}

}  // namespace taihri::kernels::dotprod
