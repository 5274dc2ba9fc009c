// AArch64 dotprod tiles: sdot adds 4 byte products per 32-bit lane, so one instruction covers a
// quarter (4 rows x 4 k) of a rows16 chunk against a 4-byte broadcast of the activations.
#include <arm_neon.h>

#include <cstring>
#include <utility>

#include "kernels/kernel_table.h"
#include "kernels/mca_markers.h"

namespace taihri::kernels::dotprod {
namespace {

constexpr int kQRows = 2;  // activation rows of a register tile

// Calls f.template operator()<J>() for J = 0 .. N-1: sdot by element takes its lane as a
// constant, so the loop over the 4-byte lanes of the activations is unrolled in the source.
template <int N, class F>
void unrolled(F&& f) {
  [&]<int... J>(std::integer_sequence<int, J...>) { (f.template operator()<J>(), ...); }(std::make_integer_sequence<int, N>());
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
    TAIHRI_MCA_BEGIN("dotprod", kQ4 ? 4 : 8, MR, kGroupRows, kQBlock);
    const uint8_t* blk = group + b * kBlockBytes;
    __builtin_prefetch(blk + 8 * kBlockBytes);
    int32x4_t isum[MR][4];
    // A block's 32 activations of a row in two registers; sdot by element picks the 4 k of a
    // chunk from them, where a broadcast per chunk cost a load and a dup (and, unrolled, spills).
    int8x16_t x[MR][2];
    for (int m = 0; m < MR; ++m) {
      const int64_t row = (m0 + m) * blocks + b;
      for (int q = 0; q < 4; ++q) isum[m][q] = vdupq_n_s32(-kOffset * a.sum[row]);
      x[m][0] = vld1q_s8(a.q + row * kQBlock);
      x[m][1] = vld1q_s8(a.q + row * kQBlock + 16);
    }
    if constexpr (kQ4) {
      unrolled<4>([&]<int J>() {
        for (int q = 0; q < 4; ++q) {
          const uint8x16_t packed = vld1q_u8(blk + rows16_chunk_offset(J) + q * 16);
          const int8x16_t wlo = vreinterpretq_s8_u8(vandq_u8(packed, vdupq_n_u8(0x0F)));
          const int8x16_t whi = vreinterpretq_s8_u8(vshrq_n_u8(packed, 4));
          for (int m = 0; m < MR; ++m) {
            isum[m][q] = vdotq_laneq_s32(isum[m][q], wlo, x[m][0], J);
            isum[m][q] = vdotq_laneq_s32(isum[m][q], whi, x[m][1], J);
          }
        }
      });
    } else {
      unrolled<8>([&]<int J>() {
        for (int q = 0; q < 4; ++q) {
          const int8x16_t w = vreinterpretq_s8_u8(veorq_u8(vld1q_u8(blk + rows16_chunk_offset(J) + q * 16), vdupq_n_u8(0x80)));
          for (int m = 0; m < MR; ++m) isum[m][q] = vdotq_laneq_s32(isum[m][q], w, x[m][J / 4], J % 4);
        }
      });
    }
    for (int q = 0; q < 4; ++q) {
      const float32x4_t ws = load_scales(blk + rows16_scale_offset(4 * q));
      for (int m = 0; m < MR; ++m) {
        const float32x4_t s = vmulq_n_f32(ws, a.d[(m0 + m) * blocks + b]);
        acc[m][q] = vfmaq_f32(acc[m][q], vcvtq_f32_s32(isum[m][q]), s);
      }
    }
    TAIHRI_MCA_END();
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
