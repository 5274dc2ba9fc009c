#include "kernels/formats.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "kernels/ops.h"
#include "taihri/error.h"

namespace taihri::kernels {

const char* format_name(WeightFormat format) {
  switch (format) {
    case WeightFormat::F32: return "f32";
    case WeightFormat::BF16: return "bf16";
    case WeightFormat::Q8_0: return "q8_0";
    case WeightFormat::Q4_0: return "q4_0";
  }
  return "?";
}

uint64_t rows16_group_bytes(WeightFormat format, int64_t K) {
  const int64_t block_k = rows16_block_k(format);
  return uint64_t((K + block_k - 1) / block_k) * uint64_t(rows16_block_bytes(format));
}

uint64_t packed_bytes(WeightFormat format, uint32_t layout, uint32_t layout_param, int64_t N,
                      int64_t K) {
  if (N < 0 || K < 0) throw Error("packed_bytes: negative shape");
  if (layout == kLayoutRowMajor) {
    if (layout_param != 0) throw Error("row-major layout takes no layout_param");
    const uint64_t n = uint64_t(N);
    switch (format) {
      case WeightFormat::F32: return n * uint64_t(K) * 4;
      case WeightFormat::BF16: return n * uint64_t(K) * 2;
      case WeightFormat::Q8_0: return n * uint64_t(q_blocks(K)) * sizeof(BlockQ8_0);
      case WeightFormat::Q4_0: return n * uint64_t(q_blocks(K)) * sizeof(BlockQ4_0);
    }
  }
  if (layout == kLayoutRows16) {
    if (layout_param != kGroupRows) {
      throw Error("layout rows16 needs layout_param 16, got " + std::to_string(layout_param));
    }
    return uint64_t(row_groups(N)) * rows16_group_bytes(format, K);
  }
  throw Error("unknown tensor layout " + std::to_string(layout));
}

void quantize_row_q8_0(const float* x, int64_t K, BlockQ8_0* out) {
  for (int64_t b = 0; b < q_blocks(K); ++b) {
    const int64_t k0 = b * kQBlock, n = std::min(kQBlock, K - k0);
    float amax = 0.0f;
    for (int64_t i = 0; i < n; ++i) amax = std::max(amax, std::fabs(x[k0 + i]));
    // Quantize against the scale as stored (f16), so dequantization reproduces the rounding.
    out[b].d = f32_to_f16(amax / 127.0f);
    const float d = f16_to_f32(out[b].d);
    const float id = d != 0.0f ? 1.0f / d : 0.0f;
    for (int64_t i = 0; i < kQBlock; ++i) {
      const float v = i < n ? std::nearbyint(x[k0 + i] * id) : 0.0f;
      out[b].q[i] = int8_t(std::clamp(v, -127.0f, 127.0f));
    }
  }
}

void dequantize_row_q8_0(const BlockQ8_0* in, int64_t K, float* out) {
  for (int64_t k = 0; k < K; ++k) {
    const BlockQ8_0& blk = in[k / kQBlock];
    out[k] = float(blk.q[k % kQBlock]) * f16_to_f32(blk.d);
  }
}

void quantize_row_q4_0(const float* x, int64_t K, BlockQ4_0* out) {
  for (int64_t b = 0; b < q_blocks(K); ++b) {
    const int64_t k0 = b * kQBlock, n = std::min(kQBlock, K - k0);
    // The element of largest magnitude maps to -8 exactly, so the asymmetric int4 range
    // [-8, 7] is used in full on that side.
    float extreme = 0.0f;
    for (int64_t i = 0; i < n; ++i) {
      if (std::fabs(x[k0 + i]) > std::fabs(extreme)) extreme = x[k0 + i];
    }
    out[b].d = f32_to_f16(extreme / -8.0f);
    const float d = f16_to_f32(out[b].d);
    const float id = d != 0.0f ? 1.0f / d : 0.0f;
    uint8_t nib[kQBlock];
    for (int64_t i = 0; i < kQBlock; ++i) {
      const float v = i < n ? std::nearbyint(x[k0 + i] * id) : 0.0f;
      nib[i] = uint8_t(std::clamp(v, -8.0f, 7.0f) + 8.0f);
    }
    for (int j = 0; j < 16; ++j) out[b].q[j] = uint8_t(nib[j] | (nib[j + 16] << 4));
  }
}

void dequantize_row_q4_0(const BlockQ4_0* in, int64_t K, float* out) {
  for (int64_t k = 0; k < K; ++k) {
    const BlockQ4_0& blk = in[k / kQBlock];
    const int i = int(k % kQBlock);
    const int nib = i < 16 ? (blk.q[i] & 0xF) : (blk.q[i - 16] >> 4);
    out[k] = float(nib - 8) * f16_to_f32(blk.d);
  }
}

namespace {

constexpr uint16_t kZeroHalf = 0;

// Visits every (row, k) slot of the packed layout with its plain counterpart; `write` packs when
// true and unpacks otherwise, so both directions share one description of the layout.
void convert_rows16(WeightFormat format, uint8_t* packed, int64_t N, int64_t K, void* plain,
                    bool write) {
  const uint64_t gbytes = rows16_group_bytes(format, K);
  const int64_t blocks = q_blocks(K);
  for (int64_t g = 0; g < row_groups(N); ++g) {
    uint8_t* grp = packed + g * gbytes;
    for (int64_t r = 0; r < kGroupRows; ++r) {
      const int64_t n = g * kGroupRows + r;
      const bool real = n < N;
      switch (format) {
        case WeightFormat::F32: {
          float* row = static_cast<float*>(plain) + n * K;
          for (int64_t k = 0; k < K; ++k) {
            uint8_t* slot = grp + rows16_block_offset(format, k) + rows16_value_offset(format, r, 0);
            if (write) {
              const float v = real ? row[k] : 0.0f;
              std::memcpy(slot, &v, 4);
            } else if (real) {
              std::memcpy(&row[k], slot, 4);
            }
          }
          break;
        }
        case WeightFormat::BF16: {
          uint16_t* row = static_cast<uint16_t*>(plain) + n * K;
          for (int64_t k = 0; k < (K + 1) / 2 * 2; ++k) {
            uint8_t* slot = grp + rows16_block_offset(format, k / 2) + rows16_value_offset(format, r, k % 2);
            if (write) {
              const uint16_t v = real && k < K ? row[k] : 0;
              std::memcpy(slot, &v, 2);
            } else if (real && k < K) {
              std::memcpy(&row[k], slot, 2);
            }
          }
          break;
        }
        case WeightFormat::Q8_0: {
          BlockQ8_0* row = static_cast<BlockQ8_0*>(plain) + n * blocks;
          for (int64_t b = 0; b < blocks; ++b) {
            uint8_t* blk = grp + rows16_block_offset(format, b);
            uint8_t* scale = blk + rows16_scale_offset(r);
            if (write) std::memcpy(scale, real ? &row[b].d : &kZeroHalf, 2);
            else if (real) std::memcpy(&row[b].d, scale, 2);
            for (int i = 0; i < kQBlock; ++i) {
              uint8_t* slot = blk + rows16_quant_offset(r, i);
              if (write) *slot = uint8_t((real ? row[b].q[i] : 0) + 128);
              else if (real) row[b].q[i] = int8_t(int(*slot) - 128);
            }
          }
          break;
        }
        case WeightFormat::Q4_0: {
          BlockQ4_0* row = static_cast<BlockQ4_0*>(plain) + n * blocks;
          for (int64_t b = 0; b < blocks; ++b) {
            uint8_t* blk = grp + rows16_block_offset(format, b);
            uint8_t* scale = blk + rows16_scale_offset(r);
            if (write) std::memcpy(scale, real ? &row[b].d : &kZeroHalf, 2);
            else if (real) std::memcpy(&row[b].d, scale, 2);
            // Plain byte j holds elements j and j+16; packed chunk c (0..3), byte b4 holds
            // elements 4c+b4 and 16+4c+b4: the same pairing, only the byte order differs.
            for (int j = 0; j < 16; ++j) {
              uint8_t* slot = blk + rows16_quant_offset(r, j);
              if (write) *slot = real ? row[b].q[j] : 0x88;
              else if (real) row[b].q[j] = *slot;
            }
          }
          break;
        }
      }
    }
  }
}

}  // namespace

void dequantize_rows16_row(WeightFormat format, const uint8_t* group, int64_t K, int64_t r,
                           float* out) {
  auto scale = [&](const uint8_t* blk) {
    uint16_t h;
    std::memcpy(&h, blk + rows16_scale_offset(r), 2);
    return f16_to_f32(h);
  };
  switch (format) {
    case WeightFormat::F32:
      for (int64_t k = 0; k < K; ++k) {
        std::memcpy(out + k, group + rows16_block_offset(format, k) + rows16_value_offset(format, r, 0), 4);
      }
      break;
    case WeightFormat::BF16:
      for (int64_t k = 0; k < K; ++k) {
        uint16_t h;
        std::memcpy(&h, group + rows16_block_offset(format, k / 2) + rows16_value_offset(format, r, k % 2), 2);
        out[k] = bf16_to_f32(h);
      }
      break;
    case WeightFormat::Q8_0:
      for (int64_t b = 0; b < q_blocks(K); ++b) {
        const uint8_t* blk = group + rows16_block_offset(format, b);
        const float d = scale(blk);
        for (int64_t i = 0; i < kQBlock && b * kQBlock + i < K; ++i) {
          out[b * kQBlock + i] = float(int(blk[rows16_quant_offset(r, i)]) - 128) * d;
        }
      }
      break;
    case WeightFormat::Q4_0:
      for (int64_t b = 0; b < q_blocks(K); ++b) {
        const uint8_t* blk = group + rows16_block_offset(format, b);
        const float d = scale(blk);
        for (int64_t j = 0; j < kQBlock / 2; ++j) {
          const uint8_t byte = blk[rows16_quant_offset(r, j)];
          const int64_t k_lo = b * kQBlock + j, k_hi = k_lo + kQBlock / 2;
          if (k_lo < K) out[k_lo] = float(int(byte & 0xF) - 8) * d;
          if (k_hi < K) out[k_hi] = float(int(byte >> 4) - 8) * d;
        }
      }
      break;
  }
}

void pack_rows16(WeightFormat format, const void* plain, int64_t N, int64_t K, uint8_t* out) {
  convert_rows16(format, out, N, K, const_cast<void*>(plain), true);
}

void unpack_rows16(WeightFormat format, const uint8_t* packed, int64_t N, int64_t K, void* plain) {
  convert_rows16(format, const_cast<uint8_t*>(packed), N, K, plain, false);
}

void pack_rows16_q8_0(const int8_t* q, const float* scales, int64_t N, int64_t K, uint8_t* out) {
  const int64_t blocks = q_blocks(K);
  const uint64_t group_bytes = rows16_group_bytes(WeightFormat::Q8_0, K);
  constexpr int kChunkK = 4;  // k of one row per chunk (kRows16ChunkBytes / kGroupRows)
  for (int64_t g = 0; g < row_groups(N); ++g) {
    uint8_t* group = out + g * group_bytes;
    for (int64_t b = 0; b < blocks; ++b) {
      uint8_t* block = group + rows16_block_offset(WeightFormat::Q8_0, b);
      for (int r = 0; r < kGroupRows; ++r) {
        const int64_t n = g * kGroupRows + r;
        const uint16_t scale = n < N ? f32_to_f16(scales[n * blocks + b]) : kZeroHalf;
        std::memcpy(block + rows16_scale_offset(r), &scale, 2);
        const int8_t* quants = q + (n * blocks + b) * kQBlock;
        for (int j = 0; j < kQBlock / kChunkK; ++j) {
          // Stored offset by 128 (uint8), as pack_rows16 stores q8_0.
          uint32_t four = 0;
          if (n < N) std::memcpy(&four, quants + j * kChunkK, kChunkK);
          four ^= 0x80808080u;
          std::memcpy(block + rows16_chunk_offset(j) + kChunkK * r, &four, kChunkK);
        }
      }
    }
  }
}

}  // namespace taihri::kernels
