#include "test_util.h"

#include <fstream>
#include <sstream>
#include <stdexcept>

namespace taihri::tok::test {

const Tokenizer& qwen3() {
  static const Tokenizer t = Tokenizer::from_json_file(shared_path("tokenizer/tokenizer.json"));
  return t;
}

const Tokenizer& qwen3_legacy() {
  static const Tokenizer t = Tokenizer::from_json_file(shared_path("tokenizer/tokenizer_legacy_merges.json"));
  return t;
}

const Tokenizer& taihri() {
  static const Tokenizer t = Tokenizer::from_json_file(shared_path("tokenizer/tokenizer_taihri.json"));
  return t;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace taihri::tok::test
