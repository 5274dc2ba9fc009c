// q8_0/q4_0 tiles with vpdpbusd: unsigned weight bytes (q8 stored +128, q4 nibbles) times signed
// activation bytes; the offset comes back out through the activation block sums.
#include "kernels/q_tile_avx512.h"

namespace taihri::kernels::avx512vnni {
namespace {

struct VnniDot {
  static constexpr bool kWholeBytes = true;
  static constexpr int32_t q8_offset = 128;
  static __m512i q8_weights(__m512i w) { return w; }
  static __m512i add(__m512i acc, __m512i w, __m512i x) { return _mm512_dpbusd_epi32(acc, w, x); }
  static __m512i add_q8(__m512i acc, __m512i w, __m512i x) { return _mm512_dpbusd_epi32(acc, w, x); }
};

}  // namespace

// with_tile_shape's widest shapes: up to kTileRows rows by kTileGroups groups, one row by
// kGemvGroups groups.
constexpr TileShape q8_gemv_tile{1, kGemvGroups * kGroupRows}, q8_gemm_tile{kTileRows, kTileGroups * kGroupRows};
constexpr TileShape q4_gemv_tile{1, kGemvGroups * kGroupRows}, q4_gemm_tile{kTileRows, kTileGroups * kGroupRows};

void q8_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<VnniDot, false>(a, m0, mr, groups, ng, out, ld);
}

void q4_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<VnniDot, true>(a, m0, mr, groups, ng, out, ld);
}

}  // namespace taihri::kernels::avx512vnni
