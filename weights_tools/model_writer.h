// Writes .taihri files in one pass: header placeholder, config, tokenizer, tensors as they come
// (each 64-byte aligned), then the index, then the final header. Memory stays bounded by one
// tensor, so a 4B checkpoint converts without holding it.
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "runtime/model/model_file.h"

namespace taihri {

class ModelWriter {
 public:
  // Writes to `path` (through `path.tmp`, renamed on finish so a failed conversion leaves no
  // half-written model behind).
  static ModelWriter to_file(const std::string& path);
  // Writes into memory; finish() then returns the bytes.
  static ModelWriter to_memory();

  ModelWriter(ModelWriter&&) noexcept;
  ModelWriter& operator=(ModelWriter&&) noexcept;
  ~ModelWriter();

  // Must be called once, before the first tensor.
  void begin(const ModelConfig& config, std::span<const uint8_t> tokenizer_blob);
  // Appends one tensor; `bytes` must have exactly tensor_expected_bytes(...) bytes.
  void add_tensor(const std::string& name, DType dtype, std::span<const int64_t> shape,
                  std::span<const uint8_t> bytes, uint32_t layout = 0, uint32_t layout_param = 0);
  // Streams one tensor in pieces: begin_tensor, any number of write_tensor_bytes adding up to
  // the tensor's size, end_tensor. Keeps memory at one piece for tensors of gigabytes.
  void begin_tensor(const std::string& name, DType dtype, std::span<const int64_t> shape,
                    uint32_t layout = 0, uint32_t layout_param = 0);
  void write_tensor_bytes(std::span<const uint8_t> bytes);
  void end_tensor();
  // Appends an all-zero tensor without materialising it; file writers leave a hole (a sparse
  // file), so full-size layouts can be written in no time for load benchmarks and tests.
  void add_zero_tensor(const std::string& name, DType dtype, std::span<const int64_t> shape,
                       uint32_t layout = 0, uint32_t layout_param = 0);
  // Writes index and header. For memory writers returns the file bytes, else an empty pointer.
  std::shared_ptr<const std::vector<uint8_t>> finish();

  uint64_t bytes_written() const { return pos_; }
  size_t tensor_count() const { return index_.size(); }

 private:
  ModelWriter() = default;
  void write(const void* data, uint64_t n);
  void skip_zeros(uint64_t n);
  void record(const std::string& name, DType dtype, std::span<const int64_t> shape, uint64_t size,
              uint32_t layout, uint32_t layout_param);
  void pad_to(uint64_t alignment);
  void patch(uint64_t offset, const void* data, uint64_t n);

  std::string path_, tmp_path_;
  std::FILE* file_ = nullptr;
  std::shared_ptr<std::vector<uint8_t>> memory_;
  uint64_t pos_ = 0;
  uint64_t config_offset_ = 0, config_size_ = 0, tokenizer_offset_ = 0, tokenizer_size_ = 0;
  uint32_t config_crc_ = 0;
  std::vector<TensorInfo> index_;
  bool begun_ = false, finished_ = false;
  uint64_t open_tensor_remaining_ = 0;
  bool tensor_open_ = false;
};

}  // namespace taihri
