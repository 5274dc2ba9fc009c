// Tokenizer files that are missing, malformed or of another kind are refused by name.
#include <gtest/gtest.h>

#include "mini_tokenizer.h"
#include "taihri/error.h"
#include "tokenizer/tokenizer.h"

namespace taihri::tok::test {
namespace {

std::string load_error(const nlohmann::json& j) {
  try {
    Tokenizer::from_json_text(j.dump(), "test.json");
  } catch (const taihri::Error& e) {
    return e.what();
  }
  return "accepted";
}

void expect_error(const nlohmann::json& j, const std::string& fragment) {
  std::string message = load_error(j);
  EXPECT_NE(message.find(fragment), std::string::npos) << message;
  EXPECT_NE(message.find("test.json"), std::string::npos) << message;
}

TEST(Errors, MissingFile) {
  try {
    Tokenizer::from_json_file("/nonexistent/tokenizer.json");
    FAIL();
  } catch (const taihri::Error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos);
  }
}

TEST(Errors, NotJson) {
  EXPECT_THROW(Tokenizer::from_json_text("{\"model\": ", "x"), taihri::Error);
  EXPECT_THROW(Tokenizer::from_json_text("[1, 2]", "x"), taihri::Error);
  EXPECT_THROW(Tokenizer::from_json_text("", "x"), taihri::Error);
}

TEST(Errors, UnsupportedParts) {
  auto base = mini_tokenizer_json({{"a", "b"}});
  auto j = base;
  j["model"]["type"] = "WordPiece";
  expect_error(j, "unsupported model type WordPiece");
  j = base;
  j["normalizer"] = {{"type", "NFKC"}};
  expect_error(j, "unsupported normalizer NFKC");
  j = base;
  j["pre_tokenizer"] = {{"type", "ByteLevel"}, {"add_prefix_space", false}, {"use_regex", true}};
  expect_error(j, "unsupported pre-tokenizer");
  j = base;
  j["pre_tokenizer"]["pretokenizers"][0]["pattern"]["Regex"] = "\\s+";
  expect_error(j, "split pattern");
  j = base;
  j["pre_tokenizer"]["pretokenizers"][1]["use_regex"] = true;
  expect_error(j, "GPT-2 regex");
  j = base;
  j["decoder"] = {{"type", "WordPiece"}};
  expect_error(j, "unsupported decoder");
  j = base;
  j["post_processor"] = {{"type", "TemplateProcessing"}};
  expect_error(j, "unsupported post-processor TemplateProcessing");
  j = base;
  j["model"]["dropout"] = 0.1;
  expect_error(j, "dropout");
  j = base;
  j["model"]["continuing_subword_prefix"] = "##";
  expect_error(j, "continuing_subword_prefix");
}

TEST(Errors, BrokenVocabAndMerges) {
  auto base = mini_tokenizer_json({{"a", "b"}});
  auto j = base;
  j["model"]["vocab"].erase("z");
  expect_error(j, "no token for byte 122");
  j = base;
  j["model"]["merges"].push_back({"zz", "q"});
  expect_error(j, "names 'zz'");
  j = base;
  j["model"]["merges"].push_back("a b c");
  expect_error(j, "not two space-separated");
  j = base;
  j["model"]["merges"].push_back(42);
  expect_error(j, "neither a pair nor a string");
  j = base;
  j["model"]["vocab"]["extra"] = -3;
  expect_error(j, "out of range");
  j = base;
  j["model"]["vocab"]["\xCF\x80"] = 300;  // U+03C0 is not in the byte-level alphabet
  expect_error(j, "not byte-level text");
  j = base;
  j["model"]["vocab"]["xy"] = 256;  // the id of "ab"
  expect_error(j, "two vocab entries have id 256");
  j = base;
  j["model"]["vocab"]["far"] = 60000000;
  expect_error(j, "too sparse");
  j = base;
  j["added_tokens"].push_back({{"id", 300}});
  expect_error(j, "lacks its content");
  j = base;
  j["model"].erase("merges");
  expect_error(j, "merges is missing");
}

TEST(Errors, LegacyMergeStringsLoad) {
  auto j = mini_tokenizer_json({{"a", "b"}});
  j["model"]["merges"] = nlohmann::json::array({"a b"});
  EXPECT_EQ(Tokenizer::from_json_text(j.dump()).encode("ab"), (std::vector<int32_t>{256}));
}

TEST(Errors, BadIdsOnDecode) {
  Tokenizer t = Tokenizer::from_json_text(mini_tokenizer_json({{"a", "b"}}).dump());
  std::vector<int32_t> bad = {97, 257};
  EXPECT_THROW(t.decode(bad), taihri::Error);
  bad = {-1};
  EXPECT_THROW(t.decode(bad), taihri::Error);
}

}  // namespace
}  // namespace taihri::tok::test
