// Text decoder stages: get_rope_index, the interleaved-MRoPE tables, and the decoder with image
// features, DeepStack and the KV cache against a naive double-precision re-implementation.
#include "runtime/qwen3vl/text.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "random_model.h"
#include "runtime/fixture/npy.h"
#include "runtime/model/weights.h"
#include "taihri/error.h"

namespace taihri {
namespace {

const std::string kFixture = std::string(TAIHRI_SHARED_DIR) + "/fixtures/qwen3vl-tiny/";

TEST(RopeIndex, MatchesGoldenPositions) {
  const auto ids = read_npy(kFixture + "input_ids.npy").to_int64();
  const auto golden = read_npy(kFixture + "position_ids.npy").to_int64();
  const auto delta = read_npy(kFixture + "rope_deltas.npy").to_int64();
  const PatchGrid grid{1, 14, 20};
  const RopeIndex rope = get_rope_index(ids, {&grid, 1}, 2, 151655);
  EXPECT_EQ(rope.positions, golden);
  EXPECT_EQ(rope.rope_delta, delta.at(0));
}

TEST(RopeIndex, SpecExampleSquareImage) {
  // 14 prefix tokens, a 1408x1408 image (88x88 patches, 44x44 merged), vision_end, 3 text tokens.
  std::vector<int64_t> ids(14, 7);
  ids.insert(ids.end(), 1936, 151655);
  ids.insert(ids.end(), {151653, 9, 9, 9});
  const PatchGrid grid{1, 88, 88};
  const RopeIndex rope = get_rope_index(ids, {&grid, 1}, 2, 151655);
  const int64_t L = int64_t(ids.size());
  EXPECT_EQ(rope.rope_delta, 44 - 1936);
  const int64_t last_image = 14 + 1935;  // merged row 43, col 43
  EXPECT_EQ(rope.positions[last_image], 14);
  EXPECT_EQ(rope.positions[L + last_image], 14 + 43);
  EXPECT_EQ(rope.positions[2 * L + last_image], 14 + 43);
  for (int64_t axis = 0; axis < 3; ++axis) {
    EXPECT_EQ(rope.positions[axis * L + 13], 13);
    EXPECT_EQ(rope.positions[axis * L + 14 + 1936], 58);  // vision_end
    EXPECT_EQ(rope.positions[axis * L + L - 1], 61);
  }
}

TEST(RopeIndex, RejectsPadsThatDoNotMatchTheGrid) {
  const PatchGrid grid{1, 4, 4};  // 4 merged tokens
  const std::vector<int64_t> three = {1, 5, 5, 5, 2};
  EXPECT_THROW(get_rope_index(three, {&grid, 1}, 5, 5), Error);
  const std::vector<int64_t> five = {1, 5, 5, 5, 5, 2, 5};
  EXPECT_THROW(get_rope_index(five, {&grid, 1}, 2, 5), Error);
  const std::vector<int64_t> none = {1, 2};
  EXPECT_THROW(get_rope_index(none, {&grid, 1}, 2, 5), Error);
}

TEST(MRope, MatchesGoldenTables) {
  const auto positions = read_npy(kFixture + "position_ids.npy").to_int64();
  const auto cos_ref = read_npy(kFixture + "text_rope_cos.npy").to_float32();
  const auto sin_ref = read_npy(kFixture + "text_rope_sin.npy").to_float32();
  const int64_t L = int64_t(positions.size() / 3), hd = 16;
  const std::vector<int64_t> section = {4, 2, 2};
  std::vector<float> cos(size_t(L * hd)), sin(size_t(L * hd));
  mrope_cos_sin(positions, L, hd, 5e6, section, cos.data(), sin.data());
  for (size_t i = 0; i < cos.size(); ++i) {
    ASSERT_NEAR(cos[i], cos_ref[i], 2e-7) << i;
    ASSERT_NEAR(sin[i], sin_ref[i], 2e-7) << i;
  }
}

TEST(MRope, InterleavesAxesBySection) {
  // Qwen3-VL 2B/4B layout: head_dim 128, sections [24, 20, 20].
  const int64_t hd = 128;
  const std::vector<int64_t> section = {24, 20, 20};
  const std::vector<int64_t> positions = {3, 50, 700};  // t, h, w of one token
  std::vector<float> cos(hd), sin(hd);
  mrope_cos_sin(positions, 1, hd, 5e6, section, cos.data(), sin.data());
  for (int64_t j = 0; j < hd / 2; ++j) {
    const int64_t axis = (j % 3 == 1 && j < 60) ? 1 : (j % 3 == 2 && j < 60) ? 2 : 0;
    const double angle = positions[axis] * std::pow(5e6, -2.0 * j / hd);
    EXPECT_NEAR(cos[j], std::cos(angle), 2e-4 * std::max(1.0, angle)) << j;
    EXPECT_NEAR(sin[j + hd / 2], std::sin(angle), 2e-4 * std::max(1.0, angle)) << j;
    EXPECT_EQ(cos[j], cos[j + hd / 2]);
  }
  const std::vector<int64_t> bad = {4, 2, 1};
  EXPECT_THROW(mrope_cos_sin(positions, 1, 16, 5e6, bad, cos.data(), sin.data()), Error);
}

using Matrix = std::vector<double>;

Matrix matmul_t(const Matrix& x, int64_t rows, const F32Tensor& w) {
  const int64_t out = w.rows(), in = w.cols();
  Matrix y(size_t(rows * out), 0.0);
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t o = 0; o < out; ++o) {
      for (int64_t i = 0; i < in; ++i) y[r * out + o] += x[r * in + i] * w.data[o * in + i];
    }
  }
  return y;
}

Matrix rms_norm(const Matrix& x, int64_t dim, const float* w) {
  Matrix y(x.size());
  for (size_t r = 0; r < x.size() / size_t(dim); ++r) {
    double sq = 0;
    for (int64_t i = 0; i < dim; ++i) sq += x[r * dim + i] * x[r * dim + i];
    const double inv = 1 / std::sqrt(sq / dim + 1e-6);
    for (int64_t i = 0; i < dim; ++i) y[r * dim + i] = x[r * dim + i] * inv * w[i];
  }
  return y;
}

// The whole decoder in double, full causal softmax, no cache: logits [L, vocab].
Matrix naive_decoder(const Weights& w, const std::vector<int64_t>& ids, const RopeIndex& rope,
                     const VisionFeatures* image) {
  const TextConfig& c = w.config().text;
  const int64_t L = int64_t(ids.size()), d = c.hidden_size, hd = c.head_dim;
  const int64_t heads = c.num_attention_heads, kv = c.num_key_value_heads;
  const F32Tensor& embed = w.get("model.language_model.embed_tokens.weight");
  Matrix h(size_t(L * d));
  std::vector<int64_t> image_rows;
  for (int64_t i = 0; i < L; ++i) {
    for (int64_t j = 0; j < d; ++j) h[i * d + j] = embed.data[ids[i] * d + j];
    if (ids[i] == w.config().tokens.image_token_id) {
      for (int64_t j = 0; j < d; ++j) {
        h[i * d + j] = image->image_embeds[image_rows.size() * d + j];
      }
      image_rows.push_back(i);
    }
  }
  auto rotate = [&](double* v, int64_t i) {
    Matrix out(static_cast<size_t>(hd));
    for (int64_t m = 0; m < hd; ++m) {
      const int64_t j = m % (hd / 2);
      const int64_t axis = (j % 3 == 1 && j < 3 * c.mrope_section[1])   ? 1
                           : (j % 3 == 2 && j < 3 * c.mrope_section[2]) ? 2
                                                                        : 0;
      const double angle = rope.positions[axis * L + i] * std::pow(c.rope_theta, -2.0 * j / hd);
      const double other = m < hd / 2 ? -v[m + hd / 2] : v[m - hd / 2];
      out[m] = v[m] * std::cos(angle) + other * std::sin(angle);
    }
    std::copy(out.begin(), out.end(), v);
  };
  for (int64_t l = 0; l < c.num_hidden_layers; ++l) {
    const std::string p = "model.language_model.layers." + std::to_string(l) + ".";
    const Matrix a = rms_norm(h, d, w.get(p + "input_layernorm.weight").data);
    Matrix q = rms_norm(matmul_t(a, L, w.get(p + "self_attn.q_proj.weight")), hd,
                        w.get(p + "self_attn.q_norm.weight").data);
    Matrix k = rms_norm(matmul_t(a, L, w.get(p + "self_attn.k_proj.weight")), hd,
                        w.get(p + "self_attn.k_norm.weight").data);
    const Matrix v = matmul_t(a, L, w.get(p + "self_attn.v_proj.weight"));
    for (int64_t i = 0; i < L; ++i) {
      for (int64_t head = 0; head < heads; ++head) rotate(q.data() + (i * heads + head) * hd, i);
      for (int64_t head = 0; head < kv; ++head) rotate(k.data() + (i * kv + head) * hd, i);
    }
    Matrix attn(size_t(L * heads * hd), 0.0);
    for (int64_t head = 0; head < heads; ++head) {
      const int64_t g = head / (heads / kv);
      for (int64_t i = 0; i < L; ++i) {
        Matrix s(size_t(i + 1));
        double max_s = -INFINITY, sum = 0;
        for (int64_t j = 0; j <= i; ++j) {
          double dot = 0;
          for (int64_t m = 0; m < hd; ++m)
            dot += q[(i * heads + head) * hd + m] * k[(j * kv + g) * hd + m];
          s[j] = dot / std::sqrt(double(hd));
          max_s = std::max(max_s, s[j]);
        }
        for (double& x : s) sum += (x = std::exp(x - max_s));
        for (int64_t j = 0; j <= i; ++j) {
          for (int64_t m = 0; m < hd; ++m) {
            attn[(i * heads + head) * hd + m] += s[j] / sum * v[(j * kv + g) * hd + m];
          }
        }
      }
    }
    const Matrix o = matmul_t(attn, L, w.get(p + "self_attn.o_proj.weight"));
    for (size_t i = 0; i < h.size(); ++i) h[i] += o[i];
    const Matrix b = rms_norm(h, d, w.get(p + "post_attention_layernorm.weight").data);
    Matrix gate = matmul_t(b, L, w.get(p + "mlp.gate_proj.weight"));
    const Matrix up = matmul_t(b, L, w.get(p + "mlp.up_proj.weight"));
    for (size_t i = 0; i < gate.size(); ++i) gate[i] = gate[i] / (1 + std::exp(-gate[i])) * up[i];
    const Matrix down = matmul_t(gate, L, w.get(p + "mlp.down_proj.weight"));
    for (size_t i = 0; i < h.size(); ++i) h[i] += down[i];
    if (image && size_t(l) < image->deepstack.size()) {
      for (size_t r = 0; r < image_rows.size(); ++r) {
        for (int64_t j = 0; j < d; ++j) h[image_rows[r] * d + j] += image->deepstack[l][r * d + j];
      }
    }
  }
  const Matrix normed = rms_norm(h, d, w.get("model.language_model.norm.weight").data);
  const F32Tensor* head = w.find("lm_head.weight");
  return matmul_t(normed, L, head ? *head : embed);
}

VisionFeatures random_image_features(int64_t tokens, int64_t width, size_t deepstack) {
  std::mt19937 rng(21);
  std::normal_distribution<float> dist(0.0f, 0.5f);
  VisionFeatures f;
  f.tokens = tokens;
  f.width = width;
  f.image_embeds.resize(size_t(tokens * width));
  for (float& v : f.image_embeds) v = dist(rng);
  f.deepstack.resize(deepstack);
  for (auto& feature : f.deepstack) {
    feature.resize(size_t(tokens * width));
    for (float& v : feature) v = dist(rng);
  }
  return f;
}

class TextDecoder : public ::testing::TestWithParam<bool> {};

TEST_P(TextDecoder, MatchesNaiveReferenceAndCacheMatchesPrefill) {
  ModelConfig config = test::tiny_config();
  config.text.tie_word_embeddings = GetParam();
  const ModelFile file = test::random_model(config, 31);
  const Weights weights(file);
  ASSERT_EQ(weights.find("lm_head.weight") == nullptr, config.text.tie_word_embeddings);
  // Prompt: 3 text tokens, vision_start, a 4x6-patch image (6 pads), vision_end, 4 text tokens.
  const PatchGrid grid{1, 4, 6};
  std::vector<int64_t> ids = {3, 17, 42, 148};
  ids.insert(ids.end(), 6, 150);
  ids.insert(ids.end(), {149, 5, 77, 120, 9});
  const VisionFeatures image = random_image_features(6, 32, 2);
  const RopeIndex rope = get_rope_index(ids, {&grid, 1}, 2, 150);
  const int64_t L = int64_t(ids.size()), V = config.text.vocab_size;

  TextSession session(weights);
  TextTrace trace;
  const std::vector<float> logits = session.prefill(ids, &image, rope, L, &trace);
  const Matrix ref = naive_decoder(weights, ids, rope, &image);
  ASSERT_EQ(logits.size(), ref.size());
  for (size_t i = 0; i < ref.size(); ++i) ASSERT_NEAR(logits[i], ref[i], 2e-5) << i;
  EXPECT_EQ(trace.layer_out.size(), size_t(2));
  EXPECT_EQ(trace.layer_after_deepstack.size(), size_t(2));

  // KV cache: decoding token by token equals the prefill of the longer sequence, whose
  // positions continue at index + rope_delta.
  const std::vector<int64_t> continuation = {12, 99, 12};
  std::vector<int64_t> full = ids;
  full.insert(full.end(), continuation.begin(), continuation.end());
  const RopeIndex full_rope = get_rope_index(full, {&grid, 1}, 2, 150);
  const Matrix full_ref = naive_decoder(weights, full, full_rope, &image);
  for (size_t s = 0; s < continuation.size(); ++s) {
    const std::span<const float> step = session.decode_step(continuation[s]);
    const int64_t row = L + int64_t(s);
    for (int64_t i = 0; i < V; ++i) ASSERT_NEAR(step[i], full_ref[row * V + i], 2e-5) << s;
  }
  EXPECT_EQ(session.cache_len(), L + 3);

  // Rewinding the cache reproduces the first decode step exactly.
  session.truncate(L);
  const std::span<const float> again = session.decode_step(continuation[0]);
  for (int64_t i = 0; i < V; ++i) ASSERT_NEAR(again[i], full_ref[L * V + i], 2e-5);
}

INSTANTIATE_TEST_SUITE_P(TiedAndUntied, TextDecoder, ::testing::Values(true, false));

// An f16 KV cache: every pass reads the rounded keys and values, its own new rows included, so
// decoding token by token still equals the prefill of the longer sequence at f32 precision; both
// stay within f16's rounding of the f32 reference, at half the cache's bytes.
TEST(TextDecoder, F16CacheDecodesLikeItsPrefillAndNearTheF32Reference) {
  const ModelConfig config = test::tiny_config();
  const ModelFile file = test::random_model(config, 31);
  const Weights weights(file);
  const PatchGrid grid{1, 4, 6};
  std::vector<int64_t> ids = {3, 17, 42, 148};
  ids.insert(ids.end(), 6, 150);
  ids.insert(ids.end(), {149, 5, 77, 120, 9});
  const VisionFeatures image = random_image_features(6, 32, 2);
  const std::vector<int64_t> continuation = {12, 99, 12};
  std::vector<int64_t> full = ids;
  full.insert(full.end(), continuation.begin(), continuation.end());
  const RopeIndex rope = get_rope_index(ids, {&grid, 1}, 2, 150);
  const RopeIndex full_rope = get_rope_index(full, {&grid, 1}, 2, 150);
  const int64_t L = int64_t(ids.size()), V = config.text.vocab_size;

  TextSession f16(weights, KvCache::kF16), f16_full(weights, KvCache::kF16), f32(weights);
  EXPECT_EQ(f16.kv_cache_type(), KvCache::kF16);
  EXPECT_EQ(f32.kv_cache_type(), KvCache::kF32);
  const std::vector<float> full_f16 = f16_full.prefill(full, &image, full_rope, int64_t(full.size()));
  const std::vector<float> full_f32 = f32.prefill(full, &image, full_rope, int64_t(full.size()));
  f16.prefill(ids, &image, rope);
  double largest_rounding_effect = 0;
  for (size_t s = 0; s < continuation.size(); ++s) {
    const std::span<const float> step = f16.decode_step(continuation[s]);
    const int64_t row = L + int64_t(s);
    for (int64_t i = 0; i < V; ++i) {
      ASSERT_NEAR(step[size_t(i)], full_f16[size_t(row * V + i)], 2e-5) << s;
      ASSERT_NEAR(step[size_t(i)], full_f32[size_t(row * V + i)], 5e-3) << s;
      largest_rounding_effect =
          std::max(largest_rounding_effect, double(std::fabs(step[size_t(i)] - full_f32[size_t(row * V + i)])));
    }
  }
  EXPECT_GT(largest_rounding_effect, 0.0) << "the f16 cache rounded nothing";
  EXPECT_EQ(f16.kv_cache_bytes(), f16_full.kv_cache_bytes());
  EXPECT_EQ(2 * f16_full.kv_cache_bytes(), f32.kv_cache_bytes());
}

// The cache starts at 64 tokens and doubles, copying every head's rows into the larger slots:
// decoding past that point gives bit for bit the logits of a session that reserved room for the
// whole sequence first, and the last step matches the prefill of the whole sequence.
TEST(TextDecoder, CacheGrowsPastItsCapacityKeepingEveryRow) {
  const ModelConfig config = test::tiny_config();
  const ModelFile file = test::random_model(config, 33);
  const Weights weights(file);
  const int64_t V = config.text.vocab_size;
  const std::vector<int64_t> prompt = {3, 17, 42, 148, 9};
  std::vector<int64_t> full = prompt;
  for (int64_t i = 0; i < 80; ++i) full.push_back((i * 37 + 11) % 148);
  for (KvCache type : {KvCache::kF32, KvCache::kF16}) {
    TextSession growing(weights, type), reserved(weights, type), whole(weights, type);
    reserved.reserve(200);
    const RopeIndex rope = get_rope_index(prompt, {}, 2, 150);
    const std::vector<float> a0 = growing.prefill(prompt, nullptr, rope);
    const std::vector<float> b0 = reserved.prefill(prompt, nullptr, rope);
    ASSERT_EQ(a0, b0);
    EXPECT_EQ(growing.kv_capacity(), 64);
    std::vector<float> last;
    for (size_t s = prompt.size(); s < full.size(); ++s) {
      const std::span<const float> a = growing.decode_step(full[s]);
      last.assign(a.begin(), a.end());
      const std::span<const float> b = reserved.decode_step(full[s]);
      ASSERT_TRUE(std::equal(a.begin(), a.end(), b.begin(), b.end())) << "step " << s;
    }
    EXPECT_EQ(growing.kv_capacity(), 128);
    EXPECT_EQ(reserved.kv_capacity(), 200);
    EXPECT_EQ(growing.cache_len(), int64_t(full.size()));
    const std::vector<float> ref = whole.prefill(full, nullptr, get_rope_index(full, {}, 2, 150));
    for (int64_t i = 0; i < V; ++i) ASSERT_NEAR(last[size_t(i)], ref[size_t(i)], 2e-5) << kv_cache_type_name(type);
  }
}

TEST(TextDecoder, KvCacheTypeFollowsTheWeights) {
  const ModelFile file = test::random_model(test::tiny_config(), 31);
  const Weights weights(file);
  EXPECT_EQ(TextSession(weights).kv_cache_type(), KvCache::kF32);
  EXPECT_EQ(parse_kv_cache_type("f16"), KvCache::kF16);
  EXPECT_THROW(parse_kv_cache_type("int8"), Error);
}

TEST(TextDecoder, RejectsImageFeatureCountMismatch) {
  const ModelConfig config = test::tiny_config();
  const ModelFile file = test::random_model(config, 32, DType::BF16);
  const Weights weights(file);
  TextSession session(weights);
  const std::vector<int64_t> ids = {148, 150, 150, 149};
  RopeIndex rope;
  rope.length = 4;
  rope.positions = {0, 1, 1, 2, 0, 1, 2, 3, 0, 1, 2, 3};
  const VisionFeatures three = random_image_features(3, 32, 2);
  EXPECT_THROW(session.prefill(ids, &three, rope), Error);
  EXPECT_THROW(session.prefill(ids, nullptr, rope), Error);
  const std::vector<int64_t> bad_id = {1000};
  RopeIndex one;
  one.length = 1;
  one.positions = {0, 0, 0};
  EXPECT_THROW(session.prefill(bad_id, nullptr, one), Error);
}

}  // namespace
}  // namespace taihri
