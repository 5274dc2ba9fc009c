// Reader for NumPy .npy files (format versions 1-3), as the golden fixtures are stored: float32,
// int64 or int32, little-endian, C order. Anything else, and any truncated or inconsistent file,
// is refused with a taihri::Error naming the file and the problem.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace taihri {

enum class NpyDtype { Float32, Int64, Int32 };

struct NpyArray {
  NpyDtype dtype = NpyDtype::Float32;
  std::vector<int64_t> shape;  // empty for a 0-d array (one element)
  std::vector<uint8_t> data;   // the raw little-endian elements, C order

  int64_t num_elements() const;
  // Throws taihri::Error unless the dtype is float32.
  std::vector<float> to_float32() const;
  // int64, or int32 widened; throws taihri::Error for float32.
  std::vector<int64_t> to_int64() const;
};

std::string_view npy_dtype_name(NpyDtype dtype);

// `source` names the bytes in error messages (usually the path).
NpyArray parse_npy(std::span<const uint8_t> bytes, const std::string& source);
NpyArray read_npy(const std::string& path);

}  // namespace taihri
