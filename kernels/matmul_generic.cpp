// Scalar twins of the matmul tile kernels, reading the same rows16 layout. The integer kernels
// of every ISA must reproduce these bit for bit: int32 block sums, then per block
// acc = fma(float(sum), d_w * d_x, acc) in block order.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "kernels/kernel_table.h"
#include "kernels/ops.h"

namespace taihri::kernels::generic {
namespace {

float scale_at(const uint8_t* block, int r) {
  uint16_t h;
  std::memcpy(&h, block + rows16_scale_offset(r), 2);
  return f16_to_f32(h);
}

float bf16_at(const uint8_t* group, int64_t pair, int r, int half) {
  uint16_t h;
  std::memcpy(&h, group + rows16_block_offset(WeightFormat::BF16, pair) +
                      rows16_value_offset(WeightFormat::BF16, r, half), 2);
  return bf16_to_f32(h);
}

// Shared shape of the q8/q4 tiles; `dot_block` adds the block's integer products into isum.
template <int kOffset, WeightFormat kFormat, class DotBlock>
void q_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups, int ng,
            float* out, int64_t ld, DotBlock dot_block) {
  constexpr int64_t kBlockBytes = rows16_block_bytes(kFormat);
  const int64_t blocks = a.blocks;
  for (int m = 0; m < mr; ++m) {
    const int8_t* xq = a.q + (m0 + m) * blocks * kQBlock;
    const float* xd = a.d + (m0 + m) * blocks;
    const int32_t* xs = a.sum + (m0 + m) * blocks;
    for (int g = 0; g < ng; ++g) {
      float acc[kGroupRows] = {};
      const uint8_t* blk = groups[g];
      for (int64_t b = 0; b < blocks; ++b, blk += kBlockBytes) {
        int32_t isum[kGroupRows];
        // The weights are stored with +kOffset (unsigned), so subtract kOffset * sum(x).
        std::fill(isum, isum + kGroupRows, -kOffset * xs[b]);
        dot_block(xq + b * kQBlock, blk, isum);
        for (int r = 0; r < kGroupRows; ++r) {
          acc[r] = std::fma(float(isum[r]), scale_at(blk, r) * xd[b], acc[r]);
        }
      }
      std::copy(acc, acc + kGroupRows, out + m * ld + g * kGroupRows);
    }
  }
}

}  // namespace

// Every scalar tile computes one activation row against one group of 16 weight rows at a time.
constexpr TileShape q8_gemv_tile{1, kGroupRows}, q8_gemm_tile{1, kGroupRows};
constexpr TileShape q4_gemv_tile{1, kGroupRows}, q4_gemm_tile{1, kGroupRows};
constexpr TileShape f32_gemv_tile{1, kGroupRows}, f32_gemm_tile{1, kGroupRows};
constexpr TileShape bf16_gemv_tile{1, kGroupRows}, bf16_gemm_tile{1, kGroupRows};

void q8_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<128, WeightFormat::Q8_0>(
      a, m0, mr, groups, ng, out, ld, [](const int8_t* x, const uint8_t* blk, int32_t* isum) {
        for (int j = 0; j < 8; ++j) {
          for (int r = 0; r < kGroupRows; ++r) {
            for (int i = 0; i < 4; ++i) isum[r] += int32_t(x[4 * j + i]) * blk[rows16_quant_offset(r, 4 * j + i)];
          }
        }
      });
}

void q4_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
             int ng, float* out, int64_t ld) {
  q_tile<8, WeightFormat::Q4_0>(
      a, m0, mr, groups, ng, out, ld, [](const int8_t* x, const uint8_t* blk, int32_t* isum) {
        for (int j = 0; j < 4; ++j) {
          for (int r = 0; r < kGroupRows; ++r) {
            for (int i = 0; i < 4; ++i) {
              const uint8_t byte = blk[rows16_quant_offset(r, 4 * j + i)];
              isum[r] += int32_t(x[4 * j + i]) * (byte & 0xF) +
                         int32_t(x[16 + 4 * j + i]) * (byte >> 4);
            }
          }
        }
      });
}

void f32_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
              int ng, float* out, int64_t ld) {
  const int64_t K = a.K;
  for (int m = 0; m < mr; ++m) {
    const float* x = a.x + (m0 + m) * K;
    for (int g = 0; g < ng; ++g) {
      const float* w = reinterpret_cast<const float*>(groups[g]);
      float acc[kGroupRows] = {};
      for (int64_t k = 0; k < K; ++k) {
        for (int r = 0; r < kGroupRows; ++r) acc[r] += x[k] * w[k * kGroupRows + r];
      }
      std::copy(acc, acc + kGroupRows, out + m * ld + g * kGroupRows);
    }
  }
}

void bf16_tile(const PreparedActivations& a, int64_t m0, int mr, const uint8_t* const* groups,
               int ng, float* out, int64_t ld) {
  const int64_t K = a.K, pairs = (K + 1) / 2;
  for (int m = 0; m < mr; ++m) {
    const float* x = a.x + (m0 + m) * K;
    for (int g = 0; g < ng; ++g) {
      float acc[kGroupRows] = {};
      for (int64_t p = 0; p < pairs; ++p) {
        const float x0 = x[2 * p], x1 = 2 * p + 1 < K ? x[2 * p + 1] : 0.0f;
        for (int r = 0; r < kGroupRows; ++r) {
          acc[r] += x0 * bf16_at(groups[g], p, r, 0);
          acc[r] += x1 * bf16_at(groups[g], p, r, 1);
        }
      }
      std::copy(acc, acc + kGroupRows, out + m * ld + g * kGroupRows);
    }
  }
}

void quantize_rows(const float* x, int64_t rows, int64_t K, int8_t* q, float* d, int32_t* sum) {
  const int64_t blocks = q_blocks(K);
  for (int64_t m = 0; m < rows; ++m) {
    for (int64_t b = 0; b < blocks; ++b) {
      const float* xb = x + m * K + b * kQBlock;
      const int64_t n = std::min(kQBlock, K - b * kQBlock);
      float amax = 0.0f;
      for (int64_t i = 0; i < n; ++i) amax = std::max(amax, std::fabs(xb[i]));
      const float scale = amax / 127.0f;
      const float inv = scale != 0.0f ? 1.0f / scale : 0.0f;
      int32_t s = 0;
      int8_t* qb = q + (m * blocks + b) * kQBlock;
      for (int64_t i = 0; i < kQBlock; ++i) {
        const int v = i < n ? int(std::nearbyint(xb[i] * inv)) : 0;
        qb[i] = int8_t(v);
        s += v;
      }
      d[m * blocks + b] = scale;
      sum[m * blocks + b] = s;
    }
  }
}

}  // namespace taihri::kernels::generic
