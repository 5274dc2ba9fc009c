// The dispatched f32 ops against their scalar twins (kernels/ops_generic.h), one case per ISA
// path (paths this CPU lacks are skipped), on lengths that leave vector tails.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "kernels/attention_q8.h"
#include "kernels/dispatch.h"
#include "kernels/ops.h"
#include "kernels/ops_generic.h"
#include "tests/kernels/kernel_cases.h"

namespace taihri::kernels {
namespace {

std::vector<float> values(size_t n, uint32_t seed, float scale = 2.0f) { return random_values(n, seed, scale); }

void expect_close(const std::vector<float>& got, const std::vector<float>& want, float rel, float abs,
                  const char* what, Isa isa) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < got.size(); ++i) {
    ASSERT_NEAR(got[i], want[i], abs + rel * std::fabs(want[i])) << what << " " << isa_name(isa) << " i=" << i;
  }
}

const int64_t kLengths[] = {1, 7, 33, 100, 1000};

class EveryIsa : public ::testing::TestWithParam<Isa> {
 protected:
  void SetUp() override { TAIHRI_USE_ISA_OR_SKIP(GetParam()); }
  IsaGuard guard_;
};

TEST_P(EveryIsa, ElementwiseOps) {
  const Isa isa = GetParam();
  for (int64_t n : kLengths) {
    const std::vector<float> x = values(size_t(n), uint32_t(n));
    const std::vector<float> u = values(size_t(n), uint32_t(n) + 1);
    using Unary = void (*)(float*, int64_t);
    const struct { const char* name; Unary simd, generic; } unary[] = {
        {"gelu_tanh", gelu_tanh, gelu_tanh_generic},
        {"gelu_erf", gelu_erf, gelu_erf_generic},
        {"silu", silu, silu_generic},
        {"softmax", softmax, softmax_generic},
    };
    for (const auto& op : unary) {
      std::vector<float> a = x, b = x;
      op.simd(a.data(), n);
      op.generic(b.data(), n);
      expect_close(a, b, 4e-6f, 1e-7f, op.name, isa);
    }
    std::vector<float> a(x.size()), b(x.size());
    silu_mul(x.data(), u.data(), a.data(), n);
    silu_mul_generic(x.data(), u.data(), b.data(), n);
    expect_close(a, b, 4e-6f, 1e-7f, "silu_mul", isa);
    a = x;
    b = x;
    add_inplace(a.data(), u.data(), n);
    add_inplace_generic(b.data(), u.data(), n);
    EXPECT_EQ(a, b) << isa_name(isa);
  }
}

TEST_P(EveryIsa, ExpMinusMaxMatchesItsTwinAndLibm) {
  const Isa isa = GetParam();
  for (int64_t n : kLengths) {
    // Scores of attention's range and far below it: e^t down to the floor, at t = -87.
    std::vector<float> x = values(size_t(n), uint32_t(n) + 3, 40.0f);
    if (n > 1) x[1] = x[0] - 200.0f;
    std::vector<float> a = x, b = x;
    const float sum_a = exp_minus_max(a.data(), n);
    const float sum_b = exp_minus_max_generic(b.data(), n);
    const float max_v = *std::max_element(x.begin(), x.end());
    double sum_libm = 0.0;
    for (int64_t i = 0; i < n; ++i) {
      const double t = std::max(double(x[size_t(i)] - max_v), double(kExpFloor));
      const double want = std::exp(t);
      sum_libm += want;
      ASSERT_NEAR(b[size_t(i)], want, 6e-6 * want) << "generic t=" << t;
      ASSERT_NEAR(a[size_t(i)], b[size_t(i)], 1e-6f * b[size_t(i)]) << isa_name(isa) << " t=" << t;
    }
    EXPECT_NEAR(sum_a, sum_b, 1e-5f * sum_b) << isa_name(isa);
    EXPECT_NEAR(sum_b, sum_libm, 1e-5 * sum_libm);
    EXPECT_EQ(*std::max_element(a.begin(), a.end()), 1.0f) << isa_name(isa);
  }
  EXPECT_EQ(exp_minus_max(nullptr, 0), 0.0f);
}

TEST_P(EveryIsa, NormsAndRope) {
  const Isa isa = GetParam();
  for (int64_t dim : kLengths) {
    const int64_t rows = 3;
    const std::vector<float> x = values(size_t(rows * dim), 5), w = values(size_t(dim), 6), bias = values(size_t(dim), 7);
    std::vector<float> a(x.size()), b(x.size());
    rmsnorm(x.data(), w.data(), a.data(), rows, dim, 1e-6f);
    rmsnorm_generic(x.data(), w.data(), b.data(), rows, dim, 1e-6f);
    expect_close(a, b, 2e-5f, 1e-6f, "rmsnorm", isa);
    layernorm(x.data(), w.data(), bias.data(), a.data(), rows, dim, 1e-6f);
    layernorm_generic(x.data(), w.data(), bias.data(), b.data(), rows, dim, 1e-6f);
    expect_close(a, b, 2e-5f, 2e-5f, "layernorm", isa);
  }
  for (int64_t head_dim : {2, 64, 72, 128}) {
    std::vector<float> a = values(size_t(head_dim), 8), b = a;
    const std::vector<float> c = values(size_t(head_dim), 9, 1.0f), s = values(size_t(head_dim), 10, 1.0f);
    rope_rotate_half(a.data(), c.data(), s.data(), head_dim);
    rope_rotate_half_generic(b.data(), c.data(), s.data(), head_dim);
    expect_close(a, b, 1e-6f, 1e-6f, "rope", isa);
  }
}

TEST_P(EveryIsa, Attention) {
  const Isa isa = GetParam();
  // Few queries (row by row; without the causal mask, rows that share every key: blocks of up
  // to 4 rows, keys in blocks of the vector width and a ragged rest) and many (blocks of 4
  // with a partial one), head_dim a multiple of 16 or not, one query (decode), one key.
  struct Shape {
    int64_t n_q, n_k, head_dim, stride;
  };
  for (const Shape sh : {Shape{5, 150, 72, 80}, Shape{21, 130, 64, 192}, Shape{16, 70, 128, 128},
                         Shape{18, 90, 72, 80}, Shape{1, 40, 64, 64}, Shape{2, 1, 128, 128},
                         Shape{3, 33, 20, 24}, Shape{4, 300, 128, 256}})
  for (bool causal : {false, true}) {
    const int64_t n_q = sh.n_q, n_k = sh.n_k, head_dim = sh.head_dim, stride = sh.stride;
    const std::vector<float> q = values(size_t(n_q * stride), 1, 0.5f), k = values(size_t(n_k * stride), 2, 0.5f),
                             v = values(size_t(n_k * stride), 3);
    std::vector<float> a(size_t(n_q * head_dim)), b(a.size());
    const float scale = 1.0f / std::sqrt(float(head_dim));
    attention_f32(q.data(), stride, k.data(), v.data(), stride, a.data(), head_dim, n_q, n_k, head_dim, scale, causal, n_k - n_q);
    attention_f32_generic(q.data(), stride, k.data(), v.data(), stride, b.data(), head_dim, n_q, n_k, head_dim, scale, causal,
                          n_k - n_q);
    expect_close(a, b, 1e-5f, 1e-5f, causal ? "attention causal" : "attention", isa);
    // The same over an f16 cache: the SIMD path against its twin on the same f16 values, and
    // within f16's rounding of the f32 attention.
    std::vector<uint16_t> k16(k.size()), v16(v.size());
    f32_to_f16_row_generic(k.data(), k16.data(), int64_t(k.size()));
    f32_to_f16_row_generic(v.data(), v16.data(), int64_t(v.size()));
    std::vector<float> c(a.size());
    attention_f16kv(q.data(), stride, k16.data(), v16.data(), stride, c.data(), head_dim, n_q, n_k, head_dim, scale,
                    causal, n_k - n_q);
    attention_f16kv_generic(q.data(), stride, k16.data(), v16.data(), stride, a.data(), head_dim, n_q, n_k, head_dim,
                            scale, causal, n_k - n_q);
    expect_close(c, a, 1e-5f, 1e-5f, causal ? "attention_f16kv causal" : "attention_f16kv", isa);
    expect_close(c, b, 2e-3f, 4e-3f, "attention_f16kv against f32", isa);
  }
}

double relative_rms(const std::vector<float>& got, const std::vector<float>& want) {
  double num = 0, den = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    num += (double(got[i]) - want[i]) * (double(got[i]) - want[i]);
    den += double(want[i]) * want[i];
  }
  return std::sqrt(num / den);
}

// The ViT's int8 attention against the f32 reference: within the int8 rounding of q, k, the
// probabilities and v (2% of the output's RMS; 0.6-0.7% measured), not exact (it does round),
// and on every ISA within 0.1% of the generic path's (the products are exact integers; the
// softmax's exp and the probabilities' rounding may differ in the last bits). Shapes: one query
// and one key, head_dim and key counts off the 32-block, query counts across the 64-row passes.
TEST_P(EveryIsa, Int8AttentionTracksTheF32One) {
  struct Shape {
    int64_t n_q, n_k, head_dim, stride;
  };
  for (const Shape sh : {Shape{1, 1, 64, 64}, Shape{5, 33, 72, 80}, Shape{70, 130, 64, 192}, Shape{129, 400, 64, 64}}) {
    const std::vector<float> q = values(size_t(sh.n_q * sh.stride), 11, 0.5f),
                             k = values(size_t(sh.n_k * sh.stride), 12, 0.5f), v = values(size_t(sh.n_k * sh.stride), 13);
    const float scale = 1.0f / std::sqrt(float(sh.head_dim));
    std::vector<float> reference(size_t(sh.n_q * sh.head_dim)), generic(reference.size());
    attention_f32_generic(q.data(), sh.stride, k.data(), v.data(), sh.stride, reference.data(), sh.head_dim, sh.n_q,
                          sh.n_k, sh.head_dim, scale, false, 0);
    set_isa(Isa::Generic);
    attention_q8(q.data(), sh.stride, k.data(), v.data(), sh.stride, generic.data(), sh.head_dim, sh.n_q, sh.n_k,
                 sh.head_dim, scale);
    const double error = relative_rms(generic, reference);
    EXPECT_LT(error, 0.02) << sh.n_q << "x" << sh.n_k;
    if (sh.n_k > 1) {
      EXPECT_GT(error, 1e-4) << "nothing was rounded";
    }
    const Isa isa = GetParam();
    set_isa(isa);
    std::vector<float> got(reference.size());
    attention_q8(q.data(), sh.stride, k.data(), v.data(), sh.stride, got.data(), sh.head_dim, sh.n_q, sh.n_k,
                 sh.head_dim, scale);
    EXPECT_LT(relative_rms(got, generic), 1e-3) << isa_name(isa) << " " << sh.n_q << "x" << sh.n_k;
  }
}

TEST_P(EveryIsa, F16RowConversionRoundsLikeTheScalarOne) {
  // Normal values, ties at every exponent, subnormals, the overflow boundary and infinities.
  std::vector<float> x = values(1000, 9, 30.0f);
  for (int e = -26; e <= 16; ++e) {
    const float p = std::ldexp(1.0f, e);
    for (float m : {1.0f, 1.0f + 1.0f / 2048, 1.0f + 3.0f / 2048, 1.5f, 1.999f}) {
      x.push_back(p * m);
      x.push_back(-p * m);
    }
  }
  for (float v : {65504.0f, 65519.0f, 65520.0f, 70000.0f, 5.96e-8f, 2.98e-8f, 2.99e-8f, 0.0f, -0.0f,
                  std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()}) {
    x.push_back(v);
  }
  x.push_back(std::numeric_limits<float>::quiet_NaN());
  const Isa isa = GetParam();
  for (int64_t n : {int64_t(x.size()), int64_t(1), int64_t(17)}) {
    const float* src = x.data() + x.size() - size_t(n);
    std::vector<uint16_t> a(x.size()), b(x.size());
    f32_to_f16_row(src, a.data(), n);
    f32_to_f16_row_generic(src, b.data(), n);
    for (int64_t i = 0; i < n; ++i) {
      if (std::isnan(src[i])) {
        EXPECT_TRUE(std::isnan(f16_to_f32(a[size_t(i)]))) << isa_name(isa);
      } else {
        ASSERT_EQ(a[size_t(i)], b[size_t(i)]) << isa_name(isa) << " value " << src[i];
      }
    }
  }
}

TEST_P(EveryIsa, RowMajorMatmuls) {
  const Isa isa = GetParam();
  const int64_t M = 3, N = 19, K = 77;
  const std::vector<float> x = values(size_t(M * K), 1), w = values(size_t(N * K), 2), bias = values(size_t(N), 3);
  std::vector<uint16_t> wb(w.size());
  for (size_t i = 0; i < w.size(); ++i) wb[i] = f32_to_bf16(w[i]);
  std::vector<float> a(size_t(M * N)), b(a.size());
  // Both round K times; the operands are ~N(0, 2), so |sum| terms are ~4 each.
  const float tol = 2.0f * float(K) * 6e-8f * 4.0f * float(K);
  matmul_f32(x.data(), w.data(), bias.data(), a.data(), M, N, K);
  matmul_f32_generic(x.data(), w.data(), bias.data(), b.data(), M, N, K);
  expect_close(a, b, 0.0f, tol, "matmul_f32", isa);
  matmul_bf16w(x.data(), wb.data(), bias.data(), a.data(), M, N, K);
  matmul_bf16w_generic(x.data(), wb.data(), bias.data(), b.data(), M, N, K);
  expect_close(a, b, 0.0f, tol, "matmul_bf16w", isa);
}

// The blocked row-major products (several activation and weight rows at a time, blocks of rows
// that stay in L2) give every output the bits of a one-output call, which is one dot(): shapes
// with odd rows, a ragged last group of weight rows, K off the vector width, and at K = 3,000
// several row blocks (the last one short).
TEST_P(EveryIsa, RowMajorMatmulsGiveEachOutputTheBitsOfOneDot) {
  const Isa isa = GetParam();
  struct Shape {
    int64_t M, N, K;
  };
  for (const Shape sh : {Shape{1, 1, 5}, Shape{3, 19, 77}, Shape{45, 9, 3000}}) {
    const std::vector<float> x = values(size_t(sh.M * sh.K), 21), w = values(size_t(sh.N * sh.K), 22),
                             bias = values(size_t(sh.N), 23);
    std::vector<uint16_t> wb(w.size());
    for (size_t i = 0; i < w.size(); ++i) wb[i] = f32_to_bf16(w[i]);
    std::vector<float> y(size_t(sh.M * sh.N)), yb(y.size());
    matmul_f32(x.data(), w.data(), bias.data(), y.data(), sh.M, sh.N, sh.K);
    matmul_bf16w(x.data(), wb.data(), bias.data(), yb.data(), sh.M, sh.N, sh.K);
    for (int64_t m = 0; m < sh.M; ++m) {
      for (int64_t n = 0; n < sh.N; ++n) {
        float one = 0.0f, one_bf16 = 0.0f;
        matmul_f32(x.data() + m * sh.K, w.data() + n * sh.K, bias.data() + n, &one, 1, 1, sh.K);
        matmul_bf16w(x.data() + m * sh.K, wb.data() + n * sh.K, bias.data() + n, &one_bf16, 1, 1, sh.K);
        ASSERT_EQ(y[size_t(m * sh.N + n)], one) << isa_name(isa) << " f32 " << sh.M << "x" << sh.N << "x" << sh.K
                                               << " at " << m << "," << n;
        ASSERT_EQ(yb[size_t(m * sh.N + n)], one_bf16) << isa_name(isa) << " bf16 at " << m << "," << n;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Ops, EveryIsa, ::testing::ValuesIn(architecture_isas()),
                         [](const ::testing::TestParamInfo<Isa>& info) { return std::string(isa_name(info.param)); });

}  // namespace
}  // namespace taihri::kernels
