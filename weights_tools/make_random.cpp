#include "weights_tools/make_random.h"

#include <chrono>
#include <cmath>
#include <cstring>
#include <vector>

#include "kernels/matmul.h"
#include "kernels/ops.h"
#include "runtime/model/tensor_table.h"
#include "taihri/error.h"
#include "tokenizer/tokenizer.h"
#include "weights_tools/model_writer.h"
#include "weights_tools/presets.h"
#include "weights_tools/storage_policy.h"

namespace taihri {
namespace {

// splitmix64: fast, and deterministic across platforms.
struct Rng {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Approximately N(0, 1): the sum of four uniforms (Irwin-Hall), rescaled. Cheap enough for
  // billions of values; the tails are lighter than a Gaussian's, which does not matter for speed.
  float normal() {
    uint64_t r = next();
    float sum = 0;
    for (int i = 0; i < 4; ++i) sum += float((r >> (16 * i)) & 0xFFFF) * (1.0f / 65536.0f);
    return (sum - 2.0f) * 1.7320508f;
  }
};

struct Scale {
  float mean, std;
};

// Magnitudes of trained Qwen-style weights: Linear ~ N(0, 1/sqrt(fan_in)) shrunk, norms near 1.
Scale scale_for(const TensorSpec& s) {
  switch (s.role) {
    case TensorRole::kNormWeight: return {1.0f, 0.05f};
    case TensorRole::kNormBias:
    case TensorRole::kBias: return {0.0f, 0.02f};
    case TensorRole::kEmbedding:
    case TensorRole::kLmHead: return {0.0f, 0.02f};
    case TensorRole::kPosEmbed: return {0.0f, 0.1f};
    case TensorRole::kPatchEmbed:
    case TensorRole::kLinear: {
      int64_t fan_in = 1;
      for (size_t i = 1; i < s.shape.size(); ++i) fan_in *= s.shape[i];
      return {0.0f, 0.5f / std::sqrt(float(fan_in))};
    }
  }
  return {0.0f, 0.02f};
}

kernels::WeightFormat weight_format(DType dtype) {
  return dtype == DType::Q8_0 ? kernels::WeightFormat::Q8_0 : kernels::WeightFormat::Q4_0;
}

// A packed matrix, one group of 16 rows at a time: the rows16 groups are contiguous, so
// quantizing and packing each group alone writes the same bytes as packing the whole matrix.
void write_packed_random(ModelWriter& writer, const TensorSpec& s, DType dtype, Scale sc, Rng& rng) {
  const int64_t rows = s.shape[0];
  int64_t cols = 1;
  for (size_t i = 1; i < s.shape.size(); ++i) cols *= s.shape[i];
  std::vector<float> values(size_t(kernels::kGroupRows * cols));
  for (int64_t r0 = 0; r0 < rows; r0 += kernels::kGroupRows) {
    const int64_t m = std::min(kernels::kGroupRows, rows - r0);
    for (int64_t k = 0; k < m * cols; ++k) values[size_t(k)] = sc.mean + sc.std * rng.normal();
    const kernels::PackedWeight group =
        kernels::PackedWeight::quantize(weight_format(dtype), values.data(), m, cols);
    writer.write_tensor_bytes({group.data(), size_t(group.bytes())});
  }
}

}  // namespace

RandomModelSummary make_random_model(const std::string& out_path, const RandomModelOptions& options) {
  auto start = std::chrono::steady_clock::now();
  ModelConfig config = preset_config(options.preset);
  if (options.tokenizer.empty()) throw Error("make-random needs a tokenizer.json");
  tok::Tokenizer tokenizer = tok::Tokenizer::from_json_file(options.tokenizer);
  if (tokenizer.size() > config.text.vocab_size) config.text.vocab_size = tokenizer.size();
  std::vector<uint8_t> blob = tokenizer.to_blob();

  ModelWriter writer = ModelWriter::to_file(out_path);
  writer.begin(config, blob);
  RandomModelSummary summary;
  summary.vocab_size = config.text.vocab_size;
  std::vector<TensorSpec> specs = expected_tensors(config);
  Rng rng{options.seed * 0x2545F4914F6CDD1Dull + 1};
  constexpr int64_t kChunk = 1 << 20;  // values per piece
  std::vector<uint8_t> piece;
  for (size_t i = 0; i < specs.size(); ++i) {
    const TensorSpec& s = specs[i];
    const TensorStorage storage = storage_for(s, options.weights);
    const DType dtype = storage.dtype;
    Scale sc = scale_for(s);
    int64_t n = 1;
    for (int64_t d : s.shape) n *= d;
    writer.begin_tensor(s.name, dtype, s.shape, storage.layout, storage.layout_param);
    if (storage.packed()) {
      write_packed_random(writer, s, dtype, sc, rng);
      writer.end_tensor();
      summary.bytes += tensor_expected_bytes(dtype, storage.layout, storage.layout_param, s.shape);
      if (options.progress) options.progress(i + 1, specs.size());
      continue;
    }
    size_t esize = dtype_element_size(dtype);
    for (int64_t done = 0; done < n; done += kChunk) {
      int64_t m = std::min(kChunk, n - done);
      piece.resize(size_t(m) * esize);
      for (int64_t k = 0; k < m; ++k) {
        float v = sc.mean + sc.std * rng.normal();
        if (dtype == DType::F32) {
          std::memcpy(piece.data() + 4 * k, &v, 4);
        } else {
          uint16_t h = kernels::f32_to_bf16(v);
          std::memcpy(piece.data() + 2 * k, &h, 2);
        }
      }
      writer.write_tensor_bytes(piece);
    }
    writer.end_tensor();
    summary.bytes += uint64_t(n) * esize;
    if (options.progress) options.progress(i + 1, specs.size());
  }
  writer.finish();
  summary.tensors = specs.size();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace taihri
