#include "weights_tools/model_writer.h"

#include <cerrno>
#include <cstring>
#include <set>

#include "taihri/error.h"

namespace taihri {

ModelWriter ModelWriter::to_file(const std::string& path) {
  ModelWriter w;
  w.path_ = path;
  w.tmp_path_ = path + ".tmp";
  w.file_ = std::fopen(w.tmp_path_.c_str(), "wb");
  if (!w.file_) throw Error("cannot create '" + w.tmp_path_ + "': " + std::strerror(errno));
  return w;
}

ModelWriter ModelWriter::to_memory() {
  ModelWriter w;
  w.memory_ = std::make_shared<std::vector<uint8_t>>();
  return w;
}

ModelWriter::ModelWriter(ModelWriter&& o) noexcept { *this = std::move(o); }

ModelWriter& ModelWriter::operator=(ModelWriter&& o) noexcept {
  std::swap(path_, o.path_);
  std::swap(tmp_path_, o.tmp_path_);
  std::swap(file_, o.file_);
  std::swap(memory_, o.memory_);
  std::swap(pos_, o.pos_);
  std::swap(config_offset_, o.config_offset_);
  std::swap(config_size_, o.config_size_);
  std::swap(tokenizer_offset_, o.tokenizer_offset_);
  std::swap(tokenizer_size_, o.tokenizer_size_);
  std::swap(config_crc_, o.config_crc_);
  std::swap(index_, o.index_);
  std::swap(begun_, o.begun_);
  std::swap(finished_, o.finished_);
  std::swap(open_tensor_remaining_, o.open_tensor_remaining_);
  std::swap(tensor_open_, o.tensor_open_);
  return *this;
}

ModelWriter::~ModelWriter() {
  if (file_) {
    std::fclose(file_);
    if (!finished_) std::remove(tmp_path_.c_str());
  }
}

void ModelWriter::write(const void* data, uint64_t n) {
  if (n == 0) return;
  if (memory_) {
    const uint8_t* p = static_cast<const uint8_t*>(data);
    memory_->insert(memory_->end(), p, p + n);
  } else if (std::fwrite(data, 1, n, file_) != n) {
    throw Error("writing '" + tmp_path_ + "' failed: " + std::strerror(errno));
  }
  pos_ += n;
}

void ModelWriter::pad_to(uint64_t alignment) {
  static const uint8_t zeros[kTensorAlignment] = {};
  uint64_t rem = pos_ % alignment;
  if (rem) write(zeros, alignment - rem);
}

void ModelWriter::patch(uint64_t offset, const void* data, uint64_t n) {
  if (memory_) {
    std::memcpy(memory_->data() + offset, data, n);
    return;
  }
  if (std::fseek(file_, long(offset), SEEK_SET) != 0 || std::fwrite(data, 1, n, file_) != n) {
    throw Error("writing '" + tmp_path_ + "' failed: " + std::strerror(errno));
  }
}

void ModelWriter::begin(const ModelConfig& config, std::span<const uint8_t> tokenizer_blob) {
  if (begun_) throw Error("ModelWriter::begin called twice");
  validate_config(config);
  begun_ = true;
  uint8_t header_placeholder[kModelHeaderSize] = {};
  write(header_placeholder, kModelHeaderSize);
  std::vector<uint8_t> cfg = serialize_config(config);
  config_offset_ = pos_;
  config_size_ = cfg.size();
  config_crc_ = crc32(cfg);
  write(cfg.data(), cfg.size());
  pad_to(8);
  tokenizer_offset_ = pos_;
  tokenizer_size_ = tokenizer_blob.size();
  write(tokenizer_blob.data(), tokenizer_blob.size());
}

void ModelWriter::add_tensor(const std::string& name, DType dtype, std::span<const int64_t> shape,
                             std::span<const uint8_t> bytes, uint32_t layout, uint32_t layout_param) {
  if (!begun_ || finished_ || tensor_open_) throw Error("ModelWriter::add_tensor out of order");
  uint64_t expected = tensor_expected_bytes(dtype, layout, layout_param, shape);
  if (expected != bytes.size()) {
    throw Error("tensor '" + name + "': " + std::to_string(bytes.size()) + " bytes given, " +
                std::to_string(expected) + " expected");
  }
  pad_to(kTensorAlignment);
  record(name, dtype, shape, bytes.size(), layout, layout_param);
  write(bytes.data(), bytes.size());
}

void ModelWriter::begin_tensor(const std::string& name, DType dtype, std::span<const int64_t> shape,
                               uint32_t layout, uint32_t layout_param) {
  if (!begun_ || finished_ || tensor_open_) throw Error("ModelWriter::begin_tensor out of order");
  uint64_t size = tensor_expected_bytes(dtype, layout, layout_param, shape);
  pad_to(kTensorAlignment);
  record(name, dtype, shape, size, layout, layout_param);
  tensor_open_ = true;
  open_tensor_remaining_ = size;
}

void ModelWriter::write_tensor_bytes(std::span<const uint8_t> bytes) {
  if (!tensor_open_) throw Error("ModelWriter::write_tensor_bytes without begin_tensor");
  if (bytes.size() > open_tensor_remaining_) {
    throw Error("tensor '" + index_.back().name + "': more bytes written than its shape holds");
  }
  write(bytes.data(), bytes.size());
  open_tensor_remaining_ -= bytes.size();
}

void ModelWriter::end_tensor() {
  if (!tensor_open_) throw Error("ModelWriter::end_tensor without begin_tensor");
  if (open_tensor_remaining_) {
    throw Error("tensor '" + index_.back().name + "': " + std::to_string(open_tensor_remaining_) + " bytes missing");
  }
  tensor_open_ = false;
}

void ModelWriter::add_zero_tensor(const std::string& name, DType dtype, std::span<const int64_t> shape,
                                  uint32_t layout, uint32_t layout_param) {
  if (!begun_ || finished_ || tensor_open_) throw Error("ModelWriter::add_zero_tensor out of order");
  uint64_t size = tensor_expected_bytes(dtype, layout, layout_param, shape);
  pad_to(kTensorAlignment);
  record(name, dtype, shape, size, layout, layout_param);
  skip_zeros(size);
}

void ModelWriter::record(const std::string& name, DType dtype, std::span<const int64_t> shape, uint64_t size,
                         uint32_t layout, uint32_t layout_param) {
  TensorInfo t;
  t.name = name;
  t.dtype = dtype;
  t.layout = layout;
  t.layout_param = layout_param;
  t.shape.assign(shape.begin(), shape.end());
  t.offset = pos_;
  t.size = size;
  index_.push_back(std::move(t));
}

void ModelWriter::skip_zeros(uint64_t n) {
  if (memory_) {
    memory_->resize(memory_->size() + n);
  } else if (std::fseek(file_, long(n), SEEK_CUR) != 0) {
    throw Error("writing '" + tmp_path_ + "' failed: " + std::strerror(errno));
  }
  pos_ += n;
}

std::shared_ptr<const std::vector<uint8_t>> ModelWriter::finish() {
  if (!begun_ || finished_ || tensor_open_) throw Error("ModelWriter::finish out of order");
  std::set<std::string> names;
  std::vector<uint8_t> idx;
  auto u32 = [&](uint32_t v) {
    uint8_t b[4];
    le::put_u32(b, v);
    idx.insert(idx.end(), b, b + 4);
  };
  auto u64 = [&](uint64_t v) {
    uint8_t b[8];
    le::put_u64(b, v);
    idx.insert(idx.end(), b, b + 8);
  };
  for (const auto& t : index_) {
    if (!names.insert(t.name).second) throw Error("tensor '" + t.name + "' written twice");
    u32(uint32_t(t.name.size()));
    idx.insert(idx.end(), t.name.begin(), t.name.end());
    u32(uint32_t(t.dtype));
    u32(t.layout);
    u32(t.layout_param);
    u32(uint32_t(t.shape.size()));
    for (int64_t d : t.shape) u64(uint64_t(d));
    u64(t.offset);
    u64(t.size);
  }
  pad_to(8);
  uint64_t index_offset = pos_;
  write(idx.data(), idx.size());

  uint8_t h[kModelHeaderSize] = {};
  std::memcpy(h + header::kMagic, kModelMagic, 8);
  le::put_u32(h + header::kVersion, kModelFormatVersion);
  le::put_u32(h + header::kHeaderSize, uint32_t(kModelHeaderSize));
  le::put_u64(h + header::kFileSize, pos_);
  le::put_u64(h + header::kConfigOffset, config_offset_);
  le::put_u64(h + header::kConfigSize, config_size_);
  le::put_u64(h + header::kTokenizerOffset, tokenizer_offset_);
  le::put_u64(h + header::kTokenizerSize, tokenizer_size_);
  le::put_u64(h + header::kIndexOffset, index_offset);
  le::put_u64(h + header::kIndexSize, idx.size());
  le::put_u64(h + header::kTensorCount, index_.size());
  le::put_u32(h + header::kConfigCrc, config_crc_);
  le::put_u32(h + header::kIndexCrc, crc32(idx));
  le::put_u32(h + header::kHeaderCrc, crc32({h, header::kHeaderCrc}));
  patch(0, h, kModelHeaderSize);
  finished_ = true;
  if (memory_) return std::move(memory_);
  if (std::fclose(file_) != 0) {
    file_ = nullptr;
    throw Error("closing '" + tmp_path_ + "' failed: " + std::strerror(errno));
  }
  file_ = nullptr;
  if (std::rename(tmp_path_.c_str(), path_.c_str()) != 0) {
    throw Error("cannot rename '" + tmp_path_ + "' to '" + path_ + "': " + std::strerror(errno));
  }
  return nullptr;
}

}  // namespace taihri
