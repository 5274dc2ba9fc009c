// Vision encoder stages: position-embedding interpolation, rotary angles, and one block plus a
// DeepStack merger against a naive double-precision re-implementation.
#include "runtime/qwen3vl/vision.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "kernels/profile.h"
#include "kernels/thread_pool.h"
#include "random_model.h"
#include "runtime/model/weights.h"
#include "taihri/error.h"

namespace taihri {
namespace {

// Bilinear interpolation with align_corners=True in double, raster order [h * w, dim].
std::vector<double> naive_bilinear(const std::vector<float>& table, int64_t side, int64_t dim,
                                   int64_t h, int64_t w) {
  std::vector<double> out(size_t(h * w * dim));
  auto coord = [&](int64_t i, int64_t n) {
    return n == 1 ? 0.0 : double(i) * (side - 1) / (n - 1);
  };
  for (int64_t r = 0; r < h; ++r) {
    const double y = coord(r, h);
    const int64_t y0 = int64_t(std::floor(y)), y1 = std::min(y0 + 1, side - 1);
    for (int64_t c = 0; c < w; ++c) {
      const double x = coord(c, w);
      const int64_t x0 = int64_t(std::floor(x)), x1 = std::min(x0 + 1, side - 1);
      const double fy = y - y0, fx = x - x0;
      for (int64_t d = 0; d < dim; ++d) {
        auto e = [&](int64_t i, int64_t j) { return double(table[(i * side + j) * dim + d]); };
        out[(r * w + c) * dim + d] = (1 - fy) * ((1 - fx) * e(y0, x0) + fx * e(y0, x1)) +
                                     fy * ((1 - fx) * e(y1, x0) + fx * e(y1, x1));
      }
    }
  }
  return out;
}

// Merge-block order index of raster (r, c): rows (block row, block col, r % 2, c % 2).
int64_t merge_index(int64_t r, int64_t c, int64_t w) {
  return ((r / 2) * (w / 2) + c / 2) * 4 + (r % 2) * 2 + c % 2;
}

class PosEmbedInterpolation : public ::testing::TestWithParam<std::pair<int64_t, int64_t>> {};

TEST_P(PosEmbedInterpolation, IsAlignCornersBilinearInMergeOrder) {
  const auto [h, w] = GetParam();
  const int64_t side = 6, dim = 5;
  std::mt19937 rng(3);
  std::normal_distribution<float> dist;
  std::vector<float> table(size_t(side * side * dim));
  for (float& v : table) v = dist(rng);
  const std::vector<float> got = interpolate_pos_embed(table.data(), side, dim, {1, h, w}, 2);
  const std::vector<double> ref = naive_bilinear(table, side, dim, h, w);
  ASSERT_EQ(got.size(), ref.size());
  for (int64_t r = 0; r < h; ++r) {
    for (int64_t c = 0; c < w; ++c) {
      for (int64_t d = 0; d < dim; ++d) {
        ASSERT_NEAR(got[merge_index(r, c, w) * dim + d], ref[(r * w + c) * dim + d], 2e-6)
            << "row " << r << " col " << c;
      }
    }
  }
  // align_corners=True: the four corners are the table's corners exactly.
  for (int64_t d = 0; d < dim; ++d) {
    EXPECT_EQ(got[merge_index(0, 0, w) * dim + d], table[d]);
    EXPECT_EQ(got[merge_index(h - 1, w - 1, w) * dim + d], table[(side * side - 1) * dim + d]);
  }
}

// Larger than the 6x6 table, smaller, equal, and mixed.
INSTANTIATE_TEST_SUITE_P(Grids, PosEmbedInterpolation,
                         ::testing::Values(std::pair<int64_t, int64_t>{14, 20},
                                           std::pair<int64_t, int64_t>{4, 2},
                                           std::pair<int64_t, int64_t>{6, 6},
                                           std::pair<int64_t, int64_t>{2, 16}));

TEST(PosEmbed, EqualGridIsTheTableReordered) {
  const int64_t side = 4, dim = 3;
  std::vector<float> table(size_t(side * side * dim));
  for (size_t i = 0; i < table.size(); ++i) table[i] = float(i) * 0.25f;
  const auto got = interpolate_pos_embed(table.data(), side, dim, {2, side, side}, 2);
  ASSERT_EQ(got.size(), size_t(2 * side * side * dim));
  for (int64_t f = 0; f < 2; ++f) {
    for (int64_t r = 0; r < side; ++r) {
      for (int64_t c = 0; c < side; ++c) {
        for (int64_t d = 0; d < dim; ++d) {
          EXPECT_EQ(got[(f * side * side + merge_index(r, c, side)) * dim + d],
                    table[(r * side + c) * dim + d]);
        }
      }
    }
  }
}

TEST(VisionRotary, RowAndColumnAnglesInMergeOrder) {
  const int64_t h = 4, w = 6, head_dim = 16;
  const auto angles = vision_rotary_angles({1, h, w}, head_dim, 2, 10000.0f);
  ASSERT_EQ(angles.size(), size_t(h * w * head_dim / 2));
  for (int64_t r = 0; r < h; ++r) {
    for (int64_t c = 0; c < w; ++c) {
      const float* a = angles.data() + merge_index(r, c, w) * head_dim / 2;
      for (int64_t k = 0; k < head_dim / 4; ++k) {
        const double inv = std::pow(10000.0, -2.0 * k / (head_dim / 2));
        EXPECT_NEAR(a[k], r * inv, 1e-6);
        EXPECT_NEAR(a[head_dim / 4 + k], c * inv, 1e-6);
      }
    }
  }
  EXPECT_THROW(vision_rotary_angles({1, 3, 4}, head_dim, 2, 10000.0f), Error);
}

using Matrix = std::vector<double>;

Matrix linear(const Matrix& x, int64_t rows, const F32Tensor& w, const F32Tensor* b) {
  const int64_t out = w.rows(), in = w.cols();
  Matrix y(size_t(rows * out));
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t o = 0; o < out; ++o) {
      double acc = b ? b->data[o] : 0.0;
      for (int64_t i = 0; i < in; ++i) acc += x[r * in + i] * w.data[o * in + i];
      y[r * out + o] = acc;
    }
  }
  return y;
}

Matrix layer_norm(const Matrix& x, int64_t dim, const F32Tensor& w, const F32Tensor& b) {
  Matrix y(x.size());
  for (size_t r = 0; r < x.size() / size_t(dim); ++r) {
    double mean = 0, var = 0;
    for (int64_t i = 0; i < dim; ++i) mean += x[r * dim + i];
    mean /= dim;
    for (int64_t i = 0; i < dim; ++i) var += (x[r * dim + i] - mean) * (x[r * dim + i] - mean);
    var /= dim;
    for (int64_t i = 0; i < dim; ++i) {
      y[r * dim + i] = (x[r * dim + i] - mean) / std::sqrt(var + 1e-6) * w.data[i] + b.data[i];
    }
  }
  return y;
}

void expect_first_block_and_deepstack_match_naive_reference(const PatchGrid& grid) {
  const ModelConfig config = test::tiny_config();
  const ModelFile file = test::random_model(config, 11);
  const Weights weights(file);
  const VisionEncoder encoder(weights);
  const int64_t rows = grid.patches(), dim = config.vision.hidden_size;
  const int64_t heads = config.vision.num_heads, hd = dim / heads;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> pix(-1.0f, 1.0f);
  std::vector<float> pixels(size_t(rows * encoder.patch_dim()));
  for (float& p : pixels) p = pix(rng);
  VisionTrace trace;
  const VisionFeatures features = encoder.encode(pixels.data(), rows, {&grid, 1}, &trace);

  const std::string b = "model.visual.blocks.0.";
  Matrix x(pixels.begin(), pixels.end());
  Matrix h = linear(x, rows, weights.get("model.visual.patch_embed.proj.weight"),
                    &weights.get("model.visual.patch_embed.proj.bias"));
  for (size_t i = 0; i < h.size(); ++i) h[i] += trace.pos_embeds[i];
  Matrix n1 = layer_norm(h, dim, weights.get(b + "norm1.weight"), weights.get(b + "norm1.bias"));
  Matrix qkv =
      linear(n1, rows, weights.get(b + "attn.qkv.weight"), &weights.get(b + "attn.qkv.bias"));
  // Rotate q and k with the angles [row freqs | col freqs] duplicated over both halves.
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t part = 0; part < 2; ++part) {
      for (int64_t head = 0; head < heads; ++head) {
        double* v = qkv.data() + r * 3 * dim + part * dim + head * hd;
        Matrix rotated(static_cast<size_t>(hd));
        for (int64_t i = 0; i < hd; ++i) {
          const double a = trace.rotary_angles[r * hd / 2 + i % (hd / 2)];
          const double other = i < hd / 2 ? -v[i + hd / 2] : v[i - hd / 2];
          rotated[i] = v[i] * std::cos(a) + other * std::sin(a);
        }
        std::copy(rotated.begin(), rotated.end(), v);
      }
    }
  }
  Matrix attn(size_t(rows * dim), 0.0);
  for (int64_t head = 0; head < heads; ++head) {
    for (int64_t i = 0; i < rows; ++i) {
      Matrix p(static_cast<size_t>(rows));
      double max_s = -INFINITY, sum = 0;
      for (int64_t j = 0; j < rows; ++j) {
        double dot = 0;
        for (int64_t d = 0; d < hd; ++d) {
          dot += qkv[i * 3 * dim + head * hd + d] * qkv[j * 3 * dim + dim + head * hd + d];
        }
        p[j] = dot / std::sqrt(double(hd));
        max_s = std::max(max_s, p[j]);
      }
      for (double& s : p) sum += (s = std::exp(s - max_s));
      for (int64_t j = 0; j < rows; ++j) {
        for (int64_t d = 0; d < hd; ++d) {
          attn[i * dim + head * hd + d] += p[j] / sum * qkv[j * 3 * dim + 2 * dim + head * hd + d];
        }
      }
    }
  }
  Matrix proj =
      linear(attn, rows, weights.get(b + "attn.proj.weight"), &weights.get(b + "attn.proj.bias"));
  for (size_t i = 0; i < h.size(); ++i) h[i] += proj[i];
  Matrix n2 = layer_norm(h, dim, weights.get(b + "norm2.weight"), weights.get(b + "norm2.bias"));
  Matrix inner = linear(n2, rows, weights.get(b + "mlp.linear_fc1.weight"),
                        &weights.get(b + "mlp.linear_fc1.bias"));
  for (double& v : inner) {
    v = 0.5 * v * (1 + std::tanh(std::sqrt(2 / M_PI) * (v + 0.044715 * v * v * v)));
  }
  Matrix mlp = linear(inner, rows, weights.get(b + "mlp.linear_fc2.weight"),
                      &weights.get(b + "mlp.linear_fc2.bias"));
  for (size_t i = 0; i < h.size(); ++i) h[i] += mlp[i];
  ASSERT_EQ(trace.blocks.size(), size_t(config.vision.depth));
  for (size_t i = 0; i < h.size(); ++i) ASSERT_NEAR(trace.blocks[0][i], h[i], 1e-5) << i;

  // DeepStack merger 0 taps block 0: 2x2 concat, LayerNorm over 4 * dim, fc1, erf GELU, fc2.
  const std::string m = "model.visual.deepstack_merger_list.0.";
  const int64_t tokens = rows / 4;
  Matrix merged =
      layer_norm(h, 4 * dim, weights.get(m + "norm.weight"), weights.get(m + "norm.bias"));
  Matrix f1 = linear(merged, tokens, weights.get(m + "linear_fc1.weight"),
                     &weights.get(m + "linear_fc1.bias"));
  for (double& v : f1) v = 0.5 * v * (1 + std::erf(v / std::sqrt(2.0)));
  Matrix f2 =
      linear(f1, tokens, weights.get(m + "linear_fc2.weight"), &weights.get(m + "linear_fc2.bias"));
  ASSERT_EQ(features.tokens, tokens);
  ASSERT_EQ(features.deepstack.size(), size_t(2));
  for (size_t i = 0; i < f2.size(); ++i) ASSERT_NEAR(features.deepstack[0][i], f2[i], 1e-5) << i;
}

TEST(VisionEncoder, FirstBlockAndDeepStackMatchNaiveReference) {
  expect_first_block_and_deepstack_match_naive_reference({1, 4, 6});
}

// 2,116 patches and 529 merged tokens: the block MLP and the merger run in several row chunks.
TEST(VisionEncoder, FirstBlockAndDeepStackMatchNaiveReferenceOverRowChunks) {
  expect_first_block_and_deepstack_match_naive_reference({1, 46, 46});
}

// The 2-D rotary angles come from the file's vision.rope_theta, not a constant.
TEST(VisionEncoder, RotaryAnglesUseTheConfiguredTheta) {
  const PatchGrid grid{1, 4, 6};
  for (double theta : {10000.0, 250.0}) {
    ModelConfig config = test::tiny_config();
    config.vision.rope_theta = theta;
    const ModelFile file = test::random_model(config, 11);
    const Weights weights(file);
    const VisionEncoder encoder(weights);
    std::vector<float> pixels(size_t(grid.patches() * encoder.patch_dim()), 0.25f);
    VisionTrace trace;
    encoder.encode(pixels.data(), grid.patches(), {&grid, 1}, &trace);
    const int64_t head_dim = config.vision.hidden_size / config.vision.num_heads;
    EXPECT_EQ(trace.rotary_angles, vision_rotary_angles(grid, head_dim, 2, float(theta))) << theta;
    EXPECT_NE(trace.rotary_angles, vision_rotary_angles(grid, head_dim, 2, float(theta) * 2)) << theta;
  }
}

TEST(VisionEncoder, ImagesAttendOnlyWithinThemselves) {
  const ModelConfig config = test::tiny_config();
  const ModelFile file = test::random_model(config, 12, DType::BF16);
  const Weights weights(file);
  const VisionEncoder encoder(weights);
  const PatchGrid a{1, 2, 4}, b{1, 4, 2};
  std::mt19937 rng(6);
  std::uniform_real_distribution<float> pix(-1.0f, 1.0f);
  std::vector<float> pixels(size_t((a.patches() + b.patches()) * encoder.patch_dim()));
  for (float& p : pixels) p = pix(rng);
  const std::vector<PatchGrid> both = {a, b};
  const VisionFeatures joint = encoder.encode(pixels.data(), a.patches() + b.patches(), both);
  const VisionFeatures first = encoder.encode(pixels.data(), a.patches(), {&a, 1});
  const VisionFeatures second =
      encoder.encode(pixels.data() + a.patches() * encoder.patch_dim(), b.patches(), {&b, 1});
  ASSERT_EQ(joint.tokens, first.tokens + second.tokens);
  const size_t split = first.image_embeds.size();
  for (size_t i = 0; i < split; ++i) EXPECT_EQ(joint.image_embeds[i], first.image_embeds[i]);
  for (size_t i = 0; i < second.image_embeds.size(); ++i) {
    EXPECT_EQ(joint.image_embeds[split + i], second.image_embeds[i]);
  }
  EXPECT_THROW(encoder.encode(pixels.data(), a.patches() + 1, {&a, 1}), Error);
}

// taihri bench's vision_gop and stage table come from the profile: it must count each product
// of the encoder (tensor table shapes, attention as two products over each frame) and leave the
// features as they are, as must threading the f32 products.
TEST(VisionEncoder, ProfileCountsEveryProductAndChangesNothing) {
  const ModelConfig config = test::tiny_config();
  const ModelFile file = test::random_model(config, 13);
  const Weights weights(file);
  VisionEncoder encoder(weights);
  const PatchGrid grid{1, 4, 6};
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> pix(-1.0f, 1.0f);
  std::vector<float> pixels(size_t(grid.patches() * encoder.patch_dim()));
  for (float& p : pixels) p = pix(rng);
  // On one thread without the profile, then on a pool (the f32 products split by rows) with it.
  const VisionFeatures plain = encoder.encode(pixels.data(), grid.patches(), {&grid, 1});
  kernels::ThreadPool pool(2);
  encoder.set_thread_pool(&pool);
  profile::reset();
  profile::set_enabled(true);
  const VisionFeatures profiled = encoder.encode(pixels.data(), grid.patches(), {&grid, 1});
  profile::set_enabled(false);
  EXPECT_EQ(plain.image_embeds, profiled.image_embeds);
  EXPECT_EQ(plain.deepstack, profiled.deepstack);

  const VisionTensors t = vision_tensors(config.vision);
  const double patches = double(grid.patches()), tokens = patches / 4;
  const auto product = [](double rows, const LinearSpec& l) { return 2 * rows * double(l.out) * double(l.in); };
  const int64_t head_dim = config.vision.hidden_size / config.vision.num_heads;
  double expected = product(patches, t.patch_embed);
  for (const VisionBlockTensors& b : t.blocks) {
    expected += product(patches, b.qkv) + product(patches, b.proj) + product(patches, b.fc1) + product(patches, b.fc2);
    expected += 4.0 * double(config.vision.num_heads) * patches * patches * double(head_dim);
  }
  for (const MergerTensors* m : {&t.merger, &t.deepstack_mergers[0], &t.deepstack_mergers[1]}) {
    expected += product(tokens, m->fc1) + product(tokens, m->fc2);
  }
  double counted = 0;
  int64_t attention_calls = 0;
  for (const profile::Stage& s : profile::stages()) {
    counted += s.ops;
    if (s.name == "attention") attention_calls = s.calls;
  }
  profile::reset();
  EXPECT_EQ(counted, expected);
  EXPECT_EQ(attention_calls, config.vision.depth);
}

}  // namespace
}  // namespace taihri
