// Tokenizer speed: encode throughput on ~1 MiB of English and of mixed-script text (both made
// deterministically here), the latency of a typical TAIHRI prompt, decode, and blob loading.
// Targets (issue 3): >= 10 MB/s on one thread for both texts, < 20 us per prompt.
#include <benchmark/benchmark.h>

#include <random>
#include <string>
#include <vector>

#include "tokenizer/chat_template.h"
#include "tokenizer/tokenizer.h"
#include "tokenizer/unicode.h"

namespace {

using taihri::tok::Tokenizer;

const Tokenizer& bench_tokenizer() {
  static const Tokenizer t =
      Tokenizer::from_blob(Tokenizer::from_json_file(std::string(TAIHRI_SHARED_DIR) + "/tokenizer/tokenizer_taihri.json").to_blob());
  return t;
}

constexpr size_t kTextBytes = 1 << 20;

// Words from syllables, drawn with a skewed distribution, so common words repeat as in prose and
// a long tail of rarer ones keeps BPE busy.
std::string english_text() {
  const char* common[] = {"the", "of", "and", "to", "a", "in", "is", "that", "for", "it", "as", "was", "with", "be",
                          "by", "on", "not", "he", "this", "are", "or", "his", "from", "at", "which", "but", "have",
                          "an", "had", "they", "you", "were", "their", "one", "all", "we", "can", "her", "has", "there"};
  const char* syllables[] = {"con", "tra", "ver", "sion", "pre", "dict", "ment", "al", "ly", "ing", "ex", "pla",
                             "na", "tion", "ro", "bot", "joint", "wrist", "an", "gle", "struc", "ture", "mo", "del",
                             "ob", "ser", "va", "ble", "un", "der", "stand", "re", "port", "ed", "cal", "cu", "late"};
  std::mt19937 rng(7);
  std::string text;
  text.reserve(kTextBytes + 64);
  bool sentence_start = true;
  while (text.size() < kTextBytes) {
    std::string word;
    if (rng() % 10 < 6) {
      word = common[std::min<size_t>(rng() % 40, rng() % 40)];
    } else {
      int parts = 1 + int(rng() % 4);
      for (int p = 0; p < parts; ++p) word += syllables[rng() % 37];
    }
    if (sentence_start) word[0] = char(word[0] - 'a' + 'A');
    text += word;
    sentence_start = false;
    unsigned r = rng() % 100;
    if (r < 6) {
      text += ". ";
      sentence_start = true;
    } else if (r < 10) {
      text += ", ";
    } else if (r < 11) {
      text += ' ';
      text += std::to_string(rng() % 2000);
      text += ' ';
    } else if (r < 12) {
      text += "'s ";
    } else if (r < 13) {
      text += ".\n\n";
      sentence_start = true;
    } else {
      text += ' ';
    }
  }
  return text;
}

// Sentences in many scripts: Latin with accents, Cyrillic, Greek, Arabic, Hebrew, Devanagari
// (with its vowel signs), Chinese, Japanese kana, Korean, emoji, numbers and code. Words are
// drawn letter by letter from each script's common letters, so few of them repeat exactly.
std::string mixed_text() {
  using taihri::tok::unicode::append_utf8;
  struct Script {
    std::vector<char32_t> letters;
    bool spaces;  // words separated by spaces
    const char* end;
  };
  auto range = [](char32_t lo, char32_t hi) {
    std::vector<char32_t> v;
    for (char32_t c = lo; c <= hi; ++c) v.push_back(c);
    return v;
  };
  auto decode = [](std::string_view utf8) {
    std::vector<char32_t> v;
    for (size_t i = 0; i < utf8.size();) {
      auto c = taihri::tok::unicode::decode_valid(utf8.data() + i);
      v.push_back(c.cp);
      i += c.len;
    }
    return v;
  };
  std::vector<Script> scripts = {
      {decode("abcdefghijklmnopqrstuvwxyz\xC3\xA9\xC3\xA8\xC3\xA0\xC3\xBC\xC3\xB6\xC3\xB1\xC3\xA7"), true, ". "},
      {range(0x430, 0x44F), true, ". "},
      {range(0x3B1, 0x3C9), true, ". "},
      {range(0x627, 0x64A), true, ". "},
      {range(0x5D0, 0x5EA), true, ". "},
      {range(0x915, 0x94C), true, "\xE0\xA5\xA4 "},
      {decode("\xE7\x9A\x84\xE4\xB8\x80\xE6\x98\xAF\xE4\xB8\x8D\xE4\xBA\x86\xE4\xBA\xBA\xE6\x88\x91\xE5\x9C\xA8"
              "\xE6\x9C\x89\xE4\xBB\x96\xE8\xBF\x99\xE4\xB8\xAD\xE5\xA4\xA7\xE6\x9D\xA5\xE4\xB8\x8A\xE5\x9B\xBD"
              "\xE4\xB8\xAA\xE5\x88\xB0\xE8\xAF\xB4\xE4\xBB\xAC\xE4\xB8\xBA\xE5\xAD\x90\xE5\x92\x8C\xE4\xBD\xA0"
              "\xE5\x9C\xB0\xE5\x87\xBA\xE9\x81\x93\xE4\xB9\x9F\xE6\x97\xB6\xE5\xB9\xB4\xE5\xBE\x97\xE5\xB0\xB1"
              "\xE9\x82\xA3\xE8\xA6\x81\xE4\xB8\x8B\xE4\xBB\xA5\xE7\x94\x9F\xE4\xBC\x9A\xE8\x87\xAA\xE7\x9D\x80"
              "\xE5\x8E\xBB\xE4\xB9\x8B\xE8\xBF\x87\xE5\xAE\xB6\xE5\xAD\xA6\xE5\xAF\xB9\xE5\x8F\xAF\xE5\xA5\xB9"
              "\xE9\x87\x8C\xE5\x90\x8E\xE5\xB0\x8F\xE4\xB9\x88\xE5\xBF\x83\xE5\xA4\x9A\xE5\xA4\xA9\xE8\x80\x8C"
              "\xE6\x89\x8B\xE8\x85\x95\xE6\x9C\xBA\xE5\x99\xA8\xE5\xB7\xA6\xE5\x8F\xB3"),
       false, "\xE3\x80\x82"},
      {range(0x3041, 0x3093), false, "\xE3\x80\x82"},
      {range(0x30A1, 0x30F3), false, "\xE3\x80\x82"},
      {decode("\xEA\xB0\x80\xEB\x82\x98\xEB\x8B\xA4\xEB\x9D\xBC\xEB\xA7\x88\xEB\xB0\x94\xEC\x82\xAC\xEC\x95\x84"
              "\xEC\x9E\x90\xEC\xB0\xA8\xEC\xB9\xB4\xED\x83\x80\xED\x8C\x8C\xED\x95\x98\xEA\xB3\xA0\xEB\x85\xB8"
              "\xEB\x8F\x84\xEB\xA1\x9C\xEB\xAA\xA8\xEB\xB3\xB4\xEC\x86\x8C\xEC\x98\xA4\xEC\xA1\xB0\xEC\x9D\xB4"),
       true, ". "},
      {range(0x1F600, 0x1F64F), true, " "},
  };
  std::mt19937 rng(11);
  std::string text;
  text.reserve(kTextBytes + 256);
  while (text.size() < kTextBytes) {
    unsigned kind = rng() % (scripts.size() + 2);
    if (kind == scripts.size()) {
      text += "if (x[" + std::to_string(rng() % 64) + "] >= 0.5f) { y += " + std::to_string(rng() % 1000) + "; }\n";
      continue;
    }
    if (kind == scripts.size() + 1) {
      text += std::to_string(rng() % 100000) + ", " + std::to_string(rng() % 1000) + "." + std::to_string(rng() % 100) + "% ";
      continue;
    }
    const Script& script = scripts[kind];
    int words = 3 + int(rng() % 10);
    for (int w = 0; w < words; ++w) {
      int letters = 1 + int(rng() % (script.spaces ? 8 : 4));
      for (int l = 0; l < letters; ++l) append_utf8(text, script.letters[rng() % script.letters.size()]);
      if (script.spaces && w + 1 < words) text += ' ';
    }
    text += script.end;
  }
  return text;
}

void encode_benchmark(benchmark::State& state, const std::string& text) {
  const Tokenizer& tok = bench_tokenizer();
  size_t tokens = 0;
  for (auto _ : state) {
    std::vector<int32_t> ids = tok.encode(text);
    tokens = ids.size();
    benchmark::DoNotOptimize(ids.data());
  }
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(text.size()));
  state.counters["tokens"] = double(tokens);
}

void BM_EncodeEnglish1MiB(benchmark::State& state) {
  static const std::string text = english_text();
  encode_benchmark(state, text);
}
BENCHMARK(BM_EncodeEnglish1MiB)->Unit(benchmark::kMillisecond);

void BM_EncodeMixedScript1MiB(benchmark::State& state) {
  static const std::string text = mixed_text();
  encode_benchmark(state, text);
}
BENCHMARK(BM_EncodeMixedScript1MiB)->Unit(benchmark::kMillisecond);

std::vector<taihri::tok::ChatMessage> taihri_prompt() {
  using taihri::tok::ChatItem;
  using taihri::tok::ChatRole;
  // A 640x480 camera frame: (480 / 32) * (640 / 32) = 300 merged visual tokens.
  return {{ChatRole::System, {ChatItem::Text("You are a helpful assistant")}},
          {ChatRole::User,
           {ChatItem::Image(taihri::tok::image_pad_count(480, 640)),
            ChatItem::Text("Could you tell me the coordinates of right wrist and left wrist?")}}};
}

// The template text as rendered (one pad per image), encoded: the tokenizer's share of a prompt.
void BM_EncodeTaihriPrompt(benchmark::State& state) {
  const Tokenizer& tok = bench_tokenizer();
  const std::string text = taihri::tok::render_chat(taihri_prompt());
  for (auto _ : state) {
    std::vector<int32_t> ids = tok.encode(text);
    benchmark::DoNotOptimize(ids.data());
  }
}
BENCHMARK(BM_EncodeTaihriPrompt)->Unit(benchmark::kMicrosecond);

// Rendering, encoding and pad expansion together, as the runtime calls it.
void BM_BuildTaihriChatPrompt(benchmark::State& state) {
  const Tokenizer& tok = bench_tokenizer();
  const auto messages = taihri_prompt();
  for (auto _ : state) {
    taihri::tok::ChatPrompt prompt = taihri::tok::build_chat_prompt(tok, messages);
    benchmark::DoNotOptimize(prompt.ids.data());
  }
}
BENCHMARK(BM_BuildTaihriChatPrompt)->Unit(benchmark::kMicrosecond);

void BM_DecodeEnglish1MiB(benchmark::State& state) {
  const Tokenizer& tok = bench_tokenizer();
  static const std::string text = english_text();
  const std::vector<int32_t> ids = tok.encode(text);
  for (auto _ : state) {
    std::string out = tok.decode(ids);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetBytesProcessed(int64_t(state.iterations()) * int64_t(text.size()));
}
BENCHMARK(BM_DecodeEnglish1MiB)->Unit(benchmark::kMillisecond);

void BM_LoadTokenizerBlob(benchmark::State& state) {
  const std::vector<uint8_t> blob = bench_tokenizer().to_blob();
  for (auto _ : state) {
    Tokenizer t = Tokenizer::from_blob(blob);
    benchmark::DoNotOptimize(&t);
  }
  state.counters["blob_MiB"] = double(blob.size()) / (1 << 20);
}
BENCHMARK(BM_LoadTokenizerBlob)->Unit(benchmark::kMillisecond);

}  // namespace
