// Weight formats of the matmul kernels: the plain (row-major) block formats the converter and the
// reference code use, and the packed layout every kernel of an architecture reads.
//
// Plain q8_0 row: ceil(K/32) blocks {f16 d; int8 q[32]}, value = q * d.
// Plain q4_0 row: ceil(K/32) blocks {f16 d; uint8 q[16]}, low nibble of byte j is element j and
// the high nibble element j+16, value = (nibble - 8) * d. The tail of the last block is zero.
//
// Packed layout kLayoutRows16 (layout_param 16) groups 16 output rows so one 64-byte vector holds
// 4 consecutive k of each of the 16 rows (lane r = row r): one broadcast of 4 activation bytes
// then feeds 16 dot products (vpdpbusd, sdot on each 16-byte quarter). Rows past N and k past K
// are zero. Per group (groups are contiguous, so a group is one sequential stream):
//   q8_0: per block of 32 k: 16 f16 scales, then 8 chunks of 64 bytes; chunk j, lane r holds
//         q[r][4j..4j+3] + 128 as uint8 (unsigned, so it can be the u8 operand of vpdpbusd).
//   q4_0: per block: 16 f16 scales, then 4 chunks of 64 bytes; chunk j, lane r, byte b holds
//         nibble(r, 4j+b) | nibble(r, 16+4j+b) << 4 (one AND and one shift give chunks j, j+4).
//   bf16: per pair of k: 16 lanes of {bf16 w[r][k], bf16 w[r][k+1]}.
//   f32:  per k: 16 floats w[r][k].
#pragma once

#include <cstdint>
#include <vector>

namespace taihri::kernels {

enum class WeightFormat : uint32_t { F32, BF16, Q8_0, Q4_0 };
const char* format_name(WeightFormat format);

inline constexpr uint32_t kLayoutRowMajor = 0;
inline constexpr uint32_t kLayoutRows16 = 1;
inline constexpr int64_t kGroupRows = 16;
inline constexpr int64_t kQBlock = 32;

struct BlockQ8_0 {
  uint16_t d;
  int8_t q[32];
};
struct BlockQ4_0 {
  uint16_t d;
  uint8_t q[16];
};
static_assert(sizeof(BlockQ8_0) == 34 && sizeof(BlockQ4_0) == 18);

inline int64_t q_blocks(int64_t K) { return (K + kQBlock - 1) / kQBlock; }
inline int64_t row_groups(int64_t N) { return (N + kGroupRows - 1) / kGroupRows; }

// The rows16 layout as arithmetic, for the packer, the kernels of every ISA and the readers of a
// packed row. A group is a run of blocks; block b starts at rows16_block_offset(format, b) and
// holds rows16_block_k(format) consecutive k of all 16 rows (f32: 1, bf16: 2, q8_0/q4_0: 32).
inline constexpr int kRows16ChunkBytes = 64;  // one 512-bit vector: 4 bytes of each row
inline constexpr int64_t kRows16ScalesBytes = kGroupRows * 2;  // a q block's 16 f16 scales
constexpr int64_t rows16_block_k(WeightFormat format) {
  return format == WeightFormat::F32 ? 1 : format == WeightFormat::BF16 ? 2 : kQBlock;
}
// f32: 16 floats; bf16: 16 pairs; q8_0: 16 f16 scales + 8 chunks (544); q4_0: scales + 4 (288).
constexpr int64_t rows16_block_bytes(WeightFormat format) {
  switch (format) {
    case WeightFormat::F32:
    case WeightFormat::BF16: return kRows16ChunkBytes;
    case WeightFormat::Q8_0: return kRows16ScalesBytes + kGroupRows * kQBlock;
    case WeightFormat::Q4_0: return kRows16ScalesBytes + kGroupRows * kQBlock / 2;
  }
  return 0;
}
constexpr int64_t rows16_block_offset(WeightFormat format, int64_t block) {
  return block * rows16_block_bytes(format);
}
// Within a q8_0/q4_0 block: row r's f16 scale, the start of quant chunk j (the 16 scales come
// first), and quant byte i of row r (q8_0: element i of 32, stored + 128; q4_0: byte i of 16,
// elements i and i + 16 in its low and high nibble).
constexpr int64_t rows16_scale_offset(int r) { return 2 * r; }
constexpr int64_t rows16_chunk_offset(int j) { return kRows16ScalesBytes + j * kRows16ChunkBytes; }
constexpr int64_t rows16_quant_offset(int r, int i) { return rows16_chunk_offset(i / 4) + 4 * r + i % 4; }
// Within an f32 or bf16 block: the bytes of w[r][k] (k < rows16_block_k).
constexpr int64_t rows16_value_offset(WeightFormat format, int r, int k) {
  return format == WeightFormat::F32 ? 4 * r : 4 * r + 2 * k;
}

// Bytes of one packed group of 16 rows (kLayoutRows16) over K.
uint64_t rows16_group_bytes(WeightFormat format, int64_t K);
// Row r (< 16) of a packed group over K, in f32 (values as the plain format dequantizes them).
void dequantize_rows16_row(WeightFormat format, const uint8_t* group, int64_t K, int64_t r,
                           float* out);
// Bytes of a [N, K] tensor in the given layout; throws taihri::Error for an unknown layout or a
// layout_param that does not belong to it. The model loader bounds-checks tensors with this.
uint64_t packed_bytes(WeightFormat format, uint32_t layout, uint32_t layout_param, int64_t N,
                      int64_t K);

// Reference quantization of one row of K values into ceil(K/32) plain blocks, and back.
void quantize_row_q8_0(const float* x, int64_t K, BlockQ8_0* out);
void dequantize_row_q8_0(const BlockQ8_0* in, int64_t K, float* out);
void quantize_row_q4_0(const float* x, int64_t K, BlockQ4_0* out);
void dequantize_row_q4_0(const BlockQ4_0* in, int64_t K, float* out);

// Packs a plain row-major [N, K] tensor (f32 values, bf16 bits, or plain q blocks) into
// kLayoutRows16; `out` holds packed_bytes(format, kLayoutRows16, 16, N, K) bytes.
void pack_rows16(WeightFormat format, const void* plain, int64_t N, int64_t K, uint8_t* out);
// Inverse of pack_rows16 (tests, tools).
void unpack_rows16(WeightFormat format, const uint8_t* packed, int64_t N, int64_t K, void* plain);
// q8_0 rows as the activation quantizer writes them (int8 quants [N, q_blocks(K) * 32], f32
// scales [N, q_blocks(K)], rounded to f16 here) into kLayoutRows16: the bytes pack_rows16 gives
// the same rows as BlockQ8_0s, written four k of a row at a time (the ViT attention packs its
// keys and values per head this way).
void pack_rows16_q8_0(const int8_t* q, const float* scales, int64_t N, int64_t K, uint8_t* out);

}  // namespace taihri::kernels
