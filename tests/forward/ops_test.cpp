// The scalar f32 building blocks against straightforward double-precision references.
#include "kernels/ops.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "kernels/ops_generic.h"

namespace taihri::kernels {
namespace {

std::vector<float> random_values(size_t n, uint32_t seed, float scale = 1.0f) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> dist(0.0f, scale);
  std::vector<float> v(n);
  for (float& x : v) x = dist(rng);
  return v;
}

// Full-softmax attention of one head: the whole score row is formed, as the eager reference does.
std::vector<double> naive_attention(const std::vector<float>& q, int64_t q_stride,
                                    const std::vector<float>& k, const std::vector<float>& v,
                                    int64_t kv_stride, int64_t n_q, int64_t n_k, int64_t hd,
                                    double scale, bool causal, int64_t q_pos0) {
  std::vector<double> out(size_t(n_q * hd), 0.0);
  for (int64_t i = 0; i < n_q; ++i) {
    const int64_t visible = causal ? std::min(n_k, q_pos0 + i + 1) : n_k;
    std::vector<double> scores(static_cast<size_t>(visible));
    double max_s = -INFINITY;
    for (int64_t j = 0; j < visible; ++j) {
      double dot = 0;
      for (int64_t d = 0; d < hd; ++d) dot += double(q[i * q_stride + d]) * k[j * kv_stride + d];
      scores[j] = dot * scale;
      max_s = std::max(max_s, scores[j]);
    }
    double sum = 0;
    for (double& s : scores) sum += (s = std::exp(s - max_s));
    for (int64_t j = 0; j < visible; ++j) {
      for (int64_t d = 0; d < hd; ++d) out[i * hd + d] += scores[j] / sum * v[j * kv_stride + d];
    }
  }
  return out;
}

struct AttentionCase {
  int64_t n_q, n_k, head_dim;
  bool causal;
  int64_t q_pos0;
};

class TiledAttention : public ::testing::TestWithParam<AttentionCase> {};

TEST_P(TiledAttention, EqualsNaiveFullSoftmax) {
  const AttentionCase c = GetParam();
  // Strided rows (as heads inside a [rows, heads * head_dim] buffer) with a large score range,
  // so the running maximum changes from one tile to the next.
  const int64_t q_stride = 3 * c.head_dim, kv_stride = 2 * c.head_dim + 1;
  const auto q = random_values(size_t(c.n_q * q_stride), 1, 3.0f);
  const auto k = random_values(size_t(c.n_k * kv_stride), 2, 3.0f);
  const auto v = random_values(size_t(c.n_k * kv_stride), 3);
  const float scale = 1.0f / std::sqrt(float(c.head_dim));
  std::vector<float> out(size_t(c.n_q * c.head_dim));
  attention_f32(q.data(), q_stride, k.data(), v.data(), kv_stride, out.data(), c.head_dim, c.n_q,
                c.n_k, c.head_dim, scale, c.causal, c.q_pos0);
  const auto ref = naive_attention(q, q_stride, k, v, kv_stride, c.n_q, c.n_k, c.head_dim, scale,
                                   c.causal, c.q_pos0);
  // Scores reach ~30 here, where one f32 ulp of a score is ~2e-6 of relative weight.
  for (size_t i = 0; i < out.size(); ++i) ASSERT_NEAR(out[i], ref[i], 1e-5) << "element " << i;
}

INSTANTIATE_TEST_SUITE_P(
    Shapes, TiledAttention,
    ::testing::Values(AttentionCase{1, 1, 8, false, 0}, AttentionCase{5, 63, 16, false, 0},
                      AttentionCase{7, 64, 16, false, 0}, AttentionCase{3, 65, 8, false, 0},
                      AttentionCase{9, 300, 64, false, 0}, AttentionCase{70, 70, 16, true, 0},
                      AttentionCase{1, 130, 16, true, 129}, AttentionCase{4, 200, 8, true, 196},
                      // Blocked path: whole and partial query blocks, key tiles cut by n_k and by
                      // the causal limit, head_dim of 1..4 vectors per chunk and two chunks.
                      AttentionCase{16, 1, 64, false, 0}, AttentionCase{19, 77, 64, false, 0},
                      AttentionCase{70, 70, 128, true, 0}, AttentionCase{18, 150, 80, true, 132},
                      AttentionCase{33, 200, 48, false, 0}, AttentionCase{21, 129, 32, true, 108}),
    [](const ::testing::TestParamInfo<AttentionCase>& info) {
      const AttentionCase& c = info.param;
      std::string name = "q";
      name.append(std::to_string(c.n_q)).append("_k").append(std::to_string(c.n_k));
      name.append("_d").append(std::to_string(c.head_dim));
      if (c.causal) name.append("_causal_at").append(std::to_string(c.q_pos0));
      return name;
    });

TEST(Ops, AttentionMemoryDoesNotGrowWithKeys) {
  // 7,744 keys (a 1408x1408 image): the result must still be a proper convex combination of v.
  const int64_t n = 7744, hd = 8;
  const auto q = random_values(size_t(2 * hd), 4);
  const auto k = random_values(size_t(n * hd), 5);
  std::vector<float> v(size_t(n * hd), 2.5f);
  std::vector<float> out(size_t(2 * hd));
  attention_f32(q.data(), hd, k.data(), v.data(), hd, out.data(), hd, 2, n, hd, 0.35f, false, 0);
  for (float x : out) EXPECT_NEAR(x, 2.5f, 1e-5);
}

TEST(Ops, MatmulMatchesDouble) {
  const int64_t M = 3, N = 5, K = 37;
  const auto x = random_values(size_t(M * K), 6), w = random_values(size_t(N * K), 7);
  const auto b = random_values(size_t(N), 8);
  std::vector<float> y(size_t(M * N)), y_bf16(size_t(M * N));
  matmul_f32(x.data(), w.data(), b.data(), y.data(), M, N, K);
  std::vector<uint16_t> wb(w.size());
  for (size_t i = 0; i < w.size(); ++i) wb[i] = f32_to_bf16(w[i]);
  matmul_bf16w(x.data(), wb.data(), nullptr, y_bf16.data(), M, N, K);
  for (int64_t m = 0; m < M; ++m) {
    for (int64_t n = 0; n < N; ++n) {
      double ref = b[n], ref_bf16 = 0;
      for (int64_t kk = 0; kk < K; ++kk) {
        ref += double(x[m * K + kk]) * w[n * K + kk];
        ref_bf16 += double(x[m * K + kk]) * bf16_to_f32(wb[n * K + kk]);
      }
      EXPECT_NEAR(y[m * N + n], ref, 1e-5);
      EXPECT_NEAR(y_bf16[m * N + n], ref_bf16, 1e-5);
    }
  }
}

TEST(Ops, NormsMatchDouble) {
  const int64_t rows = 3, dim = 19;
  const auto x = random_values(size_t(rows * dim), 9, 2.0f);
  const auto w = random_values(size_t(dim), 10), b = random_values(size_t(dim), 11);
  std::vector<float> rms(x.size()), ln(x.size());
  rmsnorm(x.data(), w.data(), rms.data(), rows, dim, 1e-6f);
  layernorm(x.data(), w.data(), b.data(), ln.data(), rows, dim, 1e-6f);
  for (int64_t r = 0; r < rows; ++r) {
    double sq = 0, mean = 0, var = 0;
    for (int64_t i = 0; i < dim; ++i) {
      sq += double(x[r * dim + i]) * x[r * dim + i];
      mean += x[r * dim + i];
    }
    mean /= dim;
    for (int64_t i = 0; i < dim; ++i) var += (x[r * dim + i] - mean) * (x[r * dim + i] - mean);
    var /= dim;
    for (int64_t i = 0; i < dim; ++i) {
      EXPECT_NEAR(rms[r * dim + i], w[i] * x[r * dim + i] / std::sqrt(sq / dim + 1e-6), 1e-6);
      EXPECT_NEAR(ln[r * dim + i], (x[r * dim + i] - mean) / std::sqrt(var + 1e-6) * w[i] + b[i],
                  1e-6);
    }
  }
}

TEST(Ops, Activations) {
  std::vector<float> x = {-3.0f, -1.0f, 0.0f, 0.5f, 1.0f, 4.0f};
  std::vector<float> tanh_g = x, erf_g = x, silu_v = x, prod(x.size());
  gelu_tanh(tanh_g.data(), int64_t(x.size()));
  gelu_erf(erf_g.data(), int64_t(x.size()));
  silu(silu_v.data(), int64_t(x.size()));
  silu_mul(x.data(), x.data(), prod.data(), int64_t(x.size()));
  for (size_t i = 0; i < x.size(); ++i) {
    const double v = x[i];
    const double t = 0.5 * v * (1 + std::tanh(std::sqrt(2 / M_PI) * (v + 0.044715 * v * v * v)));
    EXPECT_NEAR(tanh_g[i], t, 1e-6);
    EXPECT_NEAR(erf_g[i], 0.5 * v * (1 + std::erf(v / std::sqrt(2.0))), 1e-6);
    EXPECT_NEAR(silu_v[i], v / (1 + std::exp(-v)), 1e-6);
    EXPECT_NEAR(prod[i], v * v / (1 + std::exp(-v)), 1e-5);
  }
  // The two GELUs differ: the merger must use the exact one.
  EXPECT_GT(std::fabs(tanh_g[0] - erf_g[0]), 1e-4);
}

TEST(Ops, SoftmaxAndRotateHalf) {
  std::vector<float> s = {1000.0f, 999.0f, -5.0f};
  softmax(s.data(), 3);
  EXPECT_NEAR(s[0], 1 / (1 + std::exp(-1.0)), 1e-6);
  EXPECT_NEAR(s[0] + s[1] + s[2], 1.0, 1e-6);
  std::vector<float> x = {1, 2, 3, 4}, cos = {0.5f, 0.25f, 0.5f, 0.25f},
                     sin = {0.1f, 0.2f, 0.1f, 0.2f};
  rope_rotate_half(x.data(), cos.data(), sin.data(), 4);
  EXPECT_FLOAT_EQ(x[0], 1 * 0.5f - 3 * 0.1f);
  EXPECT_FLOAT_EQ(x[1], 2 * 0.25f - 4 * 0.2f);
  EXPECT_FLOAT_EQ(x[2], 3 * 0.5f + 1 * 0.1f);
  EXPECT_FLOAT_EQ(x[3], 4 * 0.25f + 2 * 0.2f);
}

TEST(Ops, HalfConversions) {
  EXPECT_EQ(bf16_to_f32(0x3F80), 1.0f);
  EXPECT_EQ(f32_to_bf16(1.0f), 0x3F80);
  EXPECT_EQ(f32_to_bf16(1.00390625f), 0x3F80);  // tie below: to even
  EXPECT_EQ(f32_to_bf16(1.01171875f), 0x3F82);  // tie above: to even
  EXPECT_TRUE(std::isnan(bf16_to_f32(f32_to_bf16(NAN))));
  EXPECT_EQ(f16_to_f32(0x3C00), 1.0f);
  EXPECT_EQ(f16_to_f32(0x0001), 5.9604644775390625e-08f);
  EXPECT_EQ(f16_to_f32(0xFBFF), -65504.0f);
  EXPECT_EQ(f32_to_f16(65504.0f), 0x7BFF);
  EXPECT_EQ(f32_to_f16(1e6f), 0x7C00);
  EXPECT_EQ(f32_to_f16(-2.0f), 0xC000);
  EXPECT_EQ(f32_to_f16(5.9604644775390625e-08f), 0x0001);
  for (uint32_t h = 0; h < 0x7C00; ++h) {
    ASSERT_EQ(f32_to_f16(f16_to_f32(uint16_t(h))), h) << h;
  }
}

}  // namespace
}  // namespace taihri::kernels
