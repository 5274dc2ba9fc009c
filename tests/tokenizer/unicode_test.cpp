// Unicode layer: the generated class tables against the source sets, NFC against HF's
// single-code-point results and known sequences, strict and lossy UTF-8.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "test_util.h"
#include "tokenizer/unicode.h"

namespace taihri::tok::test {
namespace {

std::string utf8(std::initializer_list<char32_t> cps) {
  std::string s;
  for (char32_t c : cps) unicode::append_utf8(s, c);
  return s;
}

const nlohmann::json& rust_classes() {
  static const nlohmann::json j = nlohmann::json::parse(read_file(shared_path("tokenizer/unicode_classes_rust.json")));
  return j;
}

TEST(Unicode, ClassTablesEqualTheRustSets) {
  const std::pair<const char*, uint8_t> classes[] = {
      {"\\s", unicode::kSpace}, {"\\p{L}", unicode::kLetter}, {"\\p{N}", unicode::kNumber}};
  for (const auto& [name, bit] : classes) {
    std::vector<bool> expected(0x110000, false);
    for (const auto& range : rust_classes()["classes"][name]["ranges"]) {
      for (uint32_t cp = range[0]; cp <= uint32_t(range[1]); ++cp) expected[cp] = true;
    }
    size_t mismatches = 0;
    for (char32_t cp = 0; cp < 0x110000; ++cp) {
      if (bool(unicode::flags(cp) & bit) != expected[cp] && ++mismatches < 5) ADD_FAILURE() << name << " U+" << std::hex << uint32_t(cp);
    }
    EXPECT_EQ(mismatches, 0u) << name;
  }
  // The two places where HF's engine differs from newer Unicode data.
  EXPECT_TRUE(unicode::flags(0x85) & unicode::kSpace);
  EXPECT_FALSE(unicode::flags(0xFEFF) & unicode::kSpace);
}

TEST(Unicode, NfcOfEverySingleCodePointMatchesHuggingFace) {
  std::vector<std::string> expected(0x110000);
  for (const auto& entry : rust_classes()["nfc_single_code_point"]["map"]) {
    std::string s;
    for (uint32_t cp : entry[1]) unicode::append_utf8(s, cp);
    expected[entry[0].get<uint32_t>()] = s;
  }
  size_t mismatches = 0;
  for (char32_t cp = 0; cp < 0x110000; ++cp) {
    if (cp >= 0xD800 && cp < 0xE000) continue;
    std::string in = utf8({cp});
    const std::string& want = expected[cp].empty() ? in : expected[cp];
    std::string got = unicode::is_nfc_quick(in) ? in : unicode::nfc(in);
    if (got != want && ++mismatches < 10) ADD_FAILURE() << "U+" << std::hex << uint32_t(cp);
  }
  EXPECT_EQ(mismatches, 0u);
}

TEST(Unicode, NfcSequences) {
  // Reordering then composition with the first mark that is not blocked.
  EXPECT_EQ(unicode::nfc(utf8({'e', 0x301, 0x323})), utf8({0x1EB9, 0x301}));
  EXPECT_EQ(unicode::nfc(utf8({'a', 0x323, 0x302})), utf8({0x1EAD}));
  // Hangul composes algorithmically: L V T and LV T.
  EXPECT_EQ(unicode::nfc(utf8({0x1100, 0x1161, 0x11A8})), utf8({0xAC01}));
  EXPECT_EQ(unicode::nfc(utf8({0xAC00, 0x11A8})), utf8({0xAC01}));
  // Composition exclusions stay decomposed.
  EXPECT_EQ(unicode::nfc(utf8({0x958})), utf8({0x915, 0x93C}));
  // A composite newer than HF's Unicode 9.0 data is left alone, as HF leaves it.
  EXPECT_EQ(unicode::nfc(utf8({0x11935, 0x11930})), utf8({0x11935, 0x11930}));
  // Only the stretches around unsafe code points change; the text between them is kept.
  EXPECT_EQ(unicode::nfc(utf8({'a', 'b', ' ', 'e', 0x301, ' ', 0x1100, 0x1161, 'x', 'q', 0x307, 0x323, '!', 0x958})),
            utf8({'a', 'b', ' ', 0xE9, ' ', 0xAC00, 'x', 'q', 0x323, 0x307, '!', 0x915, 0x93C}));
  // Marks with no starter before them.
  EXPECT_EQ(unicode::nfc(utf8({0x301, 'a'})), utf8({0x301, 'a'}));
  EXPECT_TRUE(unicode::is_nfc_quick("plain ascii"));
  EXPECT_TRUE(unicode::is_nfc_quick(utf8({0xE9, 0x4E2D, 0xAC01})));
  EXPECT_FALSE(unicode::is_nfc_quick(utf8({'e', 0x301})));
}

TEST(Unicode, StrictUtf8) {
  EXPECT_EQ(unicode::first_invalid_utf8("ok \xC3\xA9 \xF0\x9F\x98\x80"), std::string_view::npos);
  EXPECT_EQ(unicode::first_invalid_utf8("ab\xC3"), 2u);
  EXPECT_EQ(unicode::first_invalid_utf8("\xC1\x81"), 0u);          // overlong
  EXPECT_EQ(unicode::first_invalid_utf8("x\xE0\x80\xAF"), 1u);      // overlong
  EXPECT_EQ(unicode::first_invalid_utf8("xy\xED\xBF\xBF"), 2u);     // surrogate
  EXPECT_EQ(unicode::first_invalid_utf8("\xF4\x90\x80\x80"), 0u);   // above U+10FFFF
  EXPECT_EQ(unicode::first_invalid_utf8("\xF5\x80\x80\x80"), 0u);
}

TEST(Unicode, LossyReplacesMaximalSubparts) {
  // The example of the Unicode standard (section 3.9, U+FFFD substitution of maximal subparts).
  std::string out;
  unicode::append_lossy_utf8(out, "\x61\xF1\x80\x80\xE1\x80\xC2\x62\x80\x63\x80\xBF\x64");
  EXPECT_EQ(out, "a\xEF\xBF\xBD\xEF\xBF\xBD\xEF\xBF\xBD" "b\xEF\xBF\xBD" "c\xEF\xBF\xBD\xEF\xBF\xBD" "d");
  out.clear();
  unicode::append_lossy_utf8(out, "\xED\xA0\x80z\xF0\x9F\x98");
  EXPECT_EQ(out, "\xEF\xBF\xBD\xEF\xBF\xBD\xEF\xBF\xBDz\xEF\xBF\xBD");
}

}  // namespace
}  // namespace taihri::tok::test
