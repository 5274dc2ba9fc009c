// Reading .taihri model files: a fixed header, the config section, the tokenizer section, the
// tensor data (64-byte aligned) and the tensor index. The file is mapped, never copied; every
// offset and size is checked before use. Layout: docs/model-format.md.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "runtime/model/model_config.h"

namespace taihri {

inline constexpr char kModelMagic[8] = {'T', 'A', 'I', 'H', 'R', 'I', 'M', 'F'};
inline constexpr uint32_t kModelFormatVersion = 1;
inline constexpr uint64_t kModelHeaderSize = 128;
inline constexpr uint64_t kTensorAlignment = 64;

// Element types of stored tensors. Quantized formats store blocks; their byte size comes from
// the format (kernels/formats.h), not from an element size.
enum class DType : uint32_t {
  F32 = 0,
  F16 = 1,
  BF16 = 2,
  I8 = 3,
  I32 = 4,
  I64 = 5,
  Q8_0 = 16,  // int8, one scale per block of 32 along the row
  Q4_0 = 17,  // int4 symmetric, one scale per block of 32
};

const char* dtype_name(DType dtype);
bool dtype_from_name(std::string_view name, DType* out);
// Bytes per element of a plain dtype; 0 for block formats.
size_t dtype_element_size(DType dtype);

struct TensorInfo {
  std::string name;
  DType dtype = DType::F32;
  // A layout of kernels/formats.h: 0 plain row-major, 1 rows16 (16 output rows interleaved
  // per group, layout_param 16), the layout the matmul kernels read.
  uint32_t layout = 0;
  uint32_t layout_param = 0;
  std::vector<int64_t> shape;  // PyTorch order: [out, in] for matrices
  uint64_t offset = 0;         // absolute, within the file
  uint64_t size = 0;           // bytes

  int64_t numel() const;
};

// Expected byte size of a tensor; throws taihri::Error for an impossible combination.
uint64_t tensor_expected_bytes(DType dtype, uint32_t layout, uint32_t layout_param,
                               std::span<const int64_t> shape);

class ModelFile {
 public:
  // Maps `path` read-only. Throws taihri::Error naming the problem (missing, truncated, wrong
  // kind, wrong version, corrupt index, ...).
  static ModelFile open(const std::string& path);
  // The same checks over bytes already in memory (in-memory conversion, tests).
  static ModelFile from_bytes(std::shared_ptr<const std::vector<uint8_t>> bytes,
                              const std::string& label = "<memory>");

  const ModelConfig& config() const { return config_; }
  std::span<const uint8_t> tokenizer_section() const { return tokenizer_; }
  const std::vector<TensorInfo>& tensors() const { return tensors_; }
  const TensorInfo* find(std::string_view name) const;
  // Throws taihri::Error when absent.
  const TensorInfo& tensor(std::string_view name) const;
  const uint8_t* data(const TensorInfo& info) const { return base_ + info.offset; }
  uint64_t file_size() const { return size_; }
  std::span<const uint8_t> bytes() const { return {base_, size_t(size_)}; }
  const std::string& path() const { return label_; }
  uint32_t version() const { return version_; }

  ModelFile(ModelFile&&) noexcept = default;
  ModelFile& operator=(ModelFile&&) noexcept = default;
  ~ModelFile();

 private:
  ModelFile() = default;
  void parse();

  std::string label_;
  std::shared_ptr<const void> storage_;  // keeps the mapping or the buffer alive
  const uint8_t* base_ = nullptr;
  uint64_t size_ = 0;
  uint32_t version_ = 0;
  ModelConfig config_;
  std::span<const uint8_t> tokenizer_;
  std::vector<TensorInfo> tensors_;
  std::unordered_map<std::string, size_t> by_name_;
};

uint32_t crc32(std::span<const uint8_t> bytes, uint32_t seed = 0);

// A 64-bit hash of a whole model file, fast enough for gigabytes at load (four independent
// multiply-rotate lanes, then a final mix): it tells files apart, it does not detect tampering.
uint64_t content_hash64(std::span<const uint8_t> bytes);

// Little-endian helpers shared by the reader and the writer.
namespace le {
inline void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}
inline void put_u64(uint8_t* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = uint8_t(v >> (8 * i));
}
inline uint32_t get_u32(const uint8_t* p) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= uint32_t(p[i]) << (8 * i);
  return v;
}
inline uint64_t get_u64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= uint64_t(p[i]) << (8 * i);
  return v;
}
}  // namespace le

// Header field offsets (docs/model-format.md).
namespace header {
inline constexpr size_t kMagic = 0;
inline constexpr size_t kVersion = 8;
inline constexpr size_t kHeaderSize = 12;
inline constexpr size_t kFileSize = 16;
inline constexpr size_t kConfigOffset = 24;
inline constexpr size_t kConfigSize = 32;
inline constexpr size_t kTokenizerOffset = 40;
inline constexpr size_t kTokenizerSize = 48;
inline constexpr size_t kIndexOffset = 56;
inline constexpr size_t kIndexSize = 64;
inline constexpr size_t kTensorCount = 72;
inline constexpr size_t kConfigCrc = 80;
inline constexpr size_t kIndexCrc = 84;
inline constexpr size_t kHeaderCrc = 124;  // crc32 of bytes [0, 124)
}  // namespace header

}  // namespace taihri
