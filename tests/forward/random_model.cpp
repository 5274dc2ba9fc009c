#include "random_model.h"

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "kernels/ops.h"
#include "runtime/model/tensor_table.h"
#include "weights_tools/model_writer.h"

namespace taihri::test {

ModelConfig tiny_config() {
  ModelConfig c;
  c.vision.depth = 3;
  c.vision.hidden_size = 32;
  c.vision.num_heads = 4;
  c.vision.intermediate_size = 48;
  c.vision.num_position_embeddings = 36;
  c.vision.out_hidden_size = 32;
  c.vision.deepstack_visual_indexes = {0, 2};
  c.text.hidden_size = 32;
  c.text.num_hidden_layers = 2;
  c.text.num_attention_heads = 4;
  c.text.num_key_value_heads = 2;
  c.text.head_dim = 8;
  c.text.intermediate_size = 40;
  c.text.vocab_size = 160;
  c.text.max_position_embeddings = 4096;
  c.text.mrope_section = {2, 1, 1};
  c.tokens.image_token_id = 150;
  c.tokens.video_token_id = 151;
  c.tokens.vision_start_token_id = 148;
  c.tokens.vision_end_token_id = 149;
  c.generation.eos_token_ids = {152};
  return c;
}

ModelFile random_model(const ModelConfig& config, uint32_t seed, DType dtype) {
  std::mt19937 rng(seed);
  ModelWriter writer = ModelWriter::to_memory();
  writer.begin(config, {});
  for (const TensorSpec& spec : expected_tensors(config)) {
    int64_t n = 1;
    for (int64_t d : spec.shape) n *= d;
    const int64_t fan_in = spec.shape.size() > 1 ? n / spec.shape[0] : 1;
    double mean = 0, sigma = 0.05;
    switch (spec.role) {
      case TensorRole::kLinear:
      case TensorRole::kPatchEmbed:
        sigma = 0.7 / std::sqrt(double(fan_in));
        break;
      case TensorRole::kEmbedding:
      case TensorRole::kLmHead:
        sigma = 0.5;
        break;
      case TensorRole::kPosEmbed:
        sigma = 0.3;
        break;
      case TensorRole::kNormWeight:
        mean = 1.0;
        sigma = 0.1;
        break;
      case TensorRole::kBias:
      case TensorRole::kNormBias:
        sigma = 0.05;
        break;
    }
    std::normal_distribution<float> dist(static_cast<float>(mean), static_cast<float>(sigma));
    std::vector<uint8_t> bytes;
    if (dtype == DType::BF16) {
      bytes.resize(size_t(2 * n));
      for (int64_t i = 0; i < n; ++i) {
        const uint16_t v = kernels::f32_to_bf16(dist(rng));
        std::memcpy(bytes.data() + 2 * i, &v, 2);
      }
    } else {
      bytes.resize(size_t(4 * n));
      for (int64_t i = 0; i < n; ++i) {
        const float v = dist(rng);
        std::memcpy(bytes.data() + 4 * i, &v, 4);
      }
    }
    writer.add_tensor(spec.name, dtype, spec.shape, bytes);
  }
  return ModelFile::from_bytes(writer.finish(), "<random model>");
}

}  // namespace taihri::test
