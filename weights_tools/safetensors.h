// Read-only access to a Hugging Face checkpoint's tensors: one model.safetensors or shards listed
// by model.safetensors.index.json. Files are mapped; every header offset is checked.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace taihri {

enum class StDType { F32, F16, BF16 };

struct StTensor {
  std::string name;
  StDType dtype;
  std::vector<int64_t> shape;
  std::span<const uint8_t> bytes;
  std::string file;  // the shard it lives in, for messages
};

class SafetensorsFile;

class Checkpoint {
 public:
  // Opens the safetensors of a model folder (single file or sharded with an index).
  static Checkpoint open_dir(const std::string& dir);

  const std::map<std::string, StTensor>& tensors() const { return tensors_; }

 private:
  void add_file(const std::string& path);
  std::vector<std::shared_ptr<const void>> mappings_;
  std::map<std::string, StTensor> tensors_;
};

const char* st_dtype_name(StDType d);
size_t st_dtype_size(StDType d);

}  // namespace taihri
