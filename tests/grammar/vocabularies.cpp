#include "vocabularies.h"

#include <map>
#include <mutex>

#include "oracle.h"
#include "tokenizer/tokenizer.h"

namespace taihri::grammar::test {

const char* kind_name(Kind kind) {
  return kind == Kind::kStock ? "stock" : kind == Kind::kTaihri ? "taihri" : "rex";
}

namespace {

std::string shared(const std::string& relative) { return std::string(TAIHRI_SHARED_DIR) + "/" + relative; }

Vocabulary load(Kind kind) {
  if (kind == Kind::kTaihri) {
    return vocabulary_from_tokenizer(
        tok::Tokenizer::from_json_file(shared("tokenizer/tokenizer_taihri.json")), kTaihriLogits);
  }
  Vocabulary v = vocabulary_from_tokenizer(
      tok::Tokenizer::from_json_file(shared("tokenizer/tokenizer.json")), kQwenLogits);
  if (kind == Kind::kRex) {
    // Rex-Omni reuses the last 1,000 ordinary ids for the bins: <0> = 150643 ... <999> = 151642.
    for (int n = 0; n < 1000; ++n) {
      v.bytes[size_t(150643 + n)] = wrapped("<", std::to_string(n), ">");
      v.kinds[size_t(150643 + n)] = TokenKind::kAdded;
    }
  }
  return v;
}

struct Loaded {
  Vocabulary vocabulary;
  std::shared_ptr<const Grammar> grammar;
};

const Loaded& loaded(Kind kind) {
  static std::mutex mutex;
  static std::map<Kind, Loaded> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(kind);
  if (it == cache.end()) {
    Loaded l;
    l.vocabulary = load(kind);
    l.grammar = Grammar::compile(l.vocabulary);
    it = cache.emplace(kind, std::move(l)).first;
  }
  return it->second;
}

}  // namespace

const Vocabulary& vocabulary(Kind kind) { return loaded(kind).vocabulary; }
const std::shared_ptr<const Grammar>& grammar(Kind kind) { return loaded(kind).grammar; }

Vocabulary tiny_vocabulary(Kind kind) {
  Vocabulary v;
  const auto add = [&](const std::string& bytes, TokenKind k) {
    v.bytes.push_back(bytes);
    v.kinds.push_back(k);
  };
  for (int c = 32; c < 127; ++c) add(std::string(1, char(c)), TokenKind::kOrdinary);
  const bool spelled_bins = kind == Kind::kStock;
  for (const char* t : {"<|", " <|", " <", ">,", "><", "|>", "|> <", "left", "right", "_sh",
                        "oulder", "_hip", "kpt", "2d", "3d", "_start", "_end", "|> <|",
                        "pt2d_end|> <|kpt3d", "pel", "vis", "head", "neck", "_wr", "ist", "_el",
                        "bow", "spine", "kn", "ankle", "foot", "collar", ", <", "> <|k",
                        "end|><", "3d_end|>", "|><", "_start|> <|", "> "}) {
    add(t, TokenKind::kOrdinary);
  }
  if (spelled_bins) {
    // Multi-digit tokens and tokens that finish one bin and start the next.
    for (const char* t : {"12", "99", "0>", "9>, <1", "5><"}) add(t, TokenKind::kOrdinary);
  }
  add("", TokenKind::kUndefined);
  add("<|im_end|>", TokenKind::kSpecial);
  add("<|endoftext|>", TokenKind::kSpecial);
  add("<think>", TokenKind::kAdded);
  add("<|box_start|>", TokenKind::kSpecial);
  add("<|box_end|>", TokenKind::kSpecial);
  if (kind == Kind::kTaihri) {
    for (const char* t : {"<|kpt2d_start|>", "<|kpt2d_end|>", "<|kpt3d_start|>", "<|kpt3d_end|>"}) {
      add(t, TokenKind::kSpecial);
    }
    for (std::string_view name : kJointNames) add(wrapped("<|", name, "|>"), TokenKind::kAdded);
  }
  if (!spelled_bins) {
    for (int n = 0; n < 1000; ++n) add(wrapped("<", std::to_string(n), ">"), TokenKind::kAdded);
  }
  v.logits_width = int32_t(v.bytes.size()) + 7;
  // Greedy longest match over the ordinary tokens: the tiny vocabularies' canonical spelling.
  std::vector<std::pair<std::string, int32_t>> ordinary;
  for (size_t id = 0; id < v.bytes.size(); ++id) {
    if (v.kinds[id] == TokenKind::kOrdinary) ordinary.emplace_back(v.bytes[id], int32_t(id));
  }
  v.encode = [ordinary](std::string_view text) {
    std::vector<int32_t> ids;
    size_t at = 0;
    while (at < text.size()) {
      size_t best_length = 0;
      int32_t best = -1;
      for (const auto& [bytes, id] : ordinary) {
        if (bytes.size() > best_length && text.substr(at, bytes.size()) == bytes) {
          best_length = bytes.size();
          best = id;
        }
      }
      ids.push_back(best);
      at += best_length;
    }
    return ids;
  };
  return v;
}

}  // namespace taihri::grammar::test
