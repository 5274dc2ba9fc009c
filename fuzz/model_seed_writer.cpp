// Writes the seed corpus of model_file_fuzzer: a complete .taihri of the smallest shapes the
// config checks allow (a few KiB instead of the megabytes of a real model, so that mutations reach
// every section quickly), once in f32 and once in bf16, with the tests' 257-token tokenizer embedded.
// Usage: model_seed_writer OUT_DIR   (docs/fuzzing.md, "Seed corpora")
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "runtime/model/model_file.h"
#include "runtime/model/tensor_table.h"
#include "taihri/error.h"
#include "tokenizer/mini_tokenizer.h"
#include "tokenizer/tokenizer.h"
#include "weights_tools/model_writer.h"

namespace {

taihri::ModelConfig smallest_config() {
  taihri::ModelConfig c;
  c.vision.depth = 1;
  c.vision.hidden_size = 8;
  c.vision.num_heads = 2;
  c.vision.intermediate_size = 8;
  c.vision.patch_size = 2;
  c.vision.num_position_embeddings = 4;
  c.vision.out_hidden_size = 8;
  c.vision.deepstack_visual_indexes = {0};
  c.preprocess.patch_size = 2;
  c.text.hidden_size = 8;
  c.text.num_hidden_layers = 1;
  c.text.num_attention_heads = 2;
  c.text.num_key_value_heads = 1;
  c.text.head_dim = 4;
  c.text.intermediate_size = 8;
  c.text.vocab_size = 260;
  c.text.max_position_embeddings = 256;
  c.text.mrope_section = {1, 1, 0};
  c.tokens.image_token_id = 256;
  c.tokens.video_token_id = 257;
  c.tokens.vision_start_token_id = 258;
  c.tokens.vision_end_token_id = 259;
  c.generation.eos_token_ids = {259};
  return c;
}

// The tests' small tokenizer: the 256 byte tokens and one merge.
std::vector<uint8_t> byte_tokenizer_blob() {
  return taihri::tok::Tokenizer::from_json_text(taihri::tok::test::mini_tokenizer_json({{"a", "b"}}).dump()).to_blob();
}

void write_seed(const std::string& path, taihri::DType dtype) {
  const taihri::ModelConfig config = smallest_config();
  taihri::ModelWriter writer = taihri::ModelWriter::to_memory();
  writer.begin(config, byte_tokenizer_blob());
  for (const taihri::TensorSpec& spec : taihri::expected_tensors(config)) {
    const uint64_t size = taihri::tensor_expected_bytes(dtype, 0, 0, spec.shape);
    // Small non-zero values, so a norm weight of 0 does not hide a wrong read.
    std::vector<uint8_t> bytes(size, 0x3c);
    writer.add_tensor(spec.name, dtype, spec.shape, bytes);
  }
  const auto file = writer.finish();
  taihri::ModelFile::from_bytes(file);  // the seed must itself pass every check
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(file->data()), std::streamsize(file->size()));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: model_seed_writer OUT_DIR\n");
    return 2;
  }
  try {
    write_seed(std::string(argv[1]) + "/smallest-f32.taihri", taihri::DType::F32);
    write_seed(std::string(argv[1]) + "/smallest-bf16.taihri", taihri::DType::BF16);
  } catch (const taihri::Error& e) {
    std::fprintf(stderr, "model_seed_writer: %s\n", e.what());
    return 1;
  }
  return 0;
}
