// Matmul kernels, one case per weight format x ISA path (x shape): every ISA path against the
// generic twin (exactly for q8_0/q4_0, within a magnitude-derived bound for f32/bf16), the generic
// path against an independent double-precision reference, on awkward shapes (M = 1..7 and 64, K
// off the block, ragged N). Paths this CPU lacks are skipped.
#include <gtest/gtest.h>

#include <cmath>
#include <regex>
#include <string>
#include <vector>

#include "kernels/dispatch.h"
#include "kernels/formats.h"
#include "kernels/matmul.h"
#include "kernels/ops.h"
#include "kernels/thread_pool.h"
#include "taihri/error.h"
#include "tests/kernels/kernel_cases.h"

namespace taihri::kernels {
namespace {

struct Shape {
  int64_t N, K;
};
// N: one to seven groups of 16 rows, so one-row tiles of 1..4 groups and ragged groups occur.
const Shape kShapes[] = {{16, 32}, {37, 50}, {70, 257}, {33, 96}, {48, 1}, {30, 64}, {100, 40}};
const int64_t kRows[] = {1, 2, 3, 4, 7, 64};

std::string shape_label(const Shape& s) { return "N" + std::to_string(s.N) + "_K" + std::to_string(s.K); }

// One weight format on one ISA path, over one weight shape.
struct ShapeCase {
  WeightFormat format;
  Isa isa;
  Shape shape;
};

std::vector<ShapeCase> shape_cases(const std::vector<Isa>& isas) {
  std::vector<ShapeCase> out;
  for (WeightFormat f : all_formats()) {
    for (Isa isa : isas) {
      for (const Shape& s : kShapes) out.push_back({f, isa, s});
    }
  }
  return out;
}

std::string shape_case_name(const ::testing::TestParamInfo<ShapeCase>& info) {
  return format_label(info.param.format) + "_" + isa_name(info.param.isa) + "_" + shape_label(info.param.shape);
}

// One weight format on one ISA path (the shapes are the test's own).
struct PathCase {
  WeightFormat format;
  Isa isa;
};

std::vector<PathCase> path_cases(const std::vector<WeightFormat>& formats) {
  std::vector<PathCase> out;
  for (WeightFormat f : formats) {
    for (Isa isa : architecture_isas()) out.push_back({f, isa});
  }
  return out;
}

std::string path_case_name(const ::testing::TestParamInfo<PathCase>& info) {
  return format_label(info.param.format) + "_" + isa_name(info.param.isa);
}

std::vector<float> run_matmul(const std::vector<float>& x, int64_t M, const PackedWeight& w,
                              const Epilogue& ep = {}, ThreadPool* pool = nullptr) {
  const int64_t cols = ep.act == Activation::SiluMul ? w.rows() / 2 : w.rows();
  std::vector<float> y(size_t(M * cols), -1.0f);
  matmul(x.data(), M, w.cols(), w, y.data(), ep, pool);
  return y;
}

// sum_k |x[m,k]| * |w[n,k]| over the dequantized operands: the scale of the rounding error.
std::vector<double> magnitudes(const std::vector<float>& x, const std::vector<float>& w, int64_t M,
                               int64_t N, int64_t K) {
  std::vector<double> out(size_t(M * N));
  for (int64_t m = 0; m < M; ++m) {
    for (int64_t n = 0; n < N; ++n) {
      double s = 0;
      for (int64_t k = 0; k < K; ++k) s += std::fabs(double(x[m * K + k]) * w[n * K + k]);
      out[size_t(m * N + n)] = s;
    }
  }
  return out;
}

class MatmulShapes : public ::testing::TestWithParam<ShapeCase> {
 protected:
  IsaGuard guard_;
};

TEST_P(MatmulShapes, MatchesGeneric) {
  const auto& [f, isa, s] = GetParam();
  if (!isa_supported(isa)) GTEST_SKIP() << isa_name(isa) << " is not supported here";
  const std::vector<float> wf = random_values(size_t(s.N * s.K), 7);
  const PackedWeight w = PackedWeight::quantize(f, wf.data(), s.N, s.K);
  for (int64_t M : kRows) {
    const std::vector<float> x = random_values(size_t(M * s.K), 11 + uint32_t(M));
    set_isa(Isa::Generic);
    const std::vector<float> ref = run_matmul(x, M, w);
    const std::vector<double> mag = magnitudes(x, wf, M, s.N, s.K);
    set_isa(isa);
    const std::vector<float> y = run_matmul(x, M, w);
    for (size_t i = 0; i < y.size(); ++i) {
      SCOPED_TRACE(std::string(format_name(f)) + " " + isa_name(isa) + " M=" + std::to_string(M) +
                   " N=" + std::to_string(s.N) + " K=" + std::to_string(s.K) + " i=" + std::to_string(i));
      if (is_integer(f)) {
        ASSERT_EQ(y[i], ref[i]);
      } else {
        // Both sums round at most K times; bf16 activations (vdpbf16ps) add 2^-8 relative.
        const double rel =
            isa == Isa::Avx512Bf16 && f == WeightFormat::BF16 ? 1.0 / 128 : 2.0 * double(s.K) * 6e-8;
        ASSERT_LE(std::fabs(double(y[i]) - ref[i]), rel * mag[i] * 1.3 + 1e-30);
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(EveryIsa, MatmulShapes, ::testing::ValuesIn(shape_cases(architecture_isas())),
                         shape_case_name);

// The weights of w as f32, unpacked through the plain format.
std::vector<float> dequantized(const PackedWeight& w) {
  const int64_t N = w.rows(), K = w.cols(), blocks = q_blocks(K);
  std::vector<float> out(size_t(N * K));
  switch (w.format()) {
    case WeightFormat::Q8_0: {
      std::vector<BlockQ8_0> plain(size_t(N * blocks));
      unpack_rows16(w.format(), w.data(), N, K, plain.data());
      for (int64_t n = 0; n < N; ++n) dequantize_row_q8_0(&plain[size_t(n * blocks)], K, &out[size_t(n * K)]);
      break;
    }
    case WeightFormat::Q4_0: {
      std::vector<BlockQ4_0> plain(size_t(N * blocks));
      unpack_rows16(w.format(), w.data(), N, K, plain.data());
      for (int64_t n = 0; n < N; ++n) dequantize_row_q4_0(&plain[size_t(n * blocks)], K, &out[size_t(n * K)]);
      break;
    }
    case WeightFormat::BF16: {
      std::vector<uint16_t> plain(out.size());
      unpack_rows16(w.format(), w.data(), N, K, plain.data());
      for (size_t i = 0; i < plain.size(); ++i) out[i] = bf16_to_f32(plain[i]);
      break;
    }
    case WeightFormat::F32: unpack_rows16(w.format(), w.data(), N, K, out.data()); break;
  }
  return out;
}

// x [M, K] as the kernels of format f see it: through the activation quantizer for q8_0/q4_0,
// rounded to bf16 for a bf16 weight on avx512bf16 (vdpbf16ps).
std::vector<float> seen_activations(const std::vector<float>& x, int64_t M, int64_t K, WeightFormat f) {
  if (f == WeightFormat::BF16 && active_isa() == Isa::Avx512Bf16) {
    std::vector<float> out(x.size());
    for (size_t i = 0; i < x.size(); ++i) out[i] = bf16_to_f32(f32_to_bf16(x[i]));
    return out;
  }
  if (!is_integer(f)) return x;
  std::vector<float> out(x.size());
  QuantizedActivations qa;
  qa.quantize(x.data(), M, K);
  const int64_t blocks = q_blocks(K);
  for (int64_t m = 0; m < M; ++m) {
    for (int64_t k = 0; k < K; ++k) {
      out[size_t(m * K + k)] = float(qa.q()[m * blocks * kQBlock + k]) * qa.scales()[m * blocks + k / kQBlock];
    }
  }
  return out;
}

// Checks y [M, N] against x · wᵀ in double precision on the operands the kernels see.
void expect_double_reference(const std::vector<float>& y, const std::vector<float>& x, int64_t M,
                             const PackedWeight& w, const std::string& what) {
  const int64_t N = w.rows(), K = w.cols();
  const std::vector<float> wdq = dequantized(w), xdq = seen_activations(x, M, K, w.format());
  const std::vector<double> mag = magnitudes(xdq, wdq, M, N, K);
  for (int64_t m = 0; m < M; ++m) {
    for (int64_t n = 0; n < N; ++n) {
      double ref = 0;
      for (int64_t k = 0; k < K; ++k) ref += double(xdq[size_t(m * K + k)]) * wdq[size_t(n * K + k)];
      ASSERT_NEAR(y[size_t(m * N + n)], ref, 2e-6 * double(K + 8) * mag[size_t(m * N + n)] + 1e-30)
          << what << " " << format_name(w.format()) << " M=" << M << " N=" << N << " K=" << K << " n=" << n;
    }
  }
}

// The generic q8_0/q4_0 path against double precision on the dequantized operands: checks the
// packing, the unsigned-weight offsets and the activation quantization, independently.
class GenericMatmulShapes : public MatmulShapes {};

TEST_P(GenericMatmulShapes, MatchesDoubleReference) {
  const auto& [f, isa, s] = GetParam();
  set_isa(isa);
  const std::vector<float> wf = random_values(size_t(s.N * s.K), 3);
  const PackedWeight w = PackedWeight::quantize(f, wf.data(), s.N, s.K);
  for (int64_t M : {int64_t(1), int64_t(3)}) {
    const std::vector<float> x = random_values(size_t(M * s.K), 5);
    expect_double_reference(run_matmul(x, M, w), x, M, w, "generic");
  }
}

INSTANTIATE_TEST_SUITE_P(Generic, GenericMatmulShapes, ::testing::ValuesIn(shape_cases({Isa::Generic})),
                         shape_case_name);

class MatmulPaths : public ::testing::TestWithParam<PathCase> {
 protected:
  void SetUp() override { TAIHRI_USE_ISA_OR_SKIP(GetParam().isa); }
  IsaGuard guard_;
};

// A one-row product over many tasks, as decode runs it: each task hands its tile slots separate
// runs of groups (151 groups, the last ragged, in tasks of 8 and a last of 7), so a column put in
// the wrong place, or a group computed twice or never, shows against the reference.
TEST_P(MatmulPaths, OneRowOverManyTasksMatchesDoubleReference) {
  const auto& [f, isa] = GetParam();
  ThreadPool pool(2);
  const int64_t N = 16 * 150 + 7, K = 96, H = 16 * 75 + 3;
  const std::vector<float> wf = random_values(size_t(N * K), 51);
  const std::vector<float> x = random_values(size_t(K), 52);
  const PackedWeight w = PackedWeight::quantize(f, wf.data(), N, K);
  const std::vector<float> y = run_matmul(x, 1, w, {}, &pool);
  expect_double_reference(y, x, 1, w, isa_name(isa));

  // SiLU(gate) * up from two weights in pairs of groups, against the plain products.
  if (!is_integer(f)) return;
  const PackedWeight gate = PackedWeight::quantize(f, wf.data(), H, K);
  const PackedWeight up = PackedWeight::quantize(f, wf.data() + H * K, H, K);
  QuantizedActivations xq;
  xq.quantize(x.data(), 1, K);
  const size_t h = static_cast<size_t>(H);
  std::vector<float> fused(h), g(h), u(h), want(h);
  matmul_silu_mul(xq, gate, up, nullptr, nullptr, fused.data(), &pool);
  matmul(xq, gate, g.data());
  matmul(xq, up, u.data());
  expect_double_reference(g, x, 1, gate, "gate");
  silu_mul(g.data(), u.data(), want.data(), H);
  for (int64_t i = 0; i < H; ++i) {
    ASSERT_NEAR(fused[size_t(i)], want[size_t(i)], 1e-6f * (1 + std::fabs(want[size_t(i)])))
        << isa_name(isa) << " " << format_name(f) << " column " << i;
  }
}

TEST_P(MatmulPaths, ThreadedEqualsSingleThreaded) {
  const auto& [f, isa] = GetParam();
  ThreadPool pool(3);
  const int64_t N = 300, K = 200;
  const std::vector<float> wf = random_values(size_t(N * K), 1);
  const PackedWeight w = PackedWeight::quantize(f, wf.data(), N, K);
  for (int64_t M : {int64_t(1), int64_t(4), int64_t(130)}) {
    const std::vector<float> x = random_values(size_t(M * K), 2);
    EXPECT_EQ(run_matmul(x, M, w), run_matmul(x, M, w, {}, &pool)) << isa_name(isa);
  }
}

TEST_P(MatmulPaths, Epilogues) {
  const auto& [f, isa] = GetParam();
  // H = 48: three [gate, up] pairs, so one-row tiles hold two pairs and then one.
  for (const auto& [M, H] : {std::pair<int64_t, int64_t>{5, 32}, {1, 48}, {3, 48}}) {
    const int64_t K = 70;
    const std::vector<float> wf = random_values(size_t(2 * H * K), 4);
    const std::vector<float> bias = random_values(size_t(2 * H), 5);
    const std::vector<float> x = random_values(size_t(M * K), 6);
    const PackedWeight w = PackedWeight::quantize(f, wf.data(), 2 * H, K);
    const std::vector<float> raw = run_matmul(x, M, w);
    std::vector<float> with_bias = raw;
    for (int64_t m = 0; m < M; ++m) {
      for (int64_t n = 0; n < 2 * H; ++n) with_bias[size_t(m * 2 * H + n)] += bias[size_t(n)];
    }
    EXPECT_EQ(run_matmul(x, M, w, {bias.data()}), with_bias);

    for (Activation act : {Activation::GeluTanh, Activation::GeluErf, Activation::Silu}) {
      std::vector<float> want = with_bias;
      for (int64_t m = 0; m < M; ++m) {
        float* row = want.data() + m * 2 * H;
        // The epilogue runs on tiles of 16 columns; the ops are elementwise.
        if (act == Activation::GeluTanh) gelu_tanh(row, 2 * H);
        if (act == Activation::GeluErf) gelu_erf(row, 2 * H);
        if (act == Activation::Silu) silu(row, 2 * H);
      }
      const std::vector<float> got = run_matmul(x, M, w, {bias.data(), act});
      for (size_t i = 0; i < got.size(); ++i) ASSERT_NEAR(got[i], want[i], 1e-6f * (1 + std::fabs(want[i])));
    }

    // In-place residual: y += act(x W^T + b).
    std::vector<float> y = random_values(size_t(M * 2 * H), 9);
    std::vector<float> want = y;
    for (size_t i = 0; i < want.size(); ++i) want[i] = with_bias[i] + want[i];
    matmul(x.data(), M, K, w, y.data(), {bias.data(), Activation::None, y.data()});
    EXPECT_EQ(y, want);

    // SiLU(gate) * up over [gate; up].
    std::vector<float> fused(size_t(M * H));
    matmul(x.data(), M, K, w, fused.data(), {bias.data(), Activation::SiluMul});
    for (int64_t m = 0; m < M; ++m) {
      std::vector<float> expect(static_cast<size_t>(H));
      silu_mul(&with_bias[size_t(m * 2 * H)], &with_bias[size_t(m * 2 * H + H)], expect.data(), H);
      for (int64_t n = 0; n < H; ++n) {
        ASSERT_NEAR(fused[size_t(m * H + n)], expect[size_t(n)], 1e-6f * (1 + std::fabs(expect[size_t(n)])))
            << isa_name(isa) << " " << format_name(f) << " M=" << M << " H=" << H;
      }
    }
  }
}

TEST_P(MatmulPaths, RowGroupsEqualTheFullProduct) {
  const auto& [f, isa] = GetParam();
  ThreadPool pool(2);
  const int64_t N = 100, K = 70;  // 7 groups, the last one ragged
  const std::vector<int64_t> groups = {6, 0, 3, 2, 5, 1, 4, 6};  // any order, repeats allowed
  const std::vector<float> wf = random_values(size_t(N * K), 21);
  const PackedWeight w = PackedWeight::quantize(f, wf.data(), N, K);
  for (int64_t M : {int64_t(1), int64_t(3), int64_t(6)}) {
    const std::vector<float> x = random_values(size_t(M * K), 22);
    const std::vector<float> full = run_matmul(x, M, w);
    for (size_t take : {size_t(1), size_t(5), groups.size()}) {
      const std::span<const int64_t> some(groups.data(), take);
      const int64_t ld = int64_t(take) * kGroupRows;
      std::vector<float> got(size_t(M * ld), -1.0f);
      matmul_row_groups(x.data(), M, K, w, some, got.data(), take > 4 ? &pool : nullptr);
      for (int64_t m = 0; m < M; ++m) {
        for (size_t i = 0; i < take; ++i) {
          for (int64_t r = 0; r < kGroupRows; ++r) {
            const int64_t n = some[i] * kGroupRows + r;
            const float want = n < N ? full[size_t(m * N + n)] : 0.0f;
            ASSERT_EQ(got[size_t(m * ld + int64_t(i) * kGroupRows + r)], want)
                << isa_name(isa) << " " << format_name(f) << " M=" << M << " row " << n;
          }
        }
      }
    }
  }
  std::vector<float> x(K), y(kGroupRows);
  const int64_t past_end = row_groups(N);
  EXPECT_THROW(matmul_row_groups(x.data(), 1, K, w, std::span(&past_end, 1), y.data()), Error);
}

INSTANTIATE_TEST_SUITE_P(EveryIsa, MatmulPaths, ::testing::ValuesIn(path_cases(all_formats())), path_case_name);

// The fused products of q8_0/q4_0 weights only.
class QuantizedMatmulPaths : public MatmulPaths {};

TEST_P(QuantizedMatmulPaths, ManyOutputsAndTwoWeightSiluMulEqualSeparateCalls) {
  const auto& [f, isa] = GetParam();
  ThreadPool pool(2);
  const int64_t K = 70;
  // q, k, v of different heights (ragged groups), one with a bias and a residual.
  const std::vector<float> wq = random_values(size_t(100 * K), 31), wk = random_values(size_t(40 * K), 32),
                           wv = random_values(size_t(16 * K), 33), bias = random_values(100, 34);
  const PackedWeight q = PackedWeight::quantize(f, wq.data(), 100, K);
  const PackedWeight k = PackedWeight::quantize(f, wk.data(), 40, K);
  const PackedWeight v = PackedWeight::quantize(f, wv.data(), 16, K);
  const std::vector<float> wg = random_values(size_t(48 * K), 35), wu = random_values(size_t(48 * K), 36),
                           bg = random_values(48, 37), bu = random_values(48, 38);
  const PackedWeight gate = PackedWeight::quantize(f, wg.data(), 48, K);
  const PackedWeight up = PackedWeight::quantize(f, wu.data(), 48, K);
  for (int64_t M : {int64_t(1), int64_t(3), int64_t(70)}) {
    const std::vector<float> x = random_values(size_t(M * K), 39);
    QuantizedActivations xq;
    xq.quantize(x.data(), M, K);
    const std::vector<float> residual = random_values(size_t(M * 100), 40);
    std::vector<float> yq(size_t(M * 100)), yk(size_t(M * 40)), yv(size_t(M * 16));
    const MatmulOutput outs[] = {{&q, yq.data(), {bias.data(), Activation::None, residual.data()}},
                                 {&k, yk.data(), {}},
                                 {&v, yv.data(), {nullptr, Activation::Silu}}};
    matmul_many(xq, outs, &pool);
    std::vector<float> want_q(yq.size()), want_k(yk.size()), want_v(yv.size());
    matmul(xq, q, want_q.data(), {bias.data(), Activation::None, residual.data()});
    matmul(xq, k, want_k.data());
    matmul(xq, v, want_v.data(), {nullptr, Activation::Silu});
    EXPECT_EQ(yq, want_q) << isa_name(isa) << " M=" << M;
    EXPECT_EQ(yk, want_k) << isa_name(isa) << " M=" << M;
    EXPECT_EQ(yv, want_v) << isa_name(isa) << " M=" << M;

    std::vector<float> fused(size_t(M * 48)), g(size_t(M * 48)), u(size_t(M * 48)), want(size_t(M * 48));
    matmul_silu_mul(xq, gate, up, bg.data(), bu.data(), fused.data(), &pool);
    matmul(xq, gate, g.data(), {bg.data()});
    matmul(xq, up, u.data(), {bu.data()});
    silu_mul(g.data(), u.data(), want.data(), M * 48);
    for (size_t i = 0; i < want.size(); ++i) {
      ASSERT_NEAR(fused[i], want[i], 1e-6f * (1 + std::fabs(want[i]))) << isa_name(isa) << " M=" << M;
    }
  }
  QuantizedActivations xq;
  const std::vector<float> x = random_values(size_t(K), 41);
  xq.quantize(x.data(), 1, K);
  std::vector<float> y(48);
  EXPECT_THROW(matmul_silu_mul(xq, gate, q, nullptr, nullptr, y.data()), Error);  // shapes differ
}

INSTANTIATE_TEST_SUITE_P(EveryIsa, QuantizedMatmulPaths,
                         ::testing::ValuesIn(path_cases({WeightFormat::Q8_0, WeightFormat::Q4_0})), path_case_name);

TEST(Matmul, RejectsBadArguments) {
  const std::vector<float> wf = random_values(40 * 64, 1);
  const PackedWeight w = PackedWeight::quantize(WeightFormat::Q8_0, wf.data(), 40, 64);
  std::vector<float> x(64), y(40);
  EXPECT_THROW(matmul(x.data(), 1, 63, w, y.data()), Error);
  EXPECT_THROW(matmul(x.data(), 1, 64, w, y.data(), {nullptr, Activation::SiluMul}), Error);
  EXPECT_THROW(PackedWeight::view(WeightFormat::Q8_0, 40, 64, w.data(), w.bytes() - 1), Error);
  EXPECT_NO_THROW(PackedWeight::view(WeightFormat::Q8_0, 40, 64, w.data(), w.bytes()));
}

TEST(Dispatch, ForcingAnUnsupportedIsaIsAnError) {
  IsaGuard guard;
  EXPECT_THROW(parse_isa("sse9"), Error);
  for (Isa isa : {Isa::Generic, Isa::Avx2, Isa::Avx512, Isa::Avx512Vnni, Isa::Avx512Bf16,
                  Isa::Neon, Isa::Dotprod, Isa::I8mm}) {
    EXPECT_EQ(parse_isa(isa_name(isa)), isa);
    if (isa_supported(isa)) EXPECT_NO_THROW(set_isa(isa));
    else EXPECT_THROW(set_isa(isa), Error);
  }
  EXPECT_TRUE(isa_supported(Isa::Generic));
  EXPECT_EQ(best_isa(), supported_isas().back());
  EXPECT_NE(describe_kernels().find("q4_0"), std::string::npos);
}

class DispatchNames : public ::testing::TestWithParam<Isa> {
 protected:
  IsaGuard guard_;
};

// The kernel names of every path follow the grammar of kernels/README.md.
TEST_P(DispatchNames, FollowTheGrammar) {
  TAIHRI_USE_ISA_OR_SKIP(GetParam());
  const std::string described = describe_kernels();
  for (WeightFormat f : all_formats()) {
    const std::string w = format_name(f);
    const std::regex line("\n  matmul " + w + ": " + w + "_(f32|bf16|q8_0)_gemv_1x[0-9]+__[a-z0-9]+, " + w +
                          "_(f32|bf16|q8_0)_gemm_[0-9]+x[0-9]+__[a-z0-9]+\n");
    EXPECT_TRUE(std::regex_search(described, line)) << described;
  }
  EXPECT_TRUE(std::regex_search(described, std::regex("quantization: f32_q8_0_quantize__[a-z0-9]+\n"))) << described;
}

INSTANTIATE_TEST_SUITE_P(EveryIsa, DispatchNames, ::testing::ValuesIn(architecture_isas()),
                         [](const ::testing::TestParamInfo<Isa>& info) { return std::string(isa_name(info.param)); });

}  // namespace
}  // namespace taihri::kernels
