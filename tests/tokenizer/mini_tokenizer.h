// A small byte-level BPE tokenizer.json built in memory: the 256 byte tokens (id = byte), the
// given merges (ids from 256 on) and added tokens. Tests edit the JSON to make broken files.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "tokenizer/byte_level.h"

namespace taihri::tok::test {

inline nlohmann::json mini_tokenizer_json(const std::vector<std::pair<std::string, std::string>>& merges) {
  using nlohmann::json;
  json vocab = json::object();
  for (int b = 0; b < 256; ++b) vocab[bytes_to_token_text(std::string(1, char(b)))] = b;
  json merge_list = json::array();
  int next = 256;
  for (const auto& [left, right] : merges) {
    std::string l = bytes_to_token_text(left), r = bytes_to_token_text(right);
    if (!vocab.contains(l + r)) vocab[l + r] = next++;
    merge_list.push_back(json::array({l, r}));
  }
  json split = {{"type", "Split"},
                {"pattern", {{"Regex",
                              "(?i:'s|'t|'re|'ve|'m|'ll|'d)|[^\\r\\n\\p{L}\\p{N}]?\\p{L}+|\\p{N}| ?[^\\s\\p{L}\\p{N}]+[\\r\\n]*|"
                              "\\s*[\\r\\n]+|\\s+(?!\\S)|\\s+"}}},
                {"behavior", "Isolated"},
                {"invert", false}};
  json byte_level = {{"type", "ByteLevel"}, {"add_prefix_space", false}, {"trim_offsets", false}, {"use_regex", false}};
  return {{"version", "1.0"},
          {"truncation", nullptr},
          {"padding", nullptr},
          {"added_tokens", json::array()},
          {"normalizer", {{"type", "NFC"}}},
          {"pre_tokenizer", {{"type", "Sequence"}, {"pretokenizers", json::array({split, byte_level})}}},
          {"post_processor", byte_level},
          {"decoder", byte_level},
          {"model", {{"type", "BPE"}, {"dropout", nullptr}, {"unk_token", nullptr}, {"continuing_subword_prefix", ""},
                     {"end_of_word_suffix", ""}, {"fuse_unk", false}, {"byte_fallback", false}, {"ignore_merges", false},
                     {"vocab", vocab}, {"merges", merge_list}}}};
}

}  // namespace taihri::tok::test
