// The binary form: exact round trip, and every truncation or flipped byte is refused with
// taihri::Error (never a crash or a silently different tokenizer).
#include <gtest/gtest.h>

#include "mini_tokenizer.h"
#include "taihri/error.h"
#include "test_util.h"

namespace taihri::tok::test {
namespace {

void expect_rejected(const std::vector<uint8_t>& blob, const std::string& what) {
  try {
    Tokenizer::from_blob(blob);
    ADD_FAILURE() << what << ": accepted";
  } catch (const taihri::Error& e) {
    EXPECT_NE(std::string(e.what()).find("tokenizer blob"), std::string::npos) << e.what();
  }
}

TEST(Blob, RoundTripIsExact) {
  std::vector<uint8_t> blob = taihri().to_blob();
  Tokenizer copy = Tokenizer::from_blob(blob);
  EXPECT_EQ(copy.to_blob(), blob);
  EXPECT_EQ(copy.size(), taihri().size());
  EXPECT_EQ(copy.normalizes_nfc(), true);
  for (int32_t id : {0, 279, 151643, 151669, 152694}) EXPECT_EQ(copy.token_bytes(id), taihri().token_bytes(id));
}

TEST(Blob, EveryTruncationThrows) {
  Tokenizer small = Tokenizer::from_json_text(mini_tokenizer_json({{"a", "b"}, {"ab", "c"}}).dump());
  std::vector<uint8_t> blob = small.to_blob();
  for (size_t len = 0; len < blob.size(); ++len) {
    expect_rejected(std::vector<uint8_t>(blob.begin(), blob.begin() + ptrdiff_t(len)), "length " + std::to_string(len));
  }
  std::vector<uint8_t> longer = blob;
  longer.push_back(0);
  expect_rejected(longer, "one byte more");
}

TEST(Blob, FlippedBytesThrow) {
  Tokenizer small = Tokenizer::from_json_text(mini_tokenizer_json({{"a", "b"}, {"ab", "c"}}).dump());
  std::vector<uint8_t> blob = small.to_blob();
  for (size_t pos = 0; pos < blob.size(); ++pos) {
    for (uint8_t mask : {uint8_t(0x01), uint8_t(0x80), uint8_t(0xFF)}) {
      std::vector<uint8_t> bad = blob;
      bad[pos] ^= mask;
      expect_rejected(bad, "byte " + std::to_string(pos));
    }
  }
  std::vector<uint8_t> big = qwen3().to_blob();
  for (size_t pos = 0; pos < big.size(); pos += 40009) {
    std::vector<uint8_t> bad = big;
    bad[pos] ^= 0x10;
    expect_rejected(bad, "byte " + std::to_string(pos));
  }
}

TEST(Blob, WrongMagicAndVersionAreNamed) {
  std::vector<uint8_t> blob = Tokenizer::from_json_text(mini_tokenizer_json({}).dump()).to_blob();
  std::vector<uint8_t> other = blob;
  other[0] = 'X';
  EXPECT_THROW(
      try { Tokenizer::from_blob(other); } catch (const taihri::Error& e) {
        EXPECT_NE(std::string(e.what()).find("bad magic"), std::string::npos);
        throw;
      },
      taihri::Error);
  other = blob;
  other[8] = 7;
  EXPECT_THROW(
      try { Tokenizer::from_blob(other); } catch (const taihri::Error& e) {
        EXPECT_NE(std::string(e.what()).find("version 7"), std::string::npos);
        throw;
      },
      taihri::Error);
}

}  // namespace
}  // namespace taihri::tok::test
