// Loading a Hugging Face tokenizer.json. Only the Qwen2/Qwen3 byte-level BPE layout is
// accepted; anything else is refused by name rather than tokenized differently from HF.
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <unordered_map>

#include "taihri/error.h"
#include "tokenizer/byte_level.h"
#include "tokenizer/model.h"
#include "tokenizer/tokenizer.h"
#include "tokenizer/unicode.h"

namespace taihri::tok {
namespace {

using nlohmann::json;

constexpr std::string_view kQwen2SplitRegex =
    "(?i:'s|'t|'re|'ve|'m|'ll|'d)|[^\\r\\n\\p{L}\\p{N}]?\\p{L}+|\\p{N}| ?[^\\s\\p{L}\\p{N}]+[\\r\\n]*|"
    "\\s*[\\r\\n]+|\\s+(?!\\S)|\\s+";
constexpr int32_t kMaxId = 1 << 26;

class JsonLoader {
 public:
  explicit JsonLoader(std::string label) : label_(std::move(label)) {}

  [[noreturn]] void fail(const std::string& what) const { throw Error("tokenizer " + label_ + ": " + what); }

  std::string type_of(const json& j, const char* where) const {
    if (!j.is_object() || !j.contains("type") || !j["type"].is_string()) fail(std::string(where) + " has no type");
    return j["type"].get<std::string>();
  }

  bool flag(const json& j, const char* key, bool fallback) const {
    if (!j.contains(key) || j[key].is_null()) return fallback;
    if (!j[key].is_boolean()) fail(std::string("field ") + key + " is not a boolean");
    return j[key].get<bool>();
  }

  void check_normalizer(const json& j, Tokenizer::Model& m) const {
    if (j.is_null()) return;
    std::string type = type_of(j, "normalizer");
    if (type == "NFC") {
      m.nfc = true;
      return;
    }
    if (type == "Sequence" && j.contains("normalizers") && j["normalizers"].is_array()) {
      for (const json& n : j["normalizers"]) {
        if (type_of(n, "normalizer") != "NFC") fail("unsupported normalizer " + type_of(n, "normalizer"));
        m.nfc = true;
      }
      return;
    }
    fail("unsupported normalizer " + type + " (only NFC or none)");
  }


  void check_pre_tokenizer(const json& j) const {
    const char* expected = "pre-tokenizer must be Sequence[Split(Qwen2 regex, Isolated), ByteLevel(use_regex=false)]";
    if (j.is_null() || type_of(j, "pre-tokenizer") != "Sequence" || !j.contains("pretokenizers") ||
        !j["pretokenizers"].is_array() || j["pretokenizers"].size() != 2) {
      fail(std::string("unsupported ") + expected);
    }
    const json& split = j["pretokenizers"][0];
    if (type_of(split, "pre-tokenizer") != "Split") fail(std::string("unsupported ") + expected);
    const json& pattern = split.value("pattern", json());
    if (!pattern.is_object() || !pattern.contains("Regex") || !pattern["Regex"].is_string() ||
        pattern["Regex"].get<std::string>() != kQwen2SplitRegex) {
      fail("unsupported pre-tokenizer split pattern (only the Qwen2 regex)");
    }
    if (split.value("behavior", std::string()) != "Isolated" || flag(split, "invert", false)) {
      fail("unsupported pre-tokenizer split behavior (only Isolated, not inverted)");
    }
    const json& byte_level = j["pretokenizers"][1];
    if (type_of(byte_level, "pre-tokenizer") != "ByteLevel") fail(std::string("unsupported ") + expected);
    if (flag(byte_level, "add_prefix_space", false)) fail("pre-tokenizer ByteLevel with add_prefix_space is unsupported");
    if (flag(byte_level, "use_regex", true)) {
      fail("pre-tokenizer ByteLevel with its own GPT-2 regex is unsupported (only the Qwen2 split)");
    }
  }

  void check_decoder_and_post(const json& root) const {
    const json& decoder = root.value("decoder", json());
    if (decoder.is_null() || type_of(decoder, "decoder") != "ByteLevel") fail("unsupported decoder (only ByteLevel)");
    const json& post = root.value("post_processor", json());
    if (!post.is_null() && type_of(post, "post-processor") != "ByteLevel") {
      fail("unsupported post-processor " + type_of(post, "post-processor") + " (only ByteLevel or none)");
    }
    if (!root.value("truncation", json()).is_null()) fail("truncation settings are unsupported");
  }

  void load_model(const json& model, Tokenizer::Model& m) {
    if (type_of(model, "model") != "BPE") fail("unsupported model type " + type_of(model, "model") + " (only BPE)");
    if (model.contains("dropout") && !model["dropout"].is_null() &&
        !(model["dropout"].is_number() && model["dropout"].get<double>() == 0.0)) {
      fail("BPE dropout is unsupported");
    }
    for (const char* key : {"continuing_subword_prefix", "end_of_word_suffix"}) {
      if (model.contains(key) && !model[key].is_null() &&
          !(model[key].is_string() && model[key].get<std::string>().empty())) {
        fail(std::string("BPE ") + key + " is unsupported");
      }
    }
    m.ignore_merges = flag(model, "ignore_merges", false);

    const json& vocab = model.value("vocab", json());
    if (!vocab.is_object() || vocab.empty()) fail("model.vocab is missing or empty");
    std::vector<std::pair<int32_t, std::string>> entries;
    entries.reserve(vocab.size());
    int32_t max_id = -1;
    for (auto it = vocab.begin(); it != vocab.end(); ++it) {
      if (!it.value().is_number_integer()) fail("vocab entry " + it.key() + " has no integer id");
      int64_t id = it.value().get<int64_t>();
      if (id < 0 || id >= kMaxId) fail("vocab id " + std::to_string(id) + " out of range");
      auto bytes = token_text_to_bytes(it.key());
      if (!bytes || bytes->empty()) fail("vocab entry '" + it.key() + "' is not byte-level text");
      entries.emplace_back(int32_t(id), std::move(*bytes));
      max_id = std::max(max_id, int32_t(id));
    }
    // Ids may have holes, but not so many that a small file makes us allocate without bound.
    if (size_t(max_id) >= 4 * entries.size() + 1024) fail("vocab ids are too sparse (max id " + std::to_string(max_id) + ")");
    std::vector<const std::string*> by_id(size_t(max_id) + 1, nullptr);
    for (const auto& [id, bytes] : entries) {
      if (by_id[size_t(id)]) fail("two vocab entries have id " + std::to_string(id));
      by_id[size_t(id)] = &bytes;
    }
    m.vocab_offsets.assign(1, 0);
    for (const std::string* bytes : by_id) {
      if (bytes) m.vocab_pool += *bytes;
      m.vocab_offsets.push_back(uint32_t(m.vocab_pool.size()));
    }
    vocab_entries_ = int32_t(entries.size());
    // Merges and added tokens need the bytes -> id index before finish_model builds its own.
    BytesIndex& index = index_;
    if (int32_t dup = index.build(m.vocab_offsets, m.vocab_pool); dup >= 0) {
      fail("vocab id " + std::to_string(dup) + " repeats the text of another entry");
    }
    auto id_of = [&](const std::string& text, size_t rank) {
      auto bytes = token_text_to_bytes(text);
      int32_t id = bytes ? index.find(*bytes, m.vocab_offsets, m.vocab_pool) : -1;
      if (id < 0) fail("merge " + std::to_string(rank) + " names '" + text + "', which is not in the vocab");
      return id;
    };

    const json& merges = model.value("merges", json());
    if (!merges.is_array()) fail("model.merges is missing");
    m.merges.reserve(merges.size());
    for (size_t rank = 0; rank < merges.size(); ++rank) {
      const json& entry = merges[rank];
      std::string left, right;
      if (entry.is_string()) {
        // The older layout: "left right"; byte-level text has no literal space.
        const std::string& s = entry.get_ref<const std::string&>();
        size_t space = s.find(' ');
        if (space == std::string::npos || s.find(' ', space + 1) != std::string::npos) {
          fail("merge " + std::to_string(rank) + " is not two space-separated tokens");
        }
        left = s.substr(0, space);
        right = s.substr(space + 1);
      } else if (entry.is_array() && entry.size() == 2 && entry[0].is_string() && entry[1].is_string()) {
        left = entry[0].get<std::string>();
        right = entry[1].get<std::string>();
      } else {
        fail("merge " + std::to_string(rank) + " is neither a pair nor a string");
      }
      int32_t l = id_of(left, rank), r = id_of(right, rank);
      int32_t merged = id_of(left + right, rank);
      m.merges.push_back({l, r, merged});
    }
  }

  // HF re-derives added-token ids instead of trusting the file's (it only warns when they
  // differ), and the model was trained with HF's ids, so they are derived the same way here: a
  // content seen before keeps its id (later flags win), a content that is a vocab entry's text
  // takes that id, anything else gets the next id after the vocab and the added tokens so far.
  // Normalized tokens are stored, matched and decoded in their normalized form, as HF does.
  void load_added(const json& added, Tokenizer::Model& m) const {
    if (added.is_null()) return;
    if (!added.is_array()) fail("added_tokens is not an array");
    std::unordered_map<std::string, size_t> by_content;
    int32_t max_added = -1;
    for (const json& a : added) {
      if (!a.is_object() || !a.contains("content") || !a["content"].is_string()) {
        fail("an added token lacks its content");
      }
      AddedToken t;
      t.content = a["content"].get<std::string>();
      t.special = flag(a, "special", false);
      t.lstrip = flag(a, "lstrip", false);
      t.rstrip = flag(a, "rstrip", false);
      t.single_word = flag(a, "single_word", false);
      t.normalized = flag(a, "normalized", !t.special);
      if (unicode::first_invalid_utf8(t.content) != std::string_view::npos) fail("an added token is not valid UTF-8");
      if (t.normalized && m.nfc) t.content = unicode::nfc(t.content);
      if (t.content.empty()) continue;
      if (auto it = by_content.find(t.content); it != by_content.end()) {
        t.id = m.added[it->second].id;
        m.added[it->second] = std::move(t);
        continue;
      }
      auto bytes = token_text_to_bytes(t.content);
      int32_t vocab_id = bytes ? index_.find(*bytes, m.vocab_offsets, m.vocab_pool) : -1;
      if (vocab_id >= 0) {
        t.id = vocab_id;
      } else {
        t.id = max_added >= vocab_entries_ ? max_added + 1 : vocab_entries_;
      }
      if (t.id >= kMaxId) fail("too many added tokens");
      max_added = std::max(max_added, t.id);
      by_content.emplace(t.content, m.added.size());
      m.added.push_back(std::move(t));
    }
  }

 private:
  std::string label_;
  BytesIndex index_;
  int32_t vocab_entries_ = 0;
};

}  // namespace

Tokenizer Tokenizer::from_json_text(std::string_view text, const std::string& label) {
  JsonLoader loader(label);
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {
    loader.fail(std::string("not valid JSON: ") + e.what());
  }
  if (!root.is_object() || !root.contains("model")) loader.fail("not a tokenizer.json (no model)");
  auto model = std::make_unique<Model>();
  try {
    loader.check_normalizer(root.value("normalizer", json()), *model);
    loader.check_pre_tokenizer(root.value("pre_tokenizer", json()));
    loader.check_decoder_and_post(root);
    loader.load_model(root["model"], *model);
    loader.load_added(root.value("added_tokens", json()), *model);
  } catch (const json::exception& e) {
    loader.fail(std::string("malformed field: ") + e.what());
  }
  return Tokenizer(finish_model(std::move(model), label));
}

Tokenizer Tokenizer::from_json_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("tokenizer " + path + ": cannot open file");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw Error("tokenizer " + path + ": read error");
  return from_json_text(buffer.str(), path);
}

}  // namespace taihri::tok
