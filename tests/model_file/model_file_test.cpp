// The .taihri container: round trips, and clean failures on every kind of damage.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include "runtime/model/model_file.h"
#include "taihri/error.h"
#include "weights_tools/model_writer.h"

namespace taihri {
namespace {

ModelConfig small_config() {
  ModelConfig c;
  c.text.hidden_size = 64;
  c.text.num_hidden_layers = 2;
  c.text.num_attention_heads = 4;
  c.text.num_key_value_heads = 2;
  c.text.head_dim = 16;
  c.text.intermediate_size = 128;
  c.text.vocab_size = 151936;
  c.text.max_position_embeddings = 4096;
  c.text.mrope_section = {4, 2, 2};
  c.vision.depth = 3;
  c.vision.hidden_size = 32;
  c.vision.num_heads = 2;
  c.vision.intermediate_size = 64;
  c.vision.num_position_embeddings = 16;
  c.vision.out_hidden_size = 64;
  c.vision.deepstack_visual_indexes = {0, 2};
  c.task.system_prompt = "You are a helpful assistant";
  return c;
}

struct Built {
  std::shared_ptr<const std::vector<uint8_t>> bytes;
  std::vector<std::vector<uint8_t>> tensors;
};

Built build_file() {
  ModelWriter w = ModelWriter::to_memory();
  std::vector<uint8_t> tok(1000);
  for (size_t i = 0; i < tok.size(); ++i) tok[i] = uint8_t(i * 7);
  w.begin(small_config(), tok);
  Built b;
  std::mt19937 rng(1);
  auto add = [&](const std::string& name, DType dt, std::vector<int64_t> shape) {
    std::vector<uint8_t> data(tensor_expected_bytes(dt, 0, 0, shape));
    for (auto& x : data) x = uint8_t(rng());
    w.add_tensor(name, dt, shape, data);
    b.tensors.push_back(data);
  };
  add("a.weight", DType::F32, {3, 5});
  add("b.weight", DType::BF16, {7, 3});
  add("c.bias", DType::F32, {11});
  add("d.table", DType::BF16, {2, 3, 2, 4, 4});
  b.bytes = w.finish();
  return b;
}

TEST(ModelFile, RoundTripsConfigTokenizerAndTensors) {
  Built b = build_file();
  ModelFile f = ModelFile::from_bytes(b.bytes);
  EXPECT_EQ(describe_config(f.config()), describe_config(small_config()));
  ASSERT_EQ(f.tokenizer_section().size(), 1000u);
  EXPECT_EQ(f.tokenizer_section()[999], uint8_t(999 * 7));
  ASSERT_EQ(f.tensors().size(), 4u);
  const char* names[] = {"a.weight", "b.weight", "c.bias", "d.table"};
  for (int i = 0; i < 4; ++i) {
    const TensorInfo& t = f.tensor(names[i]);
    EXPECT_EQ(t.offset % kTensorAlignment, 0u);
    ASSERT_EQ(t.size, b.tensors[i].size());
    EXPECT_EQ(0, std::memcmp(f.data(t), b.tensors[i].data(), t.size)) << names[i];
  }
  EXPECT_EQ(f.tensor("d.table").shape, (std::vector<int64_t>{2, 3, 2, 4, 4}));
  EXPECT_EQ(f.find("nope"), nullptr);
  EXPECT_THROW(f.tensor("nope"), Error);
}

TEST(ModelFile, FileWriterAndMmapReaderAgree) {
  auto path = std::filesystem::temp_directory_path() / "taihri_model_file_test.taihri";
  Built b = build_file();
  {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(b.bytes->data()), std::streamsize(b.bytes->size()));
  }
  ModelFile f = ModelFile::open(path.string());
  EXPECT_EQ(f.file_size(), b.bytes->size());
  EXPECT_EQ(0, std::memcmp(f.data(f.tensor("b.weight")), b.tensors[1].data(), b.tensors[1].size()));
  std::filesystem::remove(path);
  EXPECT_THROW(ModelFile::open(path.string()), Error);
}

TEST(ModelFile, FileWriterLeavesNothingBehindOnFailure) {
  auto path = std::filesystem::temp_directory_path() / "taihri_model_file_unfinished.taihri";
  {
    ModelWriter w = ModelWriter::to_file(path.string());
    w.begin(small_config(), {});
    std::vector<uint8_t> wrong(3);
    std::vector<int64_t> shape{2, 2};
    EXPECT_THROW(w.add_tensor("x", DType::F32, shape, wrong), Error);
  }
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(path.string() + ".tmp"));
}

void expect_rejected(std::vector<uint8_t> bytes, const std::string& what) {
  auto shared = std::make_shared<const std::vector<uint8_t>>(std::move(bytes));
  try {
    ModelFile::from_bytes(shared);
    ADD_FAILURE() << "accepted: " << what;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("model file"), std::string::npos) << e.what();
  }
}

TEST(ModelFile, EveryTruncationIsRejected) {
  Built b = build_file();
  const auto& full = *b.bytes;
  for (size_t len = 0; len < full.size(); len += (len < 512 ? 1 : 61)) {
    expect_rejected(std::vector<uint8_t>(full.begin(), full.begin() + long(len)), "truncated to " + std::to_string(len));
  }
  std::vector<uint8_t> longer = full;
  longer.push_back(0);
  expect_rejected(longer, "one trailing byte");
}

TEST(ModelFile, EveryFlippedMetadataByteIsRejected) {
  Built b = build_file();
  ModelFile ok = ModelFile::from_bytes(b.bytes);
  const auto& full = *b.bytes;
  uint64_t cfg_off = le::get_u64(full.data() + header::kConfigOffset);
  uint64_t cfg_size = le::get_u64(full.data() + header::kConfigSize);
  uint64_t idx_off = le::get_u64(full.data() + header::kIndexOffset);
  std::vector<size_t> positions;
  for (size_t i = 0; i < kModelHeaderSize; ++i) positions.push_back(i);
  for (size_t i = cfg_off; i < cfg_off + cfg_size; i += 3) positions.push_back(i);
  for (size_t i = idx_off; i < full.size(); ++i) positions.push_back(i);
  for (size_t pos : positions) {
    // Header bytes past the checksum and the unused tail are covered by the header checksum too.
    std::vector<uint8_t> bad = full;
    bad[pos] ^= 0x5A;
    expect_rejected(bad, "flipped byte at " + std::to_string(pos));
  }
}

// Rewrites one index entry field and re-seals the checksums, so the semantic checks (not the
// checksums) must catch the damage.
std::vector<uint8_t> reseal_with(const std::vector<uint8_t>& full, size_t tensor, const char* field, uint64_t value) {
  std::vector<uint8_t> b = full;
  uint64_t idx_off = le::get_u64(b.data() + header::kIndexOffset);
  uint64_t idx_size = le::get_u64(b.data() + header::kIndexSize);
  size_t p = idx_off;
  for (size_t i = 0;; ++i) {
    uint32_t name_len = le::get_u32(&b[p]);
    size_t q = p + 4 + name_len;
    size_t dtype_at = q;
    uint32_t ndim = le::get_u32(&b[q + 12]);
    size_t shape_at = q + 16;
    size_t offset_at = shape_at + 8 * ndim;
    size_t size_at = offset_at + 8;
    if (i == tensor) {
      std::string f = field;
      if (f == "offset") le::put_u64(&b[offset_at], value);
      if (f == "size") le::put_u64(&b[size_at], value);
      if (f == "dim0") le::put_u64(&b[shape_at], value);
      if (f == "dtype") le::put_u32(&b[dtype_at], uint32_t(value));
      if (f == "name_len") le::put_u32(&b[p], uint32_t(value));
      break;
    }
    p = size_at + 8;
  }
  le::put_u32(b.data() + header::kIndexCrc, crc32({b.data() + idx_off, idx_size}));
  le::put_u32(b.data() + header::kHeaderCrc, crc32({b.data(), header::kHeaderCrc}));
  return b;
}

TEST(ModelFile, SemanticIndexDamageIsRejected) {
  Built b = build_file();
  const auto& full = *b.bytes;
  ModelFile f = ModelFile::from_bytes(b.bytes);
  uint64_t second = f.tensors()[1].offset;
  expect_rejected(reseal_with(full, 0, "offset", second), "overlapping tensors");
  expect_rejected(reseal_with(full, 0, "offset", full.size() + 64 * 10), "offset past the end");
  expect_rejected(reseal_with(full, 0, "offset", 1ull << 62), "huge offset");
  expect_rejected(reseal_with(full, 0, "offset", f.tensors()[0].offset + 4), "misaligned offset");
  expect_rejected(reseal_with(full, 0, "offset", 64), "tensor over the header and config");
  expect_rejected(reseal_with(full, 1, "size", ~0ull), "huge size");
  expect_rejected(reseal_with(full, 1, "size", 6), "size disagreeing with the shape");
  expect_rejected(reseal_with(full, 2, "dim0", 1ull << 50), "huge dimension");
  expect_rejected(reseal_with(full, 2, "dtype", 99), "unknown dtype");
  expect_rejected(reseal_with(full, 3, "name_len", 1u << 30), "huge name length");
}

TEST(ModelFile, WrongKindAndVersionAreNamed) {
  Built b = build_file();
  std::vector<uint8_t> v2 = *b.bytes;
  le::put_u32(v2.data() + header::kVersion, 2);
  le::put_u32(v2.data() + header::kHeaderCrc, crc32({v2.data(), header::kHeaderCrc}));
  try {
    ModelFile::from_bytes(std::make_shared<const std::vector<uint8_t>>(v2));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("version 2"), std::string::npos) << e.what();
  }
  std::vector<uint8_t> gguf = *b.bytes;
  std::memcpy(gguf.data(), "GGUF", 4);
  try {
    ModelFile::from_bytes(std::make_shared<const std::vector<uint8_t>>(gguf));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not a .taihri"), std::string::npos) << e.what();
  }
}

TEST(ModelConfig, ValidationNamesTheProblem) {
  ModelConfig c = small_config();
  c.text.mrope_section = {4, 2, 1};
  EXPECT_THROW(validate_config(c), Error);
  c = small_config();
  c.vision.deepstack_visual_indexes = {3};
  EXPECT_THROW(validate_config(c), Error);
  c = small_config();
  c.text.num_key_value_heads = 3;
  EXPECT_THROW(validate_config(c), Error);
  EXPECT_NO_THROW(validate_config(small_config()));
}

TEST(ModelConfig, MissingFieldIsReported) {
  std::vector<uint8_t> bytes = serialize_config(small_config());
  EXPECT_NO_THROW(parse_config(bytes));
  ASSERT_GT(bytes.size(), size_t(40));
  // erase, not resize: GCC 12's sanitizer build cannot rule out a growing resize here and warns.
  bytes.erase(bytes.end() - 40, bytes.end());
  EXPECT_THROW(parse_config(bytes), Error);
}

// Files written before task.bin_decoding existed end at task.system_prompt: they read as argmax.
TEST(ModelConfig, BinDecodingIsOptionalAndChecked) {
  ModelConfig c = small_config();
  c.task.bin_decoding = "median";
  std::vector<uint8_t> bytes = serialize_config(c);
  EXPECT_EQ(parse_config(bytes).task.bin_decoding, "median");
  // The field is the last one; cut at its 2-byte key length, the section is an older writer's.
  const std::string key = "task.bin_decoding";
  auto at = std::search(bytes.begin(), bytes.end(), key.begin(), key.end());
  ASSERT_NE(at, bytes.end());
  bytes.erase(at - 2, bytes.end());
  EXPECT_EQ(parse_config(bytes).task.bin_decoding, "argmax");
  c.task.bin_decoding = "mean";
  EXPECT_THROW(validate_config(c), Error);
  c.task.bin_decoding = "argmax";
  EXPECT_NO_THROW(validate_config(c));
}

// Files written before vision.rope_theta existed lack the field: they read as 10000, the theta
// they were run with.
TEST(ModelConfig, VisionRopeThetaIsOptionalAndChecked) {
  ModelConfig c = small_config();
  c.vision.rope_theta = 500.0;
  std::vector<uint8_t> bytes = serialize_config(c);
  EXPECT_EQ(parse_config(bytes).vision.rope_theta, 500.0);
  // One double field: 2-byte key length, key, type byte, 4-byte payload length, 8 bytes.
  const std::string key = "vision.rope_theta";
  auto at = std::search(bytes.begin(), bytes.end(), key.begin(), key.end());
  ASSERT_NE(at, bytes.end());
  bytes.erase(at - 2, at + std::ptrdiff_t(key.size() + 1 + 4 + 8));
  EXPECT_EQ(parse_config(bytes).vision.rope_theta, 10000.0);
  for (double bad : {0.0, -1.0, std::nan("")}) {
    c.vision.rope_theta = bad;
    EXPECT_THROW(validate_config(c), Error) << bad;
  }
}

// Qwen3-VL interleaves the MRoPE sections; the decoder implements only that, so a file that
// says otherwise is refused instead of being run interleaved.
TEST(ModelConfig, NonInterleavedMropeIsRefused) {
  ModelConfig c = small_config();
  c.text.mrope_interleaved = false;
  try {
    validate_config(c);
    FAIL() << "mrope_interleaved = false was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("mrope_interleaved"), std::string::npos) << e.what();
  }
  const std::vector<uint8_t> bytes = serialize_config(c);
  EXPECT_NO_THROW(parse_config(bytes));
}

}  // namespace
}  // namespace taihri

namespace taihri {
namespace {

TEST(ModelFile, PackedQuantizedTensorsAreSizedByTheirLayout) {
  std::vector<int64_t> shape{40, 70};  // ragged rows (not a multiple of 16) and K (not of 32)
  uint64_t q4 = tensor_expected_bytes(DType::Q4_0, 1, 16, shape);
  uint64_t q8_plain = tensor_expected_bytes(DType::Q8_0, 0, 0, shape);
  EXPECT_EQ(q8_plain, 40u * 3u * 34u);
  EXPECT_GT(q4, 0u);
  EXPECT_THROW(tensor_expected_bytes(DType::Q4_0, 1, 8, shape), Error);
  EXPECT_THROW(tensor_expected_bytes(DType::Q4_0, 7, 0, shape), Error);
  EXPECT_THROW(tensor_expected_bytes(DType::I32, 1, 16, shape), Error);
  std::vector<int64_t> vec{64};
  EXPECT_THROW(tensor_expected_bytes(DType::Q8_0, 0, 0, vec), Error);

  ModelWriter w = ModelWriter::to_memory();
  w.begin(small_config(), {});
  std::vector<uint8_t> data(q4, 0x11);
  w.add_tensor("packed", DType::Q4_0, shape, data, 1, 16);
  std::vector<uint8_t> short_data(q4 - 1);
  EXPECT_THROW(w.add_tensor("short", DType::Q4_0, shape, short_data, 1, 16), Error);
  ModelFile f = ModelFile::from_bytes(w.finish());
  const TensorInfo& t = f.tensor("packed");
  EXPECT_EQ(t.layout, 1u);
  EXPECT_EQ(t.layout_param, 16u);
  EXPECT_EQ(t.size, q4);
}

}  // namespace
}  // namespace taihri
