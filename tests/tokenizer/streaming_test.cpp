// StreamingDecoder: only complete characters come out, and the pieces add up to decode().
#include <gtest/gtest.h>

#include <random>

#include "taihri/error.h"
#include "test_util.h"

namespace taihri::tok::test {
namespace {

TEST(Streaming, HoldsPartialCharactersBack) {
  const Tokenizer& tok = qwen3();
  // U+F0000 U+10FFFD are byte tokens only: 4 + 4 ids.
  std::vector<int32_t> ids = tok.encode("\xF3\xB0\x80\x80\xF4\x8F\xBF\xBD");
  ASSERT_EQ(ids.size(), 8u);
  StreamingDecoder stream(tok);
  std::vector<std::string> outputs;
  for (int32_t id : ids) outputs.push_back(stream.push(id));
  EXPECT_EQ(outputs, (std::vector<std::string>{"", "", "", "\xF3\xB0\x80\x80", "", "", "", "\xF4\x8F\xBF\xBD"}));
  EXPECT_EQ(stream.flush(), "");
}

TEST(Streaming, FlushReplacesAnIncompleteTail) {
  const Tokenizer& tok = qwen3();
  std::vector<int32_t> ids = tok.encode("a\xF0\x9F\x98\x80");
  StreamingDecoder stream(tok);
  std::string text;
  for (size_t i = 0; i + 1 < ids.size(); ++i) text += stream.push(ids[i]);
  if (ids.size() >= 3) {
    // Cut inside the emoji when it spans several tokens; otherwise it is whole.
    EXPECT_EQ(text + stream.flush(), tok.decode(std::span(ids).first(ids.size() - 1)));
  }
  StreamingDecoder lone(tok);
  EXPECT_EQ(lone.push(tok.encode("\xF3\xB0\x80\x80")[0]), "");
  EXPECT_EQ(lone.flush(), "\xEF\xBF\xBD");
  EXPECT_EQ(lone.flush(), "");
}

TEST(Streaming, InvalidSequencesComeOutReplacedAtOnce) {
  const Tokenizer& tok = qwen3();
  // Byte 0xFF alone can never start a character.
  int32_t ff = *tok.token_id("\xC3\xBF");
  StreamingDecoder stream(tok);
  EXPECT_EQ(stream.push(ff), "\xEF\xBF\xBD");
}

TEST(Streaming, SkipsSpecialTokensOnRequest) {
  const Tokenizer& tok = qwen3();
  std::vector<int32_t> ids = tok.encode("<|im_start|>assistant\nHi<|im_end|>");
  StreamingDecoder keep(tok), skip(tok, true);
  std::string kept, skipped;
  for (int32_t id : ids) {
    kept += keep.push(id);
    skipped += skip.push(id);
  }
  EXPECT_EQ(kept + keep.flush(), "<|im_start|>assistant\nHi<|im_end|>");
  EXPECT_EQ(skipped + skip.flush(), "assistant\nHi");
  EXPECT_THROW(keep.push(-5), taihri::Error);
}

TEST(Streaming, RandomIdsAddUpToDecode) {
  const Tokenizer& tok = taihri();
  std::mt19937 rng(1234);
  std::uniform_int_distribution<int32_t> any_id(0, tok.size() - 1);
  std::uniform_int_distribution<int32_t> byte_id(0, 255);  // single-byte tokens: ids 0..255 are bytes
  for (int round = 0; round < 200; ++round) {
    std::vector<int32_t> ids;
    for (int k = 0; k < 30; ++k) ids.push_back(rng() % 3 == 0 ? any_id(rng) : byte_id(rng));
    for (bool skip : {false, true}) {
      StreamingDecoder stream(tok, skip);
      std::string text;
      for (int32_t id : ids) {
        std::string piece = stream.push(id);
        text += piece;
      }
      text += stream.flush();
      ASSERT_EQ(text, tok.decode(ids, skip)) << "round " << round;
    }
  }
}

}  // namespace
}  // namespace taihri::tok::test
