// The .npy reader on the fixture files and on truncated or corrupt bytes.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "runtime/fixture/npy.h"
#include "taihri/error.h"

namespace taihri {
namespace {

const std::string kTinyDir = std::string(TAIHRI_SHARED_DIR) + "/fixtures/qwen3vl-tiny/";

// A version-1 file with the given header dict and payload, padded as numpy pads it.
std::vector<uint8_t> npy_bytes(const std::string& dict, const std::vector<uint8_t>& payload) {
  std::string header = dict;
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string prefix = "\x93NUMPY";
  prefix += {'\x01', '\x00', static_cast<char>(header.size() & 0xff),
             static_cast<char>(header.size() >> 8)};
  const std::string file = prefix + header;
  std::vector<uint8_t> bytes(file.begin(), file.end());
  bytes.resize(file.size() + payload.size());
  if (!payload.empty()) std::memcpy(bytes.data() + file.size(), payload.data(), payload.size());
  return bytes;
}

template <typename T>
std::vector<uint8_t> raw(const std::vector<T>& values) {
  std::vector<uint8_t> out(values.size() * sizeof(T));
  std::memcpy(out.data(), values.data(), out.size());
  return out;
}

std::string error_of(const std::vector<uint8_t>& bytes) {
  try {
    parse_npy(bytes, "test.npy");
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

TEST(Npy, ReadsFixtureFiles) {
  const NpyArray pixels = read_npy(kTinyDir + "pixel_values.npy");
  EXPECT_EQ(pixels.dtype, NpyDtype::Float32);
  EXPECT_EQ(pixels.shape, (std::vector<int64_t>{280, 1536}));
  EXPECT_EQ(pixels.to_float32().size(), 280u * 1536u);
  const NpyArray grid = read_npy(kTinyDir + "image_grid_thw.npy");
  EXPECT_EQ(grid.dtype, NpyDtype::Int64);
  EXPECT_EQ(grid.to_int64(), (std::vector<int64_t>{1, 14, 20}));
  EXPECT_THROW(grid.to_float32(), Error);
  EXPECT_THROW(pixels.to_int64(), Error);
}

TEST(Npy, ParsesDtypesAndShapes) {
  const NpyArray i32 =
      parse_npy(npy_bytes("{'descr': '<i4', 'fortran_order': False, 'shape': (3,), }",
                          raw<int32_t>({-1, 0, 7})),
                "i32");
  EXPECT_EQ(i32.dtype, NpyDtype::Int32);
  EXPECT_EQ(i32.to_int64(), (std::vector<int64_t>{-1, 0, 7}));
  const NpyArray scalar =
      parse_npy(npy_bytes("{\"descr\": \"<f4\", \"fortran_order\": False, \"shape\": ()}",
                          raw<float>({2.5f})),
                "scalar");
  EXPECT_TRUE(scalar.shape.empty());
  EXPECT_EQ(scalar.num_elements(), 1);
  EXPECT_EQ(scalar.to_float32(), (std::vector<float>{2.5f}));
  const NpyArray empty = parse_npy(
      npy_bytes("{'descr': '<i8', 'fortran_order': False, 'shape': (0, 4), }", {}), "empty");
  EXPECT_EQ(empty.num_elements(), 0);
}

TEST(Npy, RejectsUnsupportedContent) {
  const auto f4 = raw<float>({1.0f, 2.0f});
  EXPECT_NE(error_of(npy_bytes("{'descr': '>f4', 'fortran_order': False, 'shape': (2,), }", f4))
                .find("unsupported npy dtype '>f4'"),
            std::string::npos);
  EXPECT_NE(error_of(npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (1,), }", f4))
                .find("unsupported npy dtype"),
            std::string::npos);
  EXPECT_NE(error_of(npy_bytes("{'descr': '<f4', 'fortran_order': True, 'shape': (2,), }", f4))
                .find("Fortran"),
            std::string::npos);
}

TEST(Npy, RejectsTruncatedAndCorruptFiles) {
  const auto good = npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), }",
                              raw<float>({1, 2, 3, 4}));
  ASSERT_EQ(error_of(good), "no error");

  std::vector<uint8_t> short_data(good.begin(), good.end() - 1);
  EXPECT_NE(error_of(short_data).find("truncated file"), std::string::npos);
  std::vector<uint8_t> long_data = good;
  long_data.push_back(0);
  EXPECT_NE(error_of(long_data).find("npy data is 17 bytes but the shape needs 16"),
            std::string::npos);
  std::vector<uint8_t> short_header(good.begin(), good.begin() + 40);
  EXPECT_NE(error_of(short_header).find("truncated npy header"), std::string::npos);
  EXPECT_NE(error_of(std::vector<uint8_t>(good.begin(), good.begin() + 9))
                .find("truncated npy header length"),
            std::string::npos);
  EXPECT_NE(error_of({}).find("bad magic"), std::string::npos);
  std::vector<uint8_t> bad_magic = good;
  bad_magic[1] = 'X';
  EXPECT_NE(error_of(bad_magic).find("bad magic"), std::string::npos);
  std::vector<uint8_t> bad_version = good;
  bad_version[6] = 9;
  EXPECT_NE(error_of(bad_version).find("version 9"), std::string::npos);

  const auto data = raw<float>({1, 2, 3, 4});
  for (const char* dict : {
           "{'descr': '<f4', 'fortran_order': False}",
           "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), 'extra': 1}",
           "{'descr': '<f4', 'fortran_order': False, 'shape': (2, -2), }",
           "{'descr': '<f4', 'fortran_order': 0, 'shape': (2, 2), }",
           "{'descr': '<f4', 'fortran_order': False, 'shape': [2, 2], }",
           "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), 'shape': (4,)}",
           "{'descr': '<f4 'fortran_order': False, 'shape': (2, 2), }",
           "'descr': '<f4', 'fortran_order': False, 'shape': (2, 2)",
           "{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999,), }",
           "{'descr': '<f4', 'fortran_order': False, 'shape': (4294967296, 4294967296, 16), }",
       }) {
    SCOPED_TRACE(dict);
    const std::string message = error_of(npy_bytes(dict, data));
    EXPECT_NE(message, "no error");
    EXPECT_EQ(message.rfind("test.npy: ", 0), 0u) << message;
  }
}

TEST(Npy, ReportsTheFileOfATruncatedFixtureCopy) {
  std::ifstream in(kTinyDir + "image_grid_thw.npy", std::ios::binary);
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                             std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 8u);
  const std::string path = ::testing::TempDir() + "truncated_grid.npy";
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size() - 8));
  try {
    read_npy(path);
    ADD_FAILURE() << "a truncated file was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_npy(::testing::TempDir() + "does_not_exist.npy"), Error);
}

}  // namespace
}  // namespace taihri
