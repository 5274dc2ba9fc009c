// The weight of a Linear layer as the forward pass multiplies it: either the f32 reference view
// (plain f32, or bf16 upcast once by Weights; kernels::matmul_f32, exactly the reference
// numerics) or a rows16 PackedWeight viewing the mapped model file (kernels::matmul, threaded,
// with q8_0/q4_0 activations quantized once per input).
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "kernels/matmul.h"
#include "runtime/model/weights.h"

namespace taihri {

// The activations one or more Linear layers read. Quantized to int8 at most once, on the first
// q8_0/q4_0 layer that reads them, so q, k and v (or gate and up) share one quantization. Reused
// across calls, its storage stops allocating once it has seen the largest input.
class LinearInput {
 public:
  void set(const float* x, int64_t rows, int64_t cols);
  const float* data() const { return x_; }
  int64_t rows() const { return rows_; }
  int64_t cols() const { return cols_; }
  const kernels::QuantizedActivations& quantized(kernels::ThreadPool* pool);

 private:
  const float* x_ = nullptr;
  int64_t rows_ = 0, cols_ = 0;
  bool quantized_ = false;
  kernels::QuantizedActivations q_;
};

class Linear {
 public:
  Linear() = default;
  // Resolves the weight as a [out, in] matrix (a 5-D conv kernel counts as [out, rest]) and the
  // bias when the spec has one; throws taihri::Error naming the tensor on a missing one or a
  // wrong shape.
  static Linear resolve(const Weights& weights, const LinearSpec& spec);

  // y[rows, out] = act(x · Wᵀ + bias); `act` is None, GeluTanh, GeluErf or Silu.
  void run(LinearInput& x, float* y, kernels::ThreadPool* pool,
           kernels::Activation act = kernels::Activation::None) const;

  // y[i] = output `ids[i]` of act-free x · Wᵀ + bias for a single input row, bit for bit the
  // value run() gives it; only the weight rows (groups of 16 when packed) holding those ids are
  // read, unless they are more than half of the matrix. For a sparse lm_head.
  void run_rows(LinearInput& x, std::span<const int32_t> ids, float* y,
                kernels::ThreadPool* pool) const;

  // Several layers reading one input (q, k and v): one kernel dispatch when all are packed
  // q8_0/q4_0, else one run() each; the same results either way.
  struct Output {
    const Linear* layer = nullptr;
    float* y = nullptr;
  };
  static void run_together(LinearInput& x, std::span<const Output> outputs, kernels::ThreadPool* pool);
  // y = silu(gate(x)) · up(x): one fused kernel pass when both are packed q8_0/q4_0 (the two
  // products never stored), else both runs and an elementwise product through `scratch`
  // ([rows, out], may be null when fused).
  static void run_silu_mul(LinearInput& x, const Linear& gate, const Linear& up, float* y,
                           float* scratch, kernels::ThreadPool* pool);
  static bool fuses_silu_mul(const Linear& gate, const Linear& up);

  int64_t out() const { return out_; }
  int64_t in() const { return in_; }
  bool packed() const { return packed_.data() != nullptr; }
  const kernels::PackedWeight& packed_weight() const { return packed_; }
  bool integer_packed() const {
    return packed_.format() == kernels::WeightFormat::Q8_0 || packed_.format() == kernels::WeightFormat::Q4_0;
  }
  // Bytes of the weight the product reads (the roofline of a memory-bound decode).
  uint64_t weight_bytes() const;

 private:
  const float* f32_ = nullptr;  // [out, in] row-major, reference path
  kernels::PackedWeight packed_;
  const float* bias_ = nullptr;
  int64_t out_ = 0, in_ = 0;
};

}  // namespace taihri
