// The hand-written Qwen2 split scanner on its edge cases: contractions (with Unicode case
// folding), the optional prefix of letter runs, digits one by one, punctuation runs with their
// newlines, and the three whitespace alternatives. Pieces and ids are HF tokenizers 0.23.2's
// pre-tokenizer and encode output for the same strings.
#include <gtest/gtest.h>

#include "taihri/error.h"
#include "test_util.h"
#include "tokenizer/pretokenize.h"

namespace taihri::tok::test {
namespace {

std::vector<std::string> split(std::string_view text) {
  std::vector<std::string> pieces;
  for (size_t pos = 0; pos < text.size();) {
    size_t end = qwen2_piece_end(text, pos);
    EXPECT_GT(end, pos);
    pieces.emplace_back(text.substr(pos, end - pos));
    pos = end;
  }
  return pieces;
}

struct SplitCase {
  const char* text;
  std::vector<std::string> pieces;
  std::vector<int32_t> ids;
};

TEST(Scanner, MatchesHuggingFaceSplits) {
  const SplitCase cases[] = {
      {"it's", {"it", "'s"}, {275, 594}},
      {"IT'S", {"IT", "'S"}, {952, 13272}},
      {"we'RE", {"we", "'RE"}, {896, 94153}},
      {"'ll've", {"'ll", "'ve"}, {3278, 3003}},
      {"'\xC5\xBFx", {"'\xC5\xBF", "x"}, {6, 144815, 87}},
      {"x'", {"x", "'"}, {87, 6}},
      {"'", {"'"}, {6}},
      {"''s", {"''", "s"}, {4605, 82}},
      {"don't", {"don", "'t"}, {15007, 944}},
      {"'Ll", {"'Ll"}, {91426, 75}},
      {"'x", {"'x"}, {6, 87}},
      {"'\xC5\xBF", {"'\xC5\xBF"}, {6, 144815}},
      {"!a", {"!a"}, {0, 64}},
      {" a", {" a"}, {264}},
      {"\ta", {"\ta"}, {11323}},
      {"\na", {"\n", "a"}, {198, 64}},
      {"1a", {"1", "a"}, {16, 64}},
      {"\xCC\x81""a", {"\xCC\x81""a"}, {53839, 64}},
      {"\xC2\xA0""a", {"\xC2\xA0""a"}, {4102, 64}},
      {"\xC2\x85""a", {"\xC2\x85""a"}, {126, 227, 64}},
      {"\xEF\xBB\xBF""a", {"\xEF\xBB\xBF""a"}, {3225, 64}},
      {"123", {"1", "2", "3"}, {16, 17, 18}},
      {"1.5", {"1", ".", "5"}, {16, 13, 20}},
      {"x1", {"x", "1"}, {87, 16}},
      {"\xD9\xA1\xD9\xA2\xD9\xA3", {"\xD9\xA1", "\xD9\xA2", "\xD9\xA3"}, {149, 94, 149, 95, 149, 96}},
      {"\xC2\xBD", {"\xC2\xBD"}, {26062}},
      {"\xE2\x85\xAB", {"\xE2\x85\xAB"}, {70467, 104}},
      {"\xC2\xB2", {"\xC2\xB2"}, {29456}},
      {"...", {"..."}, {1112}},
      {" ...", {" ..."}, {2503}},
      {"!!\n", {"!!\n"}, {50347}},
      {"?!\r\n\r\n", {"?!\r\n\r\n"}, {25984, 871}},
      {"a.\n\nb", {"a", ".\n\n", "b"}, {64, 382, 65}},
      {" (", {" ("}, {320}},
      {"  (", {" ", " ("}, {220, 320}},
      {"$$$ ", {"$$$", " "}, {74573, 220}},
      {"a , b", {"a", " ,", " b"}, {64, 1154, 293}},
      {" ", {" "}, {220}},
      {"  ", {"  "}, {256}},
      {"   a", {"  ", " a"}, {256, 264}},
      {"\t\t", {"\t\t"}, {298}},
      {" \n", {" \n"}, {715}},
      {"\n ", {"\n", " "}, {198, 220}},
      {"\n \n", {"\n \n"}, {26809}},
      {"a \n", {"a", " \n"}, {64, 715}},
      {"a  \n  b", {"a", "  \n", " ", " b"}, {64, 2303, 220, 293}},
      {"\r\n", {"\r\n"}, {319}},
      {" \r\n ", {" \r\n", " "}, {2529, 220}},
      {"\xE3\x80\x80\xE3\x80\x80x", {"\xE3\x80\x80", "\xE3\x80\x80x"}, {22441, 22441, 87}},
      {"\xC2\xA0\xC2\xA0x", {"\xC2\xA0", "\xC2\xA0x"}, {4102, 4102, 87}},
      {"x\xE2\x80\xA8y", {"x", "\xE2\x80\xA8y"}, {87, 378, 101, 88}},
      {"\xEF\xBB\xBF", {"\xEF\xBB\xBF"}, {3225}},
      {"\xC2\x85\xC2\x85x", {"\xC2\x85", "\xC2\x85x"}, {126, 227, 126, 227, 87}},
      {"a\x0B\x0C""b", {"a", "\x0B", "\x0C""b"}, {64, 199, 200, 65}},
      {"a   ", {"a", "   "}, {64, 262}},
      {"a \t", {"a", " \t"}, {64, 7018}},
      {"x \t\xC2\xA0y", {"x", " \t", "\xC2\xA0y"}, {87, 7018, 4102, 88}},
      {"\xE6\x97\xA5\xE6\x9C\xAC\xE8\xAA\x9E\xE3\x83\x86\xE3\x82\xAD\xE3\x82\xB9\xE3\x83\x88", {"\xE6\x97\xA5\xE6\x9C\xAC\xE8\xAA\x9E\xE3\x83\x86\xE3\x82\xAD\xE3\x82\xB9\xE3\x83\x88"}, {101059, 102819, 56833, 61803, 70534}},
      {"\xD0\x9F\xD1\x80\xD0\xB8\xD0\xB2\xD0\xB5\xD1\x82, \xD0\xBC\xD0\xB8\xD1\x80!", {"\xD0\x9F\xD1\x80\xD0\xB8\xD0\xB2\xD0\xB5\xD1\x82", ",", " \xD0\xBC\xD0\xB8\xD1\x80", "!"}, {53645, 26991, 8178, 11, 137144, 0}},
      {"\xD9\x85\xD8\xB1\xD8\xAD\xD8\xA8\xD8\xA7 \xD8\xA8\xD8\xA7\xD9\x84\xD8\xB9\xD8\xA7\xD9\x84\xD9\x85", {"\xD9\x85\xD8\xB1\xD8\xAD\xD8\xA8\xD8\xA7", " \xD8\xA8\xD8\xA7\xD9\x84\xD8\xB9\xD8\xA7\xD9\x84\xD9\x85"}, {124122, 29825, 124671, 124476, 129634}},
      {"\xF0\x9F\x99\x82\xF0\x9F\x99\x82 ok", {"\xF0\x9F\x99\x82\xF0\x9F\x99\x82", " ok"}, {145080, 145080, 5394}},
      {"a\xF0\x9F\x99\x82""b", {"a", "\xF0\x9F\x99\x82""b"}, {64, 145080, 65}},
      {"\xF0\x9F\x99\x82""a", {"\xF0\x9F\x99\x82""a"}, {145080, 64}},
      {"e\xCC\x81", {"e", "\xCC\x81"}, {963}},
      {"\xE1\x84\x80\xE1\x85\xA1\xE1\x86\xA8", {"\xE1\x84\x80\xE1\x85\xA1\xE1\x86\xA8"}, {126317}},
  };
  for (const SplitCase& c : cases) {
    EXPECT_EQ(split(c.text), c.pieces) << c.text;
    EXPECT_EQ(qwen3().encode(c.text), c.ids) << c.text;
  }
}

TEST(Scanner, EmptyTextHasNoTokens) { EXPECT_TRUE(qwen3().encode("").empty()); }

TEST(Scanner, LongRunsStayWhole) {
  std::string letters(5000, 'a'), digits(300, '7'), spaces(4000, ' ');
  EXPECT_EQ(split(letters).size(), 1u);
  EXPECT_EQ(split(digits).size(), 300u);
  EXPECT_EQ(split(spaces + "x"), (std::vector<std::string>{std::string(3999, ' '), " x"}));
  std::vector<int32_t> ids = qwen3().encode(letters);
  EXPECT_EQ(qwen3().decode(ids), letters);
}

TEST(Scanner, PiecesCoverMixedText) {
  const std::string text =
      "He said: \"it'S 3.14\"\r\n\t\xE4\xBD\xA0\xE5\xA5\xBD\xEF\xBC\x81  \xF0\x9F\x98\x80x \xC2\xA0\n\n \xE2\x80\xA8?";
  std::string joined;
  for (const std::string& p : split(text)) joined += p;
  EXPECT_EQ(joined, text);
  EXPECT_EQ(qwen3().decode(qwen3().encode(text)), text);
}

TEST(Scanner, InvalidUtf8IsRejected) {
  const char* bad[] = {"\xFF", "abc\xC3", "\xC0\xAF", "\xED\xA0\x80", "\xF4\x90\x80\x80", "a\x80z", "\xE2\x82"};
  for (const char* text : bad) {
    EXPECT_THROW(qwen3().encode(text), taihri::Error) << text;
  }
  try {
    qwen3().encode("ok\xFFok");
    FAIL();
  } catch (const taihri::Error& e) {
    EXPECT_NE(std::string(e.what()).find("not valid UTF-8 (byte 2)"), std::string::npos) << e.what();
  }
}

TEST(Scanner, NulAndControlBytesAreTokens) {
  std::string text("a\0b\x01", 4);
  std::vector<int32_t> ids = qwen3().encode(text);
  EXPECT_EQ(qwen3().decode(ids), text);
}

}  // namespace
}  // namespace taihri::tok::test
