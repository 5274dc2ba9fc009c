// ISA-independent matrix products y[M, N] = x[M, K] · W[N, K]^T with a fused epilogue, for
// packed f32, bf16, q8_0 and q4_0 weights (kernels/formats.h, layout rows16). The kernel behind
// each call is the active one of kernels/dispatch.h; work is split into output tiles over the
// given thread pool (none: the calling thread only).
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "kernels/formats.h"

namespace taihri::kernels {

class ThreadPool;

// A [N, K] weight in the rows16 layout, either owned or a view of bytes owned elsewhere (a
// mapped model file). Copies share the owned bytes.
class PackedWeight {
 public:
  PackedWeight() = default;
  // Checks that `bytes` is exactly packed_bytes(format, rows16, N, K); throws taihri::Error.
  static PackedWeight view(WeightFormat format, int64_t N, int64_t K, const void* data,
                           uint64_t bytes);
  // Plain row-major data of the format (f32 values, bf16 bits, or plain q blocks).
  static PackedWeight pack(WeightFormat format, const void* plain, int64_t N, int64_t K);
  // Converts f32 weights to the format (reference quantizers of formats.h), then packs.
  static PackedWeight quantize(WeightFormat format, const float* w, int64_t N, int64_t K);

  WeightFormat format() const { return format_; }
  int64_t rows() const { return N_; }
  int64_t cols() const { return K_; }
  int64_t groups() const { return row_groups(N_); }
  const uint8_t* data() const { return data_; }
  uint64_t bytes() const { return bytes_; }
  const uint8_t* group(int64_t g) const { return data_ + uint64_t(g) * group_bytes_; }
  // Row `row` in f32 (dequantize_rows16_row; the token embedding gathers rows with it); throws
  // taihri::Error for a row out of range.
  void dequantize_row(int64_t row, float* out) const;

 private:
  WeightFormat format_ = WeightFormat::F32;
  int64_t N_ = 0, K_ = 0;
  const uint8_t* data_ = nullptr;
  uint64_t bytes_ = 0, group_bytes_ = 0;
  std::shared_ptr<std::vector<uint8_t>> owned_;
};

// x [M, K] quantized to int8 per row and block of 32 (scale = max|x| / 127, round to nearest
// even), with each block's sum. Quantize once and reuse it for every weight reading the same
// input (q, k and v; gate and up). Storage only grows, so a reused object stops allocating.
// With a pool, many rows are split over its threads (rows are independent: the same bytes).
class QuantizedActivations {
 public:
  void quantize(const float* x, int64_t M, int64_t K, ThreadPool* pool = nullptr);
  int64_t rows() const { return M_; }
  int64_t cols() const { return K_; }
  int64_t blocks() const { return q_blocks(K_); }
  const int8_t* q() const { return q_.data(); }
  const float* scales() const { return d_.data(); }
  const int32_t* sums() const { return sum_.data(); }
  // Multiplies row m's block scales by factor > 0 (its int8 values and sums stay as they are).
  void scale_row(int64_t m, float factor);

 private:
  int64_t M_ = 0, K_ = 0;
  std::vector<int8_t> q_;
  std::vector<float> d_;
  std::vector<int32_t> sum_;
};

enum class Activation {
  None,
  GeluTanh,
  GeluErf,
  Silu,
  // The weight holds [gate; up] (N = 2H rows, H a multiple of 16) and y [M, H] gets
  // silu(gate + bias[:H]) * (up + bias[H:]).
  SiluMul,
};

// y = act(x·W^T + bias) + residual. bias has N values; residual is [M, cols of y] and may be y
// itself (in-place residual add).
struct Epilogue {
  const float* bias = nullptr;
  Activation act = Activation::None;
  const float* residual = nullptr;
};

// f32 activations; q8_0/q4_0 weights quantize x on the fly (into a per-thread buffer).
void matmul(const float* x, int64_t M, int64_t K, const PackedWeight& w, float* y,
            const Epilogue& epilogue = {}, ThreadPool* pool = nullptr);
// Only some groups of 16 weight rows (a sparse lm_head): y [M, 16 * groups.size()] gets, at
// column 16 i + r, output row 16 groups[i] + r of x·W^T (rows past N are 0), bit for bit what
// matmul() computes for that row. groups may come in any order; each must be < ceil(N / 16).
void matmul_row_groups(const float* x, int64_t M, int64_t K, const PackedWeight& w,
                       std::span<const int64_t> groups, float* y, ThreadPool* pool = nullptr);
void matmul_row_groups(const QuantizedActivations& x, const PackedWeight& w,
                       std::span<const int64_t> groups, float* y, ThreadPool* pool = nullptr);

// Pre-quantized activations, for q8_0/q4_0 weights.
void matmul(const QuantizedActivations& x, const PackedWeight& w, float* y,
            const Epilogue& epilogue = {}, ThreadPool* pool = nullptr);

// Up to four products of one input in one dispatch (q, k and v): each y exactly as its own
// matmul() call gives it, but the pool wakes once and small products fill the threads' gaps.
struct MatmulOutput {
  const PackedWeight* w = nullptr;  // q8_0 or q4_0
  float* y = nullptr;
  Epilogue epilogue;
};
void matmul_many(const QuantizedActivations& x, std::span<const MatmulOutput> outputs,
                 ThreadPool* pool = nullptr);

// y [M, N] = silu(x · Gateᵀ + gate_bias) · (x · Upᵀ + up_bias) from two [N, K] q8_0/q4_0 weights
// (biases may be null), the two products read side by side and never stored.
void matmul_silu_mul(const QuantizedActivations& x, const PackedWeight& gate, const PackedWeight& up,
                     const float* gate_bias, const float* up_bias, float* y, ThreadPool* pool = nullptr);

}  // namespace taihri::kernels
