#include "runtime/model/weights.h"

#include <cstring>

#include "kernels/ops.h"
#include "taihri/error.h"

namespace taihri {

int64_t F32Tensor::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::string shape_string(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ", ";
    s += std::to_string(shape[i]);
  }
  return s + "]";
}

namespace {

kernels::PackedWeight packed_view(const ModelFile& file, const TensorInfo& info) {
  kernels::WeightFormat format;
  switch (info.dtype) {
    case DType::F32: format = kernels::WeightFormat::F32; break;
    case DType::BF16: format = kernels::WeightFormat::BF16; break;
    case DType::Q8_0: format = kernels::WeightFormat::Q8_0; break;
    case DType::Q4_0: format = kernels::WeightFormat::Q4_0; break;
    default:
      throw Error("tensor " + info.name + " is packed as " + dtype_name(info.dtype) +
                  ", which no matmul kernel reads");
  }
  if (info.shape.empty()) throw Error("packed tensor " + info.name + " has no shape");
  const int64_t rows = info.shape[0];
  return kernels::PackedWeight::view(format, rows, rows ? info.numel() / rows : 0,
                                     file.data(info), info.size);
}

}  // namespace

Weights::Weights(const ModelFile& file) : config_(file.config()) {
  for (const TensorInfo& info : file.tensors()) {
    if (info.layout == kernels::kLayoutRows16) {
      packed_.emplace(info.name, packed_view(file, info));
      continue;
    }
    if (info.layout != kernels::kLayoutRowMajor) {
      throw Error("tensor " + info.name + " uses unknown layout " + std::to_string(info.layout));
    }
    F32Tensor tensor;
    tensor.shape = info.shape;
    const int64_t n = info.numel();
    const uint8_t* bytes = file.data(info);
    switch (info.dtype) {
      case DType::F32:
        tensor.data = reinterpret_cast<const float*>(bytes);
        break;
      case DType::BF16:
      case DType::F16: {
        auto values = std::make_unique<float[]>(size_t(n));
        const bool is_bf16 = info.dtype == DType::BF16;
        for (int64_t i = 0; i < n; ++i) {
          uint16_t raw;
          std::memcpy(&raw, bytes + 2 * i, sizeof(raw));
          values[size_t(i)] = is_bf16 ? kernels::bf16_to_f32(raw) : kernels::f16_to_f32(raw);
        }
        tensor.data = values.get();
        upcast_.push_back(std::move(values));
        break;
      }
      default:
        throw Error("tensor " + info.name + " is stored as " + dtype_name(info.dtype) +
                    "; the f32 reference path reads only f32, bf16 and f16 tensors");
    }
    tensors_.emplace(info.name, std::move(tensor));
  }
}

const F32Tensor* Weights::find(std::string_view name) const {
  auto it = tensors_.find(std::string(name));
  return it == tensors_.end() ? nullptr : &it->second;
}

const kernels::PackedWeight* Weights::find_packed(std::string_view name) const {
  auto it = packed_.find(std::string(name));
  return it == packed_.end() ? nullptr : &it->second;
}

const F32Tensor& Weights::get(std::string_view name) const {
  const F32Tensor* t = find(name);
  if (!t && find_packed(name)) {
    throw Error("model tensor " + std::string(name) +
                " is a packed matrix where the runtime needs plain values");
  }
  if (!t) throw Error("model tensor " + std::string(name) + " is missing");
  return *t;
}

const F32Tensor& Weights::get(const TensorSpec& spec) const {
  const F32Tensor& t = get(spec.name);
  if (t.shape != spec.shape) {
    throw Error("model tensor " + spec.name + " has shape " + shape_string(t.shape) + ", expected " +
                shape_string(spec.shape));
  }
  return t;
}

}  // namespace taihri
