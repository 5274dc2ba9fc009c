#include "weights_tools/storage_policy.h"

#include <string>

#include "kernels/formats.h"
#include "taihri/error.h"

namespace taihri {

TensorStorage storage_for(TensorRole role, DType weights) {
  if (weights != DType::F32 && weights != DType::BF16 && weights != DType::Q8_0 &&
      weights != DType::Q4_0) {
    throw Error(std::string("--weights ") + dtype_name(weights) +
                " is not supported (f32, bf16, q8, q4)");
  }
  const bool quantized = weights == DType::Q8_0 || weights == DType::Q4_0;
  switch (role) {
    case TensorRole::kEmbedding:
    case TensorRole::kLmHead:
      if (quantized) return {DType::Q8_0, kernels::kLayoutRows16, uint32_t(kernels::kGroupRows)};
      return {weights, 0, 0};
    case TensorRole::kLinear:
      if (quantized) return {weights, kernels::kLayoutRows16, uint32_t(kernels::kGroupRows)};
      return {weights, 0, 0};
    case TensorRole::kPatchEmbed:
    case TensorRole::kPosEmbed:
      return {quantized ? DType::F32 : weights, 0, 0};
    case TensorRole::kBias:
    case TensorRole::kNormWeight:
    case TensorRole::kNormBias:
      return {DType::F32, 0, 0};
  }
  return {DType::F32, 0, 0};
}

DType parse_weight_type(const std::string& name) {
  if (name == "f32") return DType::F32;
  if (name == "bf16") return DType::BF16;
  if (name == "q8" || name == "q8_0") return DType::Q8_0;
  if (name == "q4" || name == "q4_0") return DType::Q4_0;
  throw Error("--weights '" + name + "' is not a known type (f32, bf16, q8, q4)");
}

}  // namespace taihri
