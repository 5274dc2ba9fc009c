// bf16 weights with vdpbf16ps: activations are rounded to bf16 pairs first (matmul.cpp), which
// halves the instructions of the f32 path at the cost of bf16 rounding of x.
#include <immintrin.h>

#include "kernels/kernel_table.h"

namespace taihri::kernels::avx512bf16 {
namespace {

template <int MR, int NG>
void bf16_tile_fixed(const PreparedActivations& a, int64_t m0, const uint8_t* const* groups,
                     float* out, int64_t ld) {
  const int64_t pairs = (a.K + 1) / 2;
  const uint32_t* x[MR];
  for (int m = 0; m < MR; ++m) x[m] = a.x_bf16_pairs + (m0 + m) * pairs;
  __m512 acc[MR][NG];
  for (int m = 0; m < MR; ++m) {
    for (int g = 0; g < NG; ++g) acc[m][g] = _mm512_setzero_ps();
  }
  for (int64_t p = 0; p < pairs; ++p) {
    __m512bh w[NG];
    for (int g = 0; g < NG; ++g) w[g] = (__m512bh)_mm512_loadu_si512(groups[g] + rows16_block_offset(WeightFormat::BF16, p));
    for (int m = 0; m < MR; ++m) {
      const __m512bh xp = (__m512bh)_mm512_set1_epi32(int32_t(x[m][p]));
      for (int g = 0; g < NG; ++g) acc[m][g] = _mm512_dpbf16_ps(acc[m][g], w[g], xp);
    }
  }
  for (int m = 0; m < MR; ++m) {
    for (int g = 0; g < NG; ++g) _mm512_storeu_ps(out + m * ld + g * kGroupRows, acc[m][g]);
  }
}

}  // namespace

// with_tile_shape's widest shapes: up to kTileRows rows by kTileGroups groups, one row by
// kGemvGroups groups.
constexpr TileShape bf16_gemv_tile{1, kGemvGroups * kGroupRows}, bf16_gemm_tile{kTileRows, kTileGroups * kGroupRows};

void bf16_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
               int ng, float* out, int64_t ld) {
  with_tile_shape(mr, ng, [&]<int MR, int NG>() { bf16_tile_fixed<MR, NG>(a, m0, groups, out, ld); });
}

}  // namespace taihri::kernels::avx512bf16
