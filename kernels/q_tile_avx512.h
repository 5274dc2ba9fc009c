// The q8_0/q4_0 tile kernel for 512-bit vectors, shared by the AVX-512BW and AVX-512 VNNI files:
// each instantiates it with its own byte dot product. Included only by *__avx512*.cpp; everything
// is in an anonymous namespace so no instantiation is shared between files built with different
// ISA flags.
#pragma once

#include <immintrin.h>

#include <cstring>

#include "kernels/kernel_table.h"

namespace taihri::kernels {
namespace {

inline __m512i broadcast4(const int8_t* p) {
  int32_t v;
  std::memcpy(&v, p, 4);
  return _mm512_set1_epi32(v);
}

// Dot::add(acc, w, x) adds, per 32-bit lane, the 4 products of unsigned weight bytes w and
// signed activation bytes x (Dot::kWholeBytes: for any w up to 255, not only nibbles); Dot::q8_offset is what the q8 weight bytes carry above the signed
// value after Dot::q8_weights (128 for raw storage, 0 when Dot re-signs them).
//
// Register tile: MR activation rows x NG groups of 16 rows. Per block of 32 k: 8 (q8) or 4 (q4)
// 64-byte weight loads feed MR*NG*8 dot products; the int32 block sums then go to the f32
// accumulators with the block's two scales, exactly as in the generic twin.
template <class Dot, bool kQ4, int MR, int NG>
void q_tile_fixed(const PreparedActivations& a, int64_t m0, const uint8_t* const* groups,
                  float* out, int64_t ld) {
  constexpr int64_t kBlockBytes = rows16_block_bytes(kQ4 ? WeightFormat::Q4_0 : WeightFormat::Q8_0);
  constexpr int32_t kOffset = kQ4 ? 8 : Dot::q8_offset;
  const int64_t blocks = a.blocks, x_stride = blocks * kQBlock;
  // Plain pointers advanced per block (row m at + m * stride): arrays of row pointers make GCC
  // keep them in vector registers and extract them on every access.
  const int8_t* xq = a.q + m0 * x_stride;
  const float* xd = a.d + m0 * blocks;
  const int32_t* xs = a.sum + m0 * blocks;
  static_assert(NG <= 4);
  const uint8_t* w0 = groups[0];
  const uint8_t* w1 = groups[NG > 1 ? 1 : 0];
  const uint8_t* w2 = groups[NG > 2 ? 2 : 0];
  const uint8_t* w3 = groups[NG > 3 ? 3 : 0];
  __m512 acc[MR][NG];
  for (int m = 0; m < MR; ++m) {
    for (int g = 0; g < NG; ++g) acc[m][g] = _mm512_setzero_ps();
  }
  const __m512i low4 = _mm512_set1_epi8(0x0F);
  // Chunk j of a block is at kRows16ScalesBytes + j * kRows16ChunkBytes (rows16_chunk_offset):
  // written out, since with the call inlined GCC 12 allocates the AVX-512BW tile's registers
  // differently (the same instructions, another order; this keeps its object code unchanged).
  for (int64_t b = 0; b < blocks; ++b, xq += kQBlock, ++xd, ++xs, w0 += kBlockBytes, w1 += kBlockBytes,
               w2 += kBlockBytes, w3 += kBlockBytes) {
    const uint8_t* blk[4] = {w0, w1, w2, w3};
    if constexpr (MR == 1 && kQ4) {
      // Every line of the block 8 ahead: with one line per block, the q4 GEMV read 78-80% of
      // the plain read's rate on 2048x12288, with every line 89-96% (docs/kernels.md); q8
      // gained nothing from it.
      for (int g = 0; g < NG; ++g) {
        for (int64_t line = 0; line < kBlockBytes; line += 64) {
          _mm_prefetch(reinterpret_cast<const char*>(blk[g] + 8 * kBlockBytes + line), _MM_HINT_T0);
        }
      }
    } else {
      for (int g = 0; g < NG; ++g) {
        _mm_prefetch(reinterpret_cast<const char*>(blk[g] + 8 * kBlockBytes), _MM_HINT_T0);
      }
    }
    __m512i isum[MR][NG];
    for (int m = 0; m < MR; ++m) {
      const __m512i init = _mm512_set1_epi32(-kOffset * xs[m * blocks]);
      for (int g = 0; g < NG; ++g) isum[m][g] = init;
    }
    if constexpr (kQ4) {
      // High nibbles go to their own sums (two independent chains per tile). Where the dot
      // product takes whole bytes (Dot::kWholeBytes), they are multiplied in place as 16 n,
      // masked without a shift, and the sums divided by 16 exactly at the end.
      __m512i isum_hi[MR][NG];
      for (int m = 0; m < MR; ++m) {
        for (int g = 0; g < NG; ++g) isum_hi[m][g] = _mm512_setzero_si512();
      }
      for (int j = 0; j < 4; ++j) {
        __m512i wlo[NG], whi16[NG];
        for (int g = 0; g < NG; ++g) {
          const __m512i packed = _mm512_loadu_si512(blk[g] + kRows16ScalesBytes + j * kRows16ChunkBytes);
          wlo[g] = _mm512_and_si512(packed, low4);
          whi16[g] = Dot::kWholeBytes ? _mm512_andnot_si512(low4, packed)
                                      : _mm512_and_si512(_mm512_srli_epi16(packed, 4), low4);
        }
        for (int m = 0; m < MR; ++m) {
          const __m512i xlo = broadcast4(xq + m * x_stride + 4 * j);
          const __m512i xhi = broadcast4(xq + m * x_stride + 16 + 4 * j);
          for (int g = 0; g < NG; ++g) {
            isum[m][g] = Dot::add(isum[m][g], wlo[g], xlo);
            isum_hi[m][g] = Dot::add(isum_hi[m][g], whi16[g], xhi);
          }
        }
      }
      for (int m = 0; m < MR; ++m) {
        for (int g = 0; g < NG; ++g) {
          isum[m][g] = _mm512_add_epi32(
              isum[m][g], Dot::kWholeBytes ? _mm512_srai_epi32(isum_hi[m][g], 4) : isum_hi[m][g]);
        }
      }
    } else {
      for (int j = 0; j < 8; ++j) {
        __m512i w[NG];
        for (int g = 0; g < NG; ++g) {
          w[g] = Dot::q8_weights(_mm512_loadu_si512(blk[g] + kRows16ScalesBytes + j * kRows16ChunkBytes));
        }
        for (int m = 0; m < MR; ++m) {
          const __m512i x = broadcast4(xq + m * x_stride + 4 * j);
          for (int g = 0; g < NG; ++g) isum[m][g] = Dot::add_q8(isum[m][g], w[g], x);
        }
      }
    }
    __m512 wscale[NG];
    for (int g = 0; g < NG; ++g) {
      wscale[g] = _mm512_cvtph_ps(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(blk[g] + rows16_scale_offset(0))));
    }
    for (int m = 0; m < MR; ++m) {
      const __m512 xscale = _mm512_set1_ps(xd[m * blocks]);
      for (int g = 0; g < NG; ++g) {
        acc[m][g] = _mm512_fmadd_ps(_mm512_cvtepi32_ps(isum[m][g]),
                                    _mm512_mul_ps(wscale[g], xscale), acc[m][g]);
      }
    }
  }
  for (int m = 0; m < MR; ++m) {
    for (int g = 0; g < NG; ++g) _mm512_storeu_ps(out + m * ld + g * kGroupRows, acc[m][g]);
  }
}

template <class Dot, bool kQ4>
void q_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups, int ng,
            float* out, int64_t ld) {
  with_tile_shape(mr, ng, [&]<int MR, int NG>() { q_tile_fixed<Dot, kQ4, MR, NG>(a, m0, groups, out, ld); });
}

}  // namespace
}  // namespace taihri::kernels
