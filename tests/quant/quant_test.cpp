// The quantized path: the per-token row gather of packed matrices against the kernels' own
// unpacking, the conversion policy, and the accuracy of q8 / q4 conversions of the golden fixture
// (`taihri verify-fixture --weights q8|q4`).
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <vector>

#include "kernels/formats.h"
#include "kernels/matmul.h"
#include "kernels/ops.h"
#include "runtime/image/image.h"
#include "runtime/qwen3vl/text.h"
#include "runtime/fixture/verify_fixture.h"
#include "runtime/model/weights.h"
#include "taihri/error.h"
#include "tests/kernels/kernel_cases.h"
#include "weights_tools/convert.h"
#include "weights_tools/presets.h"
#include "weights_tools/storage_policy.h"

namespace taihri {
namespace {

const std::string kShared = TAIHRI_SHARED_DIR;
const std::string kFixture = kShared + "/fixtures/qwen3vl-tiny";
const std::string kTokenizer = kShared + "/tokenizer/tokenizer.json";

RgbImage load_image(const std::string& path) {
  return from_cv_mat(cv::imread(path, cv::IMREAD_UNCHANGED));
}

class PackedRow : public ::testing::TestWithParam<kernels::WeightFormat> {};

// N and K ragged against the 16-row groups and the 32-wide blocks.
TEST_P(PackedRow, MatchesUnpackedRows) {
  const kernels::WeightFormat format = GetParam();
  const int64_t N = 19, K = 70;
  std::mt19937 rng(7);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> w(size_t(N * K));
  for (float& v : w) v = normal(rng);
  const kernels::PackedWeight packed = kernels::PackedWeight::quantize(format, w.data(), N, K);
  std::vector<float> expected(size_t(N * K));
  switch (format) {
    case kernels::WeightFormat::F32:
      kernels::unpack_rows16(format, packed.data(), N, K, expected.data());
      break;
    case kernels::WeightFormat::BF16: {
      std::vector<uint16_t> plain(size_t(N * K));
      kernels::unpack_rows16(format, packed.data(), N, K, plain.data());
      for (size_t i = 0; i < plain.size(); ++i) expected[i] = kernels::bf16_to_f32(plain[i]);
      break;
    }
    case kernels::WeightFormat::Q8_0: {
      std::vector<kernels::BlockQ8_0> plain(size_t(N * kernels::q_blocks(K)));
      kernels::unpack_rows16(format, packed.data(), N, K, plain.data());
      for (int64_t r = 0; r < N; ++r) {
        kernels::dequantize_row_q8_0(plain.data() + r * kernels::q_blocks(K), K,
                                     expected.data() + r * K);
      }
      break;
    }
    case kernels::WeightFormat::Q4_0: {
      std::vector<kernels::BlockQ4_0> plain(size_t(N * kernels::q_blocks(K)));
      kernels::unpack_rows16(format, packed.data(), N, K, plain.data());
      for (int64_t r = 0; r < N; ++r) {
        kernels::dequantize_row_q4_0(plain.data() + r * kernels::q_blocks(K), K,
                                     expected.data() + r * K);
      }
      break;
    }
  }
  std::vector<float> row(static_cast<size_t>(K));
  for (int64_t r = 0; r < N; ++r) {
    packed.dequantize_row(r, row.data());
    for (int64_t k = 0; k < K; ++k) {
      ASSERT_EQ(row[size_t(k)], expected[size_t(r * K + k)]) << "row " << r << " col " << k;
    }
  }
  EXPECT_THROW(packed.dequantize_row(N, row.data()), Error);
}

INSTANTIATE_TEST_SUITE_P(Formats, PackedRow,
                         ::testing::Values(kernels::WeightFormat::F32, kernels::WeightFormat::BF16,
                                           kernels::WeightFormat::Q8_0,
                                           kernels::WeightFormat::Q4_0),
                         [](const ::testing::TestParamInfo<kernels::WeightFormat>& info) {
                           return kernels::format_label(info.param);
                         });

TEST(StoragePolicy, QuantizedTypesPackMatricesAndKeepNormsF32) {
  EXPECT_EQ(parse_weight_scheme("q8"), WeightScheme::kQ8);
  EXPECT_EQ(parse_weight_scheme("q8_0"), WeightScheme::kQ8);
  EXPECT_EQ(parse_weight_scheme("q4"), WeightScheme::kQ4);
  EXPECT_EQ(parse_weight_scheme("q4_0"), WeightScheme::kQ4_0);
  EXPECT_THROW(parse_weight_scheme("q5"), Error);
  EXPECT_THROW(parse_weight_scheme("f16"), Error);
  const TensorSpec mlp{"model.language_model.layers.1.mlp.down_proj.weight", {64, 64}, TensorRole::kLinear,
                       Tower::kText, 1};
  EXPECT_EQ(storage_for(mlp, WeightScheme::kQ4_0).dtype, DType::Q4_0);
  EXPECT_TRUE(storage_for(mlp, WeightScheme::kQ4_0).packed());
  EXPECT_EQ(storage_for(mlp, WeightScheme::kQ8).dtype, DType::Q8_0);
  const TensorSpec embedding{"model.language_model.embed_tokens.weight", {64, 64}, TensorRole::kEmbedding, Tower::kText};
  const TensorSpec norm{"model.language_model.norm.weight", {64}, TensorRole::kNormWeight, Tower::kText};
  const TensorSpec patch{"model.visual.patch_embed.proj.weight", {64, 3, 2, 16, 16}, TensorRole::kPatchEmbed, Tower::kVision};
  const TensorSpec pos{"model.visual.pos_embed.weight", {64, 64}, TensorRole::kPosEmbed, Tower::kVision};
  for (WeightScheme scheme : {WeightScheme::kQ8, WeightScheme::kQ4, WeightScheme::kQ4_0}) {
    EXPECT_EQ(storage_for(embedding, scheme).dtype, DType::Q8_0);
    EXPECT_TRUE(storage_for(embedding, scheme).packed());
    EXPECT_EQ(storage_for(norm, scheme).dtype, DType::F32);
    EXPECT_EQ(storage_for(patch, scheme).dtype, DType::F32);
    EXPECT_EQ(storage_for(pos, scheme).dtype, DType::F32);
  }
  EXPECT_FALSE(storage_for(mlp, WeightScheme::kBF16).packed());
  EXPECT_EQ(storage_for(mlp, WeightScheme::kBF16).dtype, DType::BF16);
  EXPECT_EQ(storage_for(patch, WeightScheme::kBF16).dtype, DType::BF16);
}

// q4 keeps the vision tower and the first decoder layer in q8_0, everything else of the decoder
// in q4_0; q4_0 puts every Linear layer in q4_0.
TEST(StoragePolicy, Q4KeepsTheVisionTowerAndTheFirstDecoderLayerInQ8) {
  const ModelConfig config = preset_config("tiny");
  int q8 = 0, q4 = 0;
  for (const TensorSpec& spec : expected_tensors(config)) {
    if (spec.role != TensorRole::kLinear) continue;
    const bool keep = spec.name.rfind("model.visual.", 0) == 0 ||
                      spec.name.rfind("model.language_model.layers.0.", 0) == 0;
    EXPECT_EQ(storage_for(spec, WeightScheme::kQ4).dtype, keep ? DType::Q8_0 : DType::Q4_0) << spec.name;
    EXPECT_EQ(storage_for(spec, WeightScheme::kQ4_0).dtype, DType::Q4_0) << spec.name;
    ++(keep ? q8 : q4);
  }
  EXPECT_GT(q8, 0);
  EXPECT_EQ(q4, 7 * (config.text.num_hidden_layers - 1));
}

// The sparse lm_head of TextSession::run: the allowed ids' logits equal the dense ones bit for
// bit, for packed q8/q4 heads (row groups), the f32 reference head (rows) and a set large enough
// that the dense product is cheaper.
TEST(SparseLogits, EqualTheDenseOnes) {
  for (WeightScheme weights : {WeightScheme::kQ8, WeightScheme::kQ4_0, WeightScheme::kF32}) {
    ConvertOptions convert;
    convert.weights = weights;
    convert.fallback_tokenizer = kTokenizer;
    const ModelFile model = convert_hf_in_memory(kFixture, convert);
    const Weights w(model);
    TextSession session(w);
    const int64_t vocab = session.vocab_size();
    const std::vector<int64_t> prompt = {9707, 11, 1879, 0, 220, 15, 16, 17};
    RopeIndex rope;
    rope.length = int64_t(prompt.size());
    rope.positions.resize(size_t(3 * rope.length));
    for (int axis = 0; axis < 3; ++axis) {
      for (int64_t i = 0; i < rope.length; ++i) rope.positions[size_t(axis * rope.length + i)] = i;
    }
    const std::vector<float> dense = session.prefill(prompt, nullptr, rope);
    std::vector<int32_t> few = {15, 16, 17, 151935, 16, 0, 151643};
    std::vector<int32_t> many;
    for (int32_t id = 0; id < vocab; id += 3) many.push_back(id);
    for (const std::vector<int32_t>* ids : {&few, &many}) {
      session.truncate(0);
      const std::span<const float> sparse = session.run(prompt, nullptr, rope, {1, *ids});
      ASSERT_EQ(sparse.size(), ids->size());
      for (size_t i = 0; i < ids->size(); ++i) {
        ASSERT_EQ(sparse[i], dense[size_t((*ids)[i])]) << weight_scheme_name(weights) << " id " << (*ids)[i];
      }
    }
    session.truncate(0);
    const std::vector<int32_t> bad = {int32_t(vocab)};
    EXPECT_THROW(session.run(prompt, nullptr, rope, {1, bad}), Error);
  }
}

QuantizedAccuracy fixture_accuracy(WeightScheme weights) {
  ConvertOptions convert;
  convert.weights = weights;
  convert.fallback_tokenizer = kTokenizer;
  const ModelFile model = convert_hf_in_memory(kFixture, convert);
  const Weights w(model);
  EXPECT_NE(w.find_packed("model.language_model.layers.0.mlp.down_proj.weight"), nullptr);
  VerifyOptions options;
  options.load_image = load_image;
  const QuantizedAccuracy acc = quantized_accuracy(kFixture, model, options);
  // Quantized files decode over an f16 KV cache unless told otherwise.
  EXPECT_EQ(acc.kv_cache, KvCache::kF16);
  return acc;
}

// Floors are the figures measured on the tiny random fixture (docs/performance.md): q8 meets the
// cosine target but not the 98% top-1 one. Its golden logits have near-ties (12 of 84 positions
// have a top-1/top-2 gap under 0.06, two under 0.003), so which of them flip follows rounding
// noise: 88-93% agree, and the widest gap flipped is 0.082 (f32 activations with q8 weights:
// 97.6%; the int8 activations are most of the error). A regression of the quantized path flips
// positions with clearer gaps. q4 meets its 0.99 cosine target; q4_0 (every Linear layer q4_0)
// reaches 0.982.
TEST(QuantizedFixture, Q8) {
  const QuantizedAccuracy acc = fixture_accuracy(WeightScheme::kQ8);
  EXPECT_GE(acc.logits_cosine, 0.999);
  EXPECT_GE(acc.top1_agreement, 0.85);
  EXPECT_LT(acc.largest_missed_margin, 0.12);
  EXPECT_GT(acc.positions, 0);
}

TEST(QuantizedFixture, Q4) {
  const QuantizedAccuracy acc = fixture_accuracy(WeightScheme::kQ4);
  EXPECT_GE(acc.logits_cosine, 0.99);
  EXPECT_LT(acc.logits_cosine, 0.9995);  // q4 error is visible: most decoder weights really are q4
}

TEST(QuantizedFixture, Q4_0) {
  const QuantizedAccuracy acc = fixture_accuracy(WeightScheme::kQ4_0);
  EXPECT_GE(acc.logits_cosine, 0.975);
  EXPECT_LT(acc.logits_cosine, 0.9995);
}

}  // namespace
}  // namespace taihri
