// Typed views of the model tensors. Plain f32 tensors are read in place from the model file; plain
// bf16 and f16 tensors are upcast (exactly, for bf16) once, when the Weights are built, for the
// f32 reference path; matrices packed in the rows16 layout (any format, q8_0/q4_0 included) are
// kernels::PackedWeight views of the mapped file. Tensors are looked up by their Hugging Face names
// (`model.visual.*`, `model.language_model.*`, `lm_head.weight`).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "kernels/matmul.h"
#include "runtime/model/model_file.h"
#include "runtime/model/tensor_table.h"

namespace taihri {

struct F32Tensor {
  const float* data = nullptr;
  std::vector<int64_t> shape;  // PyTorch order

  int64_t numel() const;
  // Rows and columns of the tensor seen as a matrix [shape[0], product of the rest].
  int64_t rows() const { return shape.empty() ? 1 : shape[0]; }
  int64_t cols() const { return shape.empty() ? 1 : numel() / shape[0]; }
};

class Weights {
 public:
  // `file` must outlive the Weights (f32 and packed tensors point into it). Throws
  // taihri::Error for a tensor stored in a way neither path reads (plain q8_0/q4_0, integers).
  explicit Weights(const ModelFile& file);

  const F32Tensor* find(std::string_view name) const;
  // A rows16 packed matrix, or null when `name` is absent or stored plain.
  const kernels::PackedWeight* find_packed(std::string_view name) const;
  bool contains(std::string_view name) const { return find(name) || find_packed(name); }
  // Throws taihri::Error naming the tensor when it is absent.
  const F32Tensor& get(std::string_view name) const;
  // Also checks the shape; throws taihri::Error naming the tensor and both shapes otherwise.
  const F32Tensor& get(const TensorSpec& spec) const;

  const ModelConfig& config() const { return config_; }

 private:
  ModelConfig config_;
  std::unordered_map<std::string, F32Tensor> tensors_;
  std::unordered_map<std::string, kernels::PackedWeight> packed_;
  std::vector<std::unique_ptr<float[]>> upcast_;  // storage of the converted bf16 / f16 tensors
};

std::string shape_string(const std::vector<int64_t>& shape);

}  // namespace taihri
