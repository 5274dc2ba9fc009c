#include "runtime/model/model_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cstring>

#include "kernels/formats.h"
#include "taihri/error.h"

namespace taihri {

const char* dtype_name(DType dtype) {
  switch (dtype) {
    case DType::F32: return "f32";
    case DType::F16: return "f16";
    case DType::BF16: return "bf16";
    case DType::I8: return "i8";
    case DType::I32: return "i32";
    case DType::I64: return "i64";
    case DType::Q8_0: return "q8_0";
    case DType::Q4_0: return "q4_0";
  }
  return "unknown";
}

bool dtype_from_name(std::string_view name, DType* out) {
  for (DType d : {DType::F32, DType::F16, DType::BF16, DType::I8, DType::I32, DType::I64, DType::Q8_0,
                  DType::Q4_0}) {
    if (name == dtype_name(d)) {
      *out = d;
      return true;
    }
  }
  return false;
}

size_t dtype_element_size(DType dtype) {
  switch (dtype) {
    case DType::F32: return 4;
    case DType::F16: return 2;
    case DType::BF16: return 2;
    case DType::I8: return 1;
    case DType::I32: return 4;
    case DType::I64: return 8;
    default: return 0;
  }
}

static bool known_dtype(uint32_t v) {
  return v <= uint32_t(DType::I64) || v == uint32_t(DType::Q8_0) || v == uint32_t(DType::Q4_0);
}

int64_t TensorInfo::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

uint64_t tensor_expected_bytes(DType dtype, uint32_t layout, uint32_t layout_param,
                               std::span<const int64_t> shape) {
  unsigned __int128 numel = 1;
  for (int64_t d : shape) {
    if (d < 0) throw Error("negative dimension");
    numel *= uint64_t(d);
    if (numel > (unsigned __int128)(1) << 48) throw Error("tensor is impossibly large");
  }
  size_t elem = dtype_element_size(dtype);
  if (elem && layout == kernels::kLayoutRowMajor) {
    if (layout_param != 0) throw Error("a row-major tensor takes no layout parameter");
    return uint64_t(numel) * elem;
  }
  // Block formats and packed layouts are matrices [N, K]; higher dimensions fold into K, as the
  // Conv3d patch kernel [out, C, T, P, P] is read as [out, C*T*P*P].
  kernels::WeightFormat format;
  switch (dtype) {
    case DType::F32: format = kernels::WeightFormat::F32; break;
    case DType::BF16: format = kernels::WeightFormat::BF16; break;
    case DType::Q8_0: format = kernels::WeightFormat::Q8_0; break;
    case DType::Q4_0: format = kernels::WeightFormat::Q4_0; break;
    default: throw Error(std::string("dtype ") + dtype_name(dtype) + " cannot be stored in a packed layout");
  }
  if (shape.size() < 2) throw Error(std::string(dtype_name(dtype)) + " packed or block tensor must be a matrix");
  int64_t rows = shape[0];
  int64_t cols = rows ? int64_t(numel / uint64_t(rows)) : 0;
  return kernels::packed_bytes(format, layout, layout_param, rows, cols);
}

uint32_t crc32(std::span<const uint8_t> bytes, uint32_t seed) {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  uint32_t c = ~seed;
  for (uint8_t b : bytes) c = table[(c ^ b) & 0xFF] ^ (c >> 8);
  return ~c;
}

uint64_t content_hash64(std::span<const uint8_t> bytes) {
  constexpr uint64_t kOdd = 0x9E3779B97F4A7C15ull;
  uint64_t lanes[4] = {kOdd, kOdd ^ 0x1F, kOdd ^ 0x2E, kOdd ^ 0x3D};
  const uint8_t* p = bytes.data();
  const size_t n = bytes.size();
  size_t i = 0;
  for (; i + 32 <= n; i += 32) {
    for (int l = 0; l < 4; ++l) {
      uint64_t w;
      std::memcpy(&w, p + i + 8 * l, 8);
      lanes[l] = std::rotl((lanes[l] ^ w) * kOdd, 31);
    }
  }
  uint64_t tail = 0;
  for (size_t k = 0; i + k < n; ++k) tail |= uint64_t(p[i + k]) << (8 * k);
  uint64_t h = uint64_t(n) * kOdd ^ tail;
  for (uint64_t lane : lanes) h = std::rotl((h ^ lane) * kOdd, 27);
  // MurmurHash3's finaliser, so that every input bit reaches every output bit.
  h ^= h >> 33;
  h *= 0xFF51AFD7ED558CCDull;
  h ^= h >> 33;
  h *= 0xC4CEB9FE1A85EC53ull;
  h ^= h >> 33;
  return h;
}

ModelFile::~ModelFile() = default;

namespace {

// Maps the file read-only at a 2 MiB-aligned address and asks for huge pages: a huge-page
// mapping makes the kernel read the file into 2 MiB page-cache folios where the filesystem
// supports them (ext4, xfs) and map each with one TLB entry, and a 2 MiB-aligned mapping lets
// it do so for folios already cached. The decoder streams every weight once per token, so 4 KiB
// pages cost a TLB walk per 4 KiB (docs/performance.md, "Session 10"). Falls back to a plain
// mapping.
void* map_file(int fd, uint64_t size) {
  constexpr uint64_t kHuge = uint64_t(2) << 20;
  const uint64_t page = uint64_t(sysconf(_SC_PAGESIZE));
  void* area = mmap(nullptr, size + kHuge, PROT_NONE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
  if (area != MAP_FAILED) {
    const uintptr_t begin = uintptr_t(area), end = begin + size + kHuge;
    const uintptr_t start = (begin + kHuge - 1) & ~uintptr_t(kHuge - 1);
    void* map = mmap(reinterpret_cast<void*>(start), size, PROT_READ, MAP_PRIVATE | MAP_FIXED, fd, 0);
    if (map != MAP_FAILED) {
      const uintptr_t mapped_end = start + (size + page - 1) / page * page;
      if (start > begin) munmap(area, start - begin);
      if (end > mapped_end) munmap(reinterpret_cast<void*>(mapped_end), end - mapped_end);
#if defined(MADV_HUGEPAGE)
      madvise(map, size, MADV_HUGEPAGE);
#endif
      return map;
    }
    munmap(area, size + kHuge);
  }
  return mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
}

}  // namespace

ModelFile ModelFile::open(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error("cannot open model file '" + path + "': " + std::strerror(errno));
  struct stat st {};
  if (fstat(fd, &st) != 0) {
    int e = errno;
    ::close(fd);
    throw Error("cannot stat model file '" + path + "': " + std::strerror(e));
  }
  if (S_ISDIR(st.st_mode)) {
    ::close(fd);
    const bool checkpoint = ::access((path + "/config.json").c_str(), F_OK) == 0;
    throw Error("model file '" + path + "' is a folder" +
                (checkpoint ? " holding a Hugging Face checkpoint: `taihri convert " + path +
                                  " model.taihri --weights q4` makes a model file of it"
                            : ""));
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw Error("model file '" + path + "' is not a regular file");
  }
  uint64_t size = uint64_t(st.st_size);
  if (size < kModelHeaderSize) {
    ::close(fd);
    throw Error("model file '" + path + "' is too small (" + std::to_string(size) +
                " bytes) to be a .taihri file");
  }
  void* map = map_file(fd, size);
  int e = errno;
  ::close(fd);
  if (map == MAP_FAILED) throw Error("cannot map model file '" + path + "': " + std::strerror(e));
  ModelFile f;
  f.label_ = path;
  f.storage_ = std::shared_ptr<const void>(map, [size](const void* p) { munmap(const_cast<void*>(p), size); });
  f.base_ = static_cast<const uint8_t*>(map);
  f.size_ = size;
  f.parse();
  return f;
}

ModelFile ModelFile::from_bytes(std::shared_ptr<const std::vector<uint8_t>> bytes, const std::string& label) {
  ModelFile f;
  f.label_ = label;
  f.base_ = bytes->data();
  f.size_ = bytes->size();
  f.storage_ = std::move(bytes);
  f.parse();
  return f;
}

const TensorInfo* ModelFile::find(std::string_view name) const {
  auto it = by_name_.find(std::string(name));
  return it == by_name_.end() ? nullptr : &tensors_[it->second];
}

const TensorInfo& ModelFile::tensor(std::string_view name) const {
  const TensorInfo* t = find(name);
  if (!t) throw Error("model file '" + label_ + "' has no tensor '" + std::string(name) + "'");
  return *t;
}

namespace {

struct Section {
  const char* name;
  uint64_t offset, size;
};

// Bounds-checked cursor over the index section.
class Cursor {
 public:
  Cursor(const uint8_t* p, uint64_t n, const std::string& label) : p_(p), n_(n), label_(label) {}
  const uint8_t* take(uint64_t k, const char* what) {
    if (k > n_ - pos_) throw Error("model file '" + label_ + "': tensor index truncated in " + what);
    const uint8_t* r = p_ + pos_;
    pos_ += k;
    return r;
  }
  uint32_t u32(const char* what) { return le::get_u32(take(4, what)); }
  uint64_t u64(const char* what) { return le::get_u64(take(8, what)); }
  bool done() const { return pos_ == n_; }

 private:
  const uint8_t* p_;
  uint64_t n_, pos_ = 0;
  const std::string& label_;
};

}  // namespace

void ModelFile::parse() {
  auto fail = [&](const std::string& m) -> void { throw Error("model file '" + label_ + "': " + m); };
  if (size_ < kModelHeaderSize) fail("too small to be a .taihri file");
  if (std::memcmp(base_, kModelMagic, 8) != 0) fail("not a .taihri model file (bad magic)");
  version_ = le::get_u32(base_ + header::kVersion);
  if (version_ != kModelFormatVersion) {
    fail("format version " + std::to_string(version_) + " is not supported (this build reads version " +
         std::to_string(kModelFormatVersion) + "); reconvert the model with this taihri");
  }
  if (le::get_u32(base_ + header::kHeaderSize) != kModelHeaderSize) fail("unexpected header size");
  if (crc32({base_, header::kHeaderCrc}) != le::get_u32(base_ + header::kHeaderCrc)) {
    fail("header checksum mismatch (corrupt file)");
  }
  uint64_t recorded = le::get_u64(base_ + header::kFileSize);
  if (recorded != size_) {
    fail(recorded > size_ ? "truncated: header says " + std::to_string(recorded) + " bytes, file has " +
                                std::to_string(size_)
                          : "has " + std::to_string(size_ - recorded) + " trailing bytes after its end");
  }
  Section sections[3] = {
      {"config", le::get_u64(base_ + header::kConfigOffset), le::get_u64(base_ + header::kConfigSize)},
      {"tokenizer", le::get_u64(base_ + header::kTokenizerOffset), le::get_u64(base_ + header::kTokenizerSize)},
      {"index", le::get_u64(base_ + header::kIndexOffset), le::get_u64(base_ + header::kIndexSize)},
  };
  for (const Section& s : sections) {
    if (s.offset < kModelHeaderSize || s.offset > size_ || s.size > size_ - s.offset) {
      fail(std::string(s.name) + " section lies outside the file");
    }
  }
  for (int i = 0; i < 3; ++i) {
    for (int j = i + 1; j < 3; ++j) {
      const Section &a = sections[i], &b = sections[j];
      if (a.offset < b.offset + b.size && b.offset < a.offset + a.size) {
        fail(std::string(a.name) + " and " + b.name + " sections overlap");
      }
    }
  }
  const Section& cfg = sections[0];
  const Section& tok = sections[1];
  const Section& idx = sections[2];
  if (crc32({base_ + cfg.offset, cfg.size}) != le::get_u32(base_ + header::kConfigCrc)) {
    fail("config section checksum mismatch (corrupt file)");
  }
  if (crc32({base_ + idx.offset, idx.size}) != le::get_u32(base_ + header::kIndexCrc)) {
    fail("tensor index checksum mismatch (corrupt file)");
  }
  try {
    config_ = parse_config({base_ + cfg.offset, cfg.size});
    validate_config(config_);
  } catch (const Error& e) {
    fail(e.what());
  }
  tokenizer_ = {base_ + tok.offset, tok.size};

  uint64_t count = le::get_u64(base_ + header::kTensorCount);
  // Each entry takes at least 36 bytes, which bounds the count before anything is reserved.
  if (count > idx.size / 36 + 1) fail("tensor count " + std::to_string(count) + " does not fit the index");
  Cursor cur(base_ + idx.offset, idx.size, label_);
  tensors_.clear();
  tensors_.reserve(count);
  for (uint64_t i = 0; i < count; ++i) {
    TensorInfo t;
    uint32_t name_len = cur.u32("a name length");
    if (name_len == 0 || name_len > 4096) fail("tensor " + std::to_string(i) + " has a bad name length");
    const uint8_t* name = cur.take(name_len, "a name");
    t.name.assign(reinterpret_cast<const char*>(name), name_len);
    uint32_t dtype = cur.u32("a dtype");
    if (!known_dtype(dtype)) fail("tensor '" + t.name + "' has unknown dtype " + std::to_string(dtype));
    t.dtype = DType(dtype);
    t.layout = cur.u32("a layout");
    t.layout_param = cur.u32("a layout parameter");
    uint32_t ndim = cur.u32("a rank");
    if (ndim > 8) fail("tensor '" + t.name + "' has rank " + std::to_string(ndim));
    for (uint32_t d = 0; d < ndim; ++d) {
      uint64_t dim = cur.u64("a dimension");
      if (dim > (uint64_t(1) << 40)) fail("tensor '" + t.name + "' has an impossible dimension");
      t.shape.push_back(int64_t(dim));
    }
    t.offset = cur.u64("an offset");
    t.size = cur.u64("a size");
    if (t.offset % kTensorAlignment) fail("tensor '" + t.name + "' is not 64-byte aligned");
    if (t.offset < kModelHeaderSize || t.offset > size_ || t.size > size_ - t.offset) {
      fail("tensor '" + t.name + "' lies outside the file");
    }
    uint64_t expected = 0;
    try {
      expected = tensor_expected_bytes(t.dtype, t.layout, t.layout_param, t.shape);
    } catch (const Error& e) {
      fail("tensor '" + t.name + "': " + e.what());
    }
    if (expected != t.size) {
      fail("tensor '" + t.name + "' has " + std::to_string(t.size) + " bytes, its shape and dtype need " +
           std::to_string(expected));
    }
    for (const Section& s : sections) {
      if (t.offset < s.offset + s.size && s.offset < t.offset + t.size) {
        fail("tensor '" + t.name + "' overlaps the " + s.name + " section");
      }
    }
    if (!by_name_.emplace(t.name, tensors_.size()).second) fail("tensor '" + t.name + "' appears twice");
    tensors_.push_back(std::move(t));
  }
  if (!cur.done()) fail("tensor index has trailing bytes");
  std::vector<const TensorInfo*> order;
  for (const auto& t : tensors_) order.push_back(&t);
  std::sort(order.begin(), order.end(), [](auto* a, auto* b) { return a->offset < b->offset; });
  for (size_t i = 1; i < order.size(); ++i) {
    if (order[i - 1]->offset + order[i - 1]->size > order[i]->offset) {
      fail("tensors '" + order[i - 1]->name + "' and '" + order[i]->name + "' overlap");
    }
  }
}

}  // namespace taihri
