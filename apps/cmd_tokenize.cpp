// taihri tokenize: JSON lines in, JSON lines out, one output line per input line and in order.
//   {"text": "..."}  ->  {"ids": [...]}
//   {"ids": [...]}   ->  {"text": "..."}          with --decode
// A line that cannot be handled gets {"error": "..."} in its place, so one bad line never stops
// a batch. The tokenizer comes from a tokenizer.json or from the section of a .taihri file.
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "apps/command.h"
#include "apps/flags.h"
#include "runtime/taihri/json_io.h"
#include "runtime/model/model_file.h"
#include "taihri/error.h"
#include "tokenizer/tokenizer.h"

namespace {

using nlohmann::json;

taihri::tok::Tokenizer load_tokenizer(const std::string& path) {
  char magic[sizeof(taihri::kModelMagic)] = {};
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw taihri::Error("cannot open '" + path + "'");
    in.read(magic, sizeof(magic));
  }
  if (std::memcmp(magic, taihri::kModelMagic, sizeof(magic)) == 0) {
    taihri::ModelFile model = taihri::ModelFile::open(path);
    return taihri::tok::Tokenizer::from_blob(model.tokenizer_section());
  }
  return taihri::tok::Tokenizer::from_json_file(path);
}

json handle_line(const taihri::tok::Tokenizer& tokenizer, const std::string& line, bool decode, bool skip_special) {
  json in = json::parse(line);
  if (!in.is_object()) throw taihri::Error("expected a JSON object");
  if (!decode) {
    if (!in.contains("text") || !in["text"].is_string()) throw taihri::Error("expected {\"text\": \"...\"}");
    return {{"ids", tokenizer.encode(in["text"].get_ref<const std::string&>())}};
  }
  if (!in.contains("ids") || !in["ids"].is_array()) throw taihri::Error("expected {\"ids\": [...]}");
  std::vector<int32_t> ids;
  ids.reserve(in["ids"].size());
  for (const json& id : in["ids"]) {
    if (!id.is_number_integer() || id.get<int64_t>() < INT32_MIN || id.get<int64_t>() > INT32_MAX) {
      throw taihri::Error("ids must be integers, got " + id.dump());
    }
    ids.push_back(int32_t(id.get<int64_t>()));
  }
  return {{"text", tokenizer.decode(ids, skip_special)}};
}

const taihri::app::CommandSpec kTokenizeSpec{
    "--tokenizer <tokenizer.json|model.taihri> [--decode [--skip-special-tokens]]",
    {
        {"tokenizer", "FILE", "a tokenizer.json, or a .taihri model file (its embedded tokenizer)"},
        {"decode", "", "read {\"ids\": [...]} lines and write {\"text\": \"...\"} instead"},
        {"skip-special-tokens", "", "with --decode: leave special tokens out of the text"},
    },
    {},
    0,
    "Reads JSON lines on standard input ({\"text\": \"...\"}, or {\"ids\": [...]} with --decode) and writes one\n"
    "JSON line each at once ({\"ids\": [...]} or {\"text\": \"...\"}; {\"error\": \"...\"} for a bad line).\n"};

}  // namespace

TAIHRI_COMMAND(tokenize, kDeveloper, "JSON lines: {\"text\"} to {\"ids\"}, or {\"ids\"} to {\"text\"} with --decode", kTokenizeSpec) {
  if (flags.has("skip-special-tokens") && !flags.has("decode")) {
    throw taihri::Error("--skip-special-tokens only applies with --decode");
  }
  const taihri::tok::Tokenizer tokenizer = load_tokenizer(flags.require("tokenizer"));
  const bool decode = flags.has("decode"), skip_special = flags.has("skip-special-tokens");
  std::string line;
  while (std::getline(std::cin, line)) {
    json out;
    try {
      out = handle_line(tokenizer, line, decode, skip_special);
    } catch (const json::exception& e) {
      out = {{"error", "malformed JSON line (" + taihri::json_io::parser_detail(e) + ")"}};
    } catch (const taihri::Error& e) {
      out = {{"error", e.what()}};
    }
    std::string text = out.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
    std::fwrite(text.data(), 1, text.size(), stdout);
    // Each answer goes out at once, so another process can drive the command line by line.
    std::fflush(stdout);
  }
  return 0;
}
