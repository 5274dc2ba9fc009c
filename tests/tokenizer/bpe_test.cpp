// BPE merge order on a small hand-made vocab: lowest rank first, leftmost among equal pairs,
// merges that build on earlier ones, and ignore_merges.
#include <gtest/gtest.h>

#include <random>

#include "mini_tokenizer.h"
#include "test_util.h"
#include "tokenizer/bpe.h"
#include "tokenizer/tokenizer.h"

namespace taihri::tok::test {
namespace {

Tokenizer mini(const std::vector<std::pair<std::string, std::string>>& merges, bool ignore_merges = false) {
  auto j = mini_tokenizer_json(merges);
  j["model"]["ignore_merges"] = ignore_merges;
  return Tokenizer::from_json_text(j.dump());
}

TEST(Bpe, LowestRankWins) {
  // "abc": (b, c) ranks before (a, b), so it merges first and (a, b) never applies.
  Tokenizer t = mini({{"b", "c"}, {"a", "b"}});
  EXPECT_EQ(t.encode("abc"), (std::vector<int32_t>{'a', 256}));
  Tokenizer u = mini({{"a", "b"}, {"b", "c"}});
  EXPECT_EQ(u.encode("abc"), (std::vector<int32_t>{256, 'c'}));
}

TEST(Bpe, LeftmostOnEqualPairs) {
  Tokenizer t = mini({{"a", "a"}, {"aa", "aa"}});
  EXPECT_EQ(t.encode("aaa"), (std::vector<int32_t>{256, 'a'}));
  EXPECT_EQ(t.encode("aaaa"), (std::vector<int32_t>{257}));
  EXPECT_EQ(t.encode("aaaaa"), (std::vector<int32_t>{257, 'a'}));
}

TEST(Bpe, MergesBuildOnEachOther) {
  Tokenizer t = mini({{"h", "e"}, {"l", "l"}, {"he", "ll"}, {"hell", "o"}});
  EXPECT_EQ(t.encode("hello"), (std::vector<int32_t>{259}));
  EXPECT_EQ(t.encode("hellohello"), (std::vector<int32_t>{259, 259}));
  EXPECT_EQ(t.decode(t.encode("hello hell")), "hello hell");
}

TEST(Bpe, IgnoreMergesTakesWholeWords) {
  // "abc" is in the vocab, but merges alone reach only "ab" + "c"; ignore_merges uses the entry.
  auto j = mini_tokenizer_json({{"a", "b"}, {"b", "c"}, {"a", "bc"}});
  Tokenizer plain = Tokenizer::from_json_text(j.dump());
  EXPECT_EQ(plain.encode("abc"), (std::vector<int32_t>{256, 'c'}));
  j["model"]["ignore_merges"] = true;
  Tokenizer whole = Tokenizer::from_json_text(j.dump());
  EXPECT_EQ(whole.encode("abc"), (std::vector<int32_t>{258}));
  EXPECT_EQ(Tokenizer::from_blob(whole.to_blob()).encode("abc"), (std::vector<int32_t>{258}));
}

TEST(Bpe, ScanAndHeapLoopsAgree) {
  // Random merges over a 3-letter alphabet (ids 0..2), each merged symbol a new id; words of
  // every length through the point where encode switches from one loop to the other.
  std::mt19937 rng(99);
  std::array<int32_t, 256> byte_ids{};
  for (int b = 0; b < 256; ++b) byte_ids[size_t(b)] = b % 3;
  std::vector<Merge> merges;
  int32_t next = 3;
  for (int k = 0; k < 60; ++k) merges.push_back({int32_t(rng() % uint32_t(next)), int32_t(rng() % uint32_t(next)), next++});
  MergeTable table(merges, byte_ids);
  BpeScratch scratch;
  for (int round = 0; round < 500; ++round) {
    std::string word(1 + rng() % 80, 'x');
    for (char& c : word) c = char(rng() % 3);
    std::vector<int32_t> scan, heap;
    bpe_scan(word, byte_ids, table, scratch, scan);
    bpe_heap(word, byte_ids, table, scratch, heap);
    ASSERT_EQ(scan, heap) << "round " << round;
  }
}

TEST(Bpe, LongWordsRoundTrip) {
  // Words beyond the rescanning loop's length, in several scripts.
  for (const std::string& unit : {std::string("abc"), std::string("\xE4\xB8\xAD\xE6\x96\x87"), std::string("\xD0\xB4\xD0\xB0")}) {
    std::string word;
    while (word.size() < 200) word += unit;
    EXPECT_EQ(qwen3().decode(qwen3().encode(word)), word);
  }
}

}  // namespace
}  // namespace taihri::tok::test
