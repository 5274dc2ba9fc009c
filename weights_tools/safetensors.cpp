#include "weights_tools/safetensors.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "taihri/error.h"

namespace taihri {

const char* st_dtype_name(StDType d) {
  switch (d) {
    case StDType::F32: return "F32";
    case StDType::F16: return "F16";
    case StDType::BF16: return "BF16";
  }
  return "?";
}

size_t st_dtype_size(StDType d) { return d == StDType::F32 ? 4 : 2; }

namespace {

struct Mapping {
  const uint8_t* data;
  uint64_t size;
  std::shared_ptr<const void> owner;
};

Mapping map_file(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error("cannot open '" + path + "': " + std::strerror(errno));
  struct stat st {};
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw Error("'" + path + "' is not a readable regular file");
  }
  uint64_t size = uint64_t(st.st_size);
  if (size < 8) {
    ::close(fd);
    throw Error("'" + path + "' is too small to be a safetensors file");
  }
  void* p = mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  int e = errno;
  ::close(fd);
  if (p == MAP_FAILED) throw Error("cannot map '" + path + "': " + std::strerror(e));
  return {static_cast<const uint8_t*>(p), size,
          std::shared_ptr<const void>(p, [size](const void* q) { munmap(const_cast<void*>(q), size); })};
}

}  // namespace

void Checkpoint::add_file(const std::string& path) {
  Mapping m = map_file(path);
  uint64_t header_len = 0;
  for (int i = 0; i < 8; ++i) header_len |= uint64_t(m.data[i]) << (8 * i);
  if (header_len > m.size - 8 || header_len > (uint64_t(100) << 20)) {
    throw Error("'" + path + "': safetensors header length " + std::to_string(header_len) +
                " exceeds the file");
  }
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(m.data + 8, m.data + 8 + header_len);
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + path + "': safetensors header is not valid JSON: " + e.what());
  }
  if (!header.is_object()) throw Error("'" + path + "': safetensors header is not an object");
  uint64_t data_start = 8 + header_len;
  uint64_t data_size = m.size - data_start;
  for (auto& item : header.items()) {
    // Named copies, not structured bindings: clang 14 (the fuzz build) cannot capture those.
    const std::string name = item.key();
    const nlohmann::json& entry = item.value();
    if (name == "__metadata__") continue;
    auto bad = [&](const std::string& why) { throw Error("'" + path + "': tensor '" + name + "' " + why); };
    if (!entry.is_object() || !entry.contains("dtype") || !entry.contains("shape") ||
        !entry.contains("data_offsets")) {
      bad("has an incomplete header entry");
    }
    StTensor t;
    t.name = name;
    t.file = path;
    std::string dt = entry["dtype"].is_string() ? entry["dtype"].get<std::string>() : "";
    if (dt == "F32") t.dtype = StDType::F32;
    else if (dt == "F16") t.dtype = StDType::F16;
    else if (dt == "BF16") t.dtype = StDType::BF16;
    else bad("has unsupported dtype '" + dt + "' (BF16, F16 and F32 are supported)");
    if (!entry["shape"].is_array()) bad("has a malformed shape");
    unsigned __int128 numel = 1;
    for (auto& d : entry["shape"]) {
      if (!d.is_number_unsigned()) bad("has a malformed shape");
      t.shape.push_back(d.get<int64_t>());
      numel *= d.get<uint64_t>();
      if (numel > ((unsigned __int128)1 << 48)) bad("is impossibly large");
    }
    auto& off = entry["data_offsets"];
    if (!off.is_array() || off.size() != 2 || !off[0].is_number_unsigned() || !off[1].is_number_unsigned()) {
      bad("has malformed data_offsets");
    }
    uint64_t begin = off[0].get<uint64_t>(), end = off[1].get<uint64_t>();
    if (begin > end || end > data_size) bad("has data_offsets outside the file");
    if (end - begin != uint64_t(numel) * st_dtype_size(t.dtype)) bad("has a byte size that disagrees with its shape");
    t.bytes = {m.data + data_start + begin, end - begin};
    if (tensors_.count(name)) bad("appears in more than one shard");
    tensors_.emplace(name, std::move(t));
  }
  mappings_.push_back(m.owner);
}

Checkpoint Checkpoint::open_dir(const std::string& dir) {
  namespace fs = std::filesystem;
  Checkpoint c;
  fs::path single = fs::path(dir) / "model.safetensors";
  fs::path index = fs::path(dir) / "model.safetensors.index.json";
  if (fs::exists(index)) {
    std::ifstream in(index);
    nlohmann::json j;
    try {
      in >> j;
    } catch (const nlohmann::json::exception& e) {
      throw Error("'" + index.string() + "' is not valid JSON: " + e.what());
    }
    if (!j.contains("weight_map") || !j["weight_map"].is_object()) {
      throw Error("'" + index.string() + "' has no weight_map");
    }
    std::set<std::string> shards;
    for (auto& [name, file] : j["weight_map"].items()) {
      if (!file.is_string()) throw Error("'" + index.string() + "': weight_map entry for '" + name + "' is not a file name");
      std::string f = file.get<std::string>();
      if (f.find('/') != std::string::npos || f.find("..") != std::string::npos) {
        throw Error("'" + index.string() + "' names a shard outside the folder: '" + f + "'");
      }
      shards.insert(f);
    }
    for (const auto& f : shards) c.add_file((fs::path(dir) / f).string());
    for (auto& [name, file] : j["weight_map"].items()) {
      auto it = c.tensors_.find(name);
      std::string shard = (fs::path(dir) / file.get<std::string>()).string();
      if (it == c.tensors_.end() || it->second.file != shard) {
        throw Error("'" + index.string() + "' lists tensor '" + name + "' but shard '" +
                    file.get<std::string>() + "' does not hold it");
      }
    }
  } else if (fs::exists(single)) {
    c.add_file(single.string());
  } else {
    throw Error("'" + dir + "' holds neither model.safetensors nor model.safetensors.index.json");
  }
  return c;
}

}  // namespace taihri
