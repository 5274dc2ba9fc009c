// Every golden case of ../shared/tokenizer (ids from HF tokenizers 0.23.2) must encode to exactly
// its ids and decode back, with each tokenizer file layout and after a blob round trip.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>

#include "test_util.h"

namespace taihri::tok::test {
namespace {

struct GoldenCase {
  std::string id, text;
  std::vector<int32_t> ids;
  std::string decoded, decoded_skip_special;
};

std::vector<GoldenCase> load_cases(const std::string& file) {
  std::vector<GoldenCase> cases;
  std::istringstream lines(read_file(shared_path("tokenizer/" + file)));
  std::string line;
  while (std::getline(lines, line)) {
    if (line.empty()) continue;
    auto j = nlohmann::json::parse(line);
    GoldenCase c;
    c.id = j["id"];
    c.text = j["text"];
    c.ids = j["ids"].get<std::vector<int32_t>>();
    c.decoded = j.value("decoded", c.text);
    c.decoded_skip_special = j.value("decoded_skip_special", c.decoded);
    cases.push_back(std::move(c));
  }
  return cases;
}

void check_all(const Tokenizer& tok, const std::vector<GoldenCase>& cases) {
  ASSERT_GT(cases.size(), 100u);
  int failures = 0;
  for (const GoldenCase& c : cases) {
    std::vector<int32_t> ids = tok.encode(c.text);
    EXPECT_EQ(ids, c.ids) << c.id << " " << nlohmann::json(c.text).dump();
    EXPECT_EQ(tok.decode(c.ids), c.decoded) << c.id;
    EXPECT_EQ(tok.decode(c.ids, true), c.decoded_skip_special) << c.id;
    if (ids != c.ids && ++failures > 20) FAIL() << "too many failures";
  }
}

TEST(Golden, PublicCasesWithTokenizerJson) { check_all(qwen3(), load_cases("public_cases.jsonl")); }

TEST(Golden, PublicCasesWithLegacyMerges) { check_all(qwen3_legacy(), load_cases("public_cases.jsonl")); }

TEST(Golden, TaihriCasesWithTaihriTokenizer) { check_all(taihri(), load_cases("taihri_public_cases.jsonl")); }

TEST(Golden, BlobRoundTripKeepsEveryCase) {
  Tokenizer from_blob = Tokenizer::from_blob(taihri().to_blob());
  check_all(from_blob, load_cases("taihri_public_cases.jsonl"));
  check_all(Tokenizer::from_blob(qwen3().to_blob()), load_cases("public_cases.jsonl"));
}

TEST(Golden, LayoutsLoadTheSameModel) { EXPECT_EQ(qwen3().to_blob(), qwen3_legacy().to_blob()); }

}  // namespace
}  // namespace taihri::tok::test
