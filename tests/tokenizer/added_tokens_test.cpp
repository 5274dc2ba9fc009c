// Added-token rules (leftmost-longest matching, lstrip, rstrip, single_word, normalized,
// special) on the Qwen3 tokenizer plus extra tokens. Expected ids and texts come from HF
// tokenizers 0.23.2 run on the same tokenizer.json.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "taihri/error.h"
#include "test_util.h"

namespace taihri::tok::test {
namespace {

const Tokenizer& with_flagged_tokens() {
  static const Tokenizer t = [] {
    auto j = nlohmann::json::parse(read_file(shared_path("tokenizer/tokenizer.json")));
    struct Extra {
      const char* content;
      bool lstrip, rstrip, single_word, normalized, special;
    };
    const Extra extras[] = {
        {"<L>", true, false, false, false, false},          {"<R>", false, true, false, false, false},
        {"<LR>", true, true, false, false, false},          {"cat", false, false, true, false, false},
        {"ke\xCC\x81", false, false, false, true, false},   {"<a>", false, false, false, false, false},
        {"<a><b>", false, false, false, false, false},      {"\xCE\xA9-word", false, false, true, true, false},
        {"<sp>", false, false, false, false, true},
    };
    int id = 151669;
    for (const Extra& e : extras) {
      j["added_tokens"].push_back({{"id", id++}, {"content", e.content}, {"lstrip", e.lstrip}, {"rstrip", e.rstrip},
                                   {"single_word", e.single_word}, {"normalized", e.normalized}, {"special", e.special}});
    }
    return Tokenizer::from_json_text(j.dump());
  }();
  return t;
}

struct FlagCase {
  const char* text;
  std::vector<int32_t> ids;
  const char* decoded;
  const char* decoded_skip_special;
};

TEST(AddedTokens, FlagsMatchHuggingFace) {
  const FlagCase cases[] = {
      {"a <L> b", {64, 151669, 293}, "a<L> b", "a<L> b"},
      {"a  \t<L>b", {64, 151669, 65}, "a<L>b", "a<L>b"},
      {"<L>", {151669}, "<L>", "<L>"},
      {"\xE3\x80\x80<L>", {151669}, "<L>", "<L>"},
      {"x<R>  y", {87, 151670, 88}, "x<R>y", "x<R>y"},
      {"x<R>\xC2\xA0\n y", {87, 151670, 88}, "x<R>y", "x<R>y"},
      {"x <LR>  y", {87, 151671, 88}, "x<LR>y", "x<LR>y"},
      {" <LR> <LR> ", {151671, 151671}, "<LR><LR>", "<LR><LR>"},
      {"cat", {4616}, "cat", "cat"},
      {"a cat b", {64, 220, 4616, 293}, "a cat b", "a cat b"},
      {"cats", {37452}, "cats", "cats"},
      {"concat", {20164}, "concat", "concat"},
      {"cat_", {4616, 62}, "cat_", "cat_"},
      {"_cat", {20825}, "_cat", "_cat"},
      {"cat.", {4616, 13}, "cat.", "cat."},
      {"\xC3\xA9""cat", {963, 4616}, "\xC3\xA9""cat", "\xC3\xA9""cat"},
      {"1cat", {16, 4616}, "1cat", "1cat"},
      {"cat1", {4616, 16}, "cat1", "cat1"},
      {"cat\xCC\x81", {4616, 53839}, "cat\xCC\x81", "cat\xCC\x81"},
      {"\xCC\x81""cat", {53839, 4616}, "\xCC\x81""cat", "\xCC\x81""cat"},
      {"a\xE2\x80\x8D""cat", {64, 378, 235, 4616}, "a\xE2\x80\x8D""cat", "a\xE2\x80\x8D""cat"},
      // A normalized token is stored in NFC: its decomposed and composed spellings both match,
      // and it decodes through the byte-level map (U+00E9 is byte 0xE9 there), as HF does.
      {"ke\xCC\x81", {151672}, "k\xEF\xBF\xBD", "k\xEF\xBF\xBD"},
      {"k\xC3\xA9", {151672}, "k\xEF\xBF\xBD", "k\xEF\xBF\xBD"},
      {"xk\xC3\xA9""y", {87, 151672, 88}, "xk\xEF\xBF\xBD""y", "xk\xEF\xBF\xBD""y"},
      {"<a><b>", {151674}, "<a><b>", "<a><b>"},
      {"<a><b", {151673, 33177}, "<a><b", "<a><b"},
      {"<a><a><b>", {151673, 151674}, "<a><a><b>", "<a><a><b>"},
      {"<a>x<b>", {151673, 87, 33177, 29}, "<a>x<b>", "<a>x<b>"},
      {"\xCE\xA9-word", {151675}, "\xCE\xA9-word", "\xCE\xA9-word"},
      {"\xE2\x84\xA6-word", {151675}, "\xCE\xA9-word", "\xCE\xA9-word"},
      {"a\xCE\xA9-word", {64, 144572, 37328}, "a\xCE\xA9-word", "a\xCE\xA9-word"},
      {"\xCE\xA9-word!", {151675, 0}, "\xCE\xA9-word!", "\xCE\xA9-word!"},
      {"<sp>x", {151676, 87}, "<sp>x", "x"},
      {"<|im_start|><sp><think>", {151644, 151676, 151667}, "<|im_start|><sp><think>", "<think>"},
  };
  const Tokenizer& tok = with_flagged_tokens();
  for (const FlagCase& c : cases) {
    EXPECT_EQ(tok.encode(c.text), c.ids) << c.text;
    EXPECT_EQ(tok.decode(c.ids), c.decoded) << c.text;
    EXPECT_EQ(tok.decode(c.ids, true), c.decoded_skip_special) << c.text;
  }
}

TEST(AddedTokens, IdsFollowHuggingFaceAssignment) {
  // "cat" is a vocab entry, so it takes the vocab id and the later tokens move down by one.
  const Tokenizer& tok = with_flagged_tokens();
  EXPECT_EQ(tok.token_id("cat"), 4616);
  EXPECT_TRUE(tok.is_added(4616));
  EXPECT_EQ(tok.token_id("k\xC3\xA9"), 151672);
  EXPECT_EQ(tok.token_id("<sp>"), 151676);
  EXPECT_EQ(tok.size(), 151677);
  EXPECT_TRUE(tok.is_special(151676));
  EXPECT_FALSE(tok.is_special(151675));
}

TEST(AddedTokens, FlagsSurviveTheBlob) {
  const Tokenizer& tok = with_flagged_tokens();
  Tokenizer copy = Tokenizer::from_blob(tok.to_blob());
  ASSERT_EQ(copy.added_tokens().size(), tok.added_tokens().size());
  for (size_t i = 0; i < tok.added_tokens().size(); ++i) {
    const AddedToken &a = tok.added_tokens()[i], &b = copy.added_tokens()[i];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.content, b.content);
    EXPECT_EQ(std::tie(a.special, a.lstrip, a.rstrip, a.single_word, a.normalized),
              std::tie(b.special, b.lstrip, b.rstrip, b.single_word, b.normalized));
  }
  for (const char* text : {"x <LR>  y", "a cat b", "xk\xC3\xA9y", "<a><a><b>"}) EXPECT_EQ(copy.encode(text), tok.encode(text));
}

TEST(AddedTokens, QwenSpecialTokens) {
  const Tokenizer& tok = qwen3();
  EXPECT_EQ(tok.token_id("<|endoftext|>"), 151643);
  EXPECT_EQ(tok.token_id("<|im_end|>"), 151645);
  EXPECT_EQ(tok.token_id("<|image_pad|>"), 151655);
  EXPECT_EQ(tok.token_id("</think>"), 151668);
  EXPECT_EQ(tok.token_id("\xC4\xA0the"), 279);  // vocab text "Ġthe"
  EXPECT_EQ(tok.token_id("no such token"), std::nullopt);
  EXPECT_EQ(tok.size(), 151669);
  EXPECT_TRUE(tok.is_special(151645));
  EXPECT_TRUE(tok.is_added(151667));
  EXPECT_FALSE(tok.is_special(151667));  // <think> is added but not special
  EXPECT_FALSE(tok.is_added(279));
  EXPECT_EQ(tok.token_bytes(279), " the");
  EXPECT_EQ(tok.token_bytes(151644), "<|im_start|>");
  EXPECT_EQ(tok.added_tokens().size(), 26u);
  EXPECT_THROW(tok.token_bytes(151669), taihri::Error);
  EXPECT_THROW(tok.token_bytes(-1), taihri::Error);
}

TEST(AddedTokens, TaihriTokensAreSingleIds) {
  const Tokenizer& tok = taihri();
  EXPECT_EQ(tok.token_id("<|kpt2d_start|>"), 151669);
  EXPECT_EQ(tok.token_id("<|kpt3d_end|>"), 151672);
  EXPECT_EQ(tok.token_id("<0>"), 151695);
  EXPECT_EQ(tok.token_id("<999>"), 152694);
  EXPECT_EQ(tok.encode("<261>, <630>"), (std::vector<int32_t>{151956, 11, 220, 152325}));
  EXPECT_EQ(tok.size(), 152695);
}

}  // namespace
}  // namespace taihri::tok::test
