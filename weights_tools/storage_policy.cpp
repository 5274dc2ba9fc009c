#include "weights_tools/storage_policy.h"

#include <string>

#include "kernels/formats.h"
#include "taihri/error.h"

namespace taihri {

namespace {

TensorStorage packed(DType dtype) { return {dtype, kernels::kLayoutRows16, uint32_t(kernels::kGroupRows)}; }

DType q4_linear_type(const TensorSpec& spec) {
  if (spec.tower == Tower::kVision || spec.layer == 0) return DType::Q8_0;
  return DType::Q4_0;
}

}  // namespace

bool quantized_scheme(WeightScheme scheme) {
  return scheme == WeightScheme::kQ8 || scheme == WeightScheme::kQ4 || scheme == WeightScheme::kQ4_0;
}

TensorStorage storage_for(const TensorSpec& spec, WeightScheme scheme) {
  const bool quantized = quantized_scheme(scheme);
  const DType plain = scheme == WeightScheme::kBF16 ? DType::BF16 : DType::F32;
  switch (spec.role) {
    case TensorRole::kEmbedding:
    case TensorRole::kLmHead:
      if (quantized) return packed(DType::Q8_0);
      return {plain, 0, 0};
    case TensorRole::kLinear:
      switch (scheme) {
        case WeightScheme::kQ8: return packed(DType::Q8_0);
        case WeightScheme::kQ4: return packed(q4_linear_type(spec));
        case WeightScheme::kQ4_0: return packed(DType::Q4_0);
        case WeightScheme::kF32:
        case WeightScheme::kBF16: return {plain, 0, 0};
      }
      break;
    case TensorRole::kPatchEmbed:
    case TensorRole::kPosEmbed:
      return {quantized ? DType::F32 : plain, 0, 0};
    case TensorRole::kBias:
    case TensorRole::kNormWeight:
    case TensorRole::kNormBias:
      return {DType::F32, 0, 0};
  }
  return {DType::F32, 0, 0};
}

WeightScheme parse_weight_scheme(const std::string& name) {
  if (name == "f32") return WeightScheme::kF32;
  if (name == "bf16") return WeightScheme::kBF16;
  if (name == "q8" || name == "q8_0") return WeightScheme::kQ8;
  if (name == "q4") return WeightScheme::kQ4;
  if (name == "q4_0") return WeightScheme::kQ4_0;
  throw Error("--weights '" + name + "' is not a known type (f32, bf16, q8, q4, q4_0)");
}

const char* weight_scheme_name(WeightScheme scheme) {
  switch (scheme) {
    case WeightScheme::kF32: return "f32";
    case WeightScheme::kBF16: return "bf16";
    case WeightScheme::kQ8: return "q8";
    case WeightScheme::kQ4: return "q4";
    case WeightScheme::kQ4_0: return "q4_0";
  }
  return "?";
}

}  // namespace taihri
