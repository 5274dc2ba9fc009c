// Weight formats: quantize -> dequantize error limits on Gaussian and heavy-tailed data, the
// rows16 packing round trip and row reads per format and shape, packed sizes, and the activation
// quantizer per ISA path and K.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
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

// Gaussian, or Student-t with 3 degrees of freedom (LLM weights and activations have outlier
// channels far beyond a Gaussian's tails).
std::vector<float> sample(size_t n, bool heavy, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, 0.02f);
  std::student_t_distribution<float> t3(3.0f);
  std::vector<float> v(n);
  for (float& x : v) x = heavy ? 0.02f * t3(rng) : normal(rng);
  return v;
}

struct ErrorStats {
  double rel_rms = 0;  // rms(error) / rms(x)
};

// Checks every element's error (gtest assertions need a void function) and reports the rms.
template <class Block, class Quant, class Dequant>
void check_row_format(const std::vector<float>& x, int64_t K, Quant quant, Dequant dequant,
                      double step_fraction, ErrorStats* stats) {
  const int64_t rows = int64_t(x.size()) / K, blocks = q_blocks(K);
  std::vector<Block> q(static_cast<size_t>(blocks));
  std::vector<float> back(static_cast<size_t>(K));
  double err2 = 0, x2 = 0;
  for (int64_t r = 0; r < rows; ++r) {
    const float* xr = x.data() + r * K;
    quant(xr, K, q.data());
    dequant(q.data(), K, back.data());
    for (int64_t k = 0; k < K; ++k) {
      const int64_t b0 = k / kQBlock * kQBlock, b1 = std::min(K, b0 + kQBlock);
      float amax = 0;
      for (int64_t i = b0; i < b1; ++i) amax = std::max(amax, std::fabs(xr[i]));
      const float d = std::fabs(f16_to_f32(q[size_t(k / kQBlock)].d));
      // Half a step, plus the f16 rounding of the scale at the block's extreme.
      ASSERT_LE(std::fabs(back[size_t(k)] - xr[k]), step_fraction * d + amax * 1e-3f + 1e-12f);
      err2 += double(back[size_t(k)] - xr[k]) * (back[size_t(k)] - xr[k]);
      x2 += double(xr[k]) * xr[k];
    }
  }
  stats->rel_rms = std::sqrt(err2 / x2);
}

TEST(Formats, Q8RoundTripErrorLimits) {
  for (bool heavy : {false, true}) {
    const int64_t K = 200;
    const std::vector<float> x = sample(size_t(K * 50), heavy, 1);
    ErrorStats s;
    check_row_format<BlockQ8_0>(x, K, quantize_row_q8_0, dequantize_row_q8_0, 0.5, &s);
    EXPECT_LT(s.rel_rms, heavy ? 0.02 : 0.01) << "heavy=" << heavy;
  }
}

TEST(Formats, Q4RoundTripErrorLimits) {
  for (bool heavy : {false, true}) {
    const int64_t K = 200;
    const std::vector<float> x = sample(size_t(K * 50), heavy, 2);
    // The +7 side is one step short of the -8 side, so values there may lose a full step.
    ErrorStats s;
    check_row_format<BlockQ4_0>(x, K, quantize_row_q4_0, dequantize_row_q4_0, 1.0, &s);
    EXPECT_LT(s.rel_rms, heavy ? 0.2 : 0.12) << "heavy=" << heavy;
  }
}

TEST(Formats, PackedSizes) {
  EXPECT_EQ(packed_bytes(WeightFormat::Q8_0, kLayoutRowMajor, 0, 3, 33), 3u * 2 * 34);
  EXPECT_EQ(packed_bytes(WeightFormat::Q4_0, kLayoutRowMajor, 0, 3, 64), 3u * 2 * 18);
  EXPECT_EQ(rows16_block_bytes(WeightFormat::Q8_0), 32 + 512);
  EXPECT_EQ(rows16_block_bytes(WeightFormat::Q4_0), 32 + 256);
  EXPECT_EQ(packed_bytes(WeightFormat::Q8_0, kLayoutRows16, 16, 17, 33),
            2u * 2 * uint64_t(rows16_block_bytes(WeightFormat::Q8_0)));
  EXPECT_EQ(packed_bytes(WeightFormat::Q4_0, kLayoutRows16, 16, 16, 32), 32u + 256);
  EXPECT_EQ(packed_bytes(WeightFormat::BF16, kLayoutRows16, 16, 1, 3), 2u * 16 * 4);
  EXPECT_EQ(packed_bytes(WeightFormat::F32, kLayoutRows16, 16, 20, 3), 2u * 3 * 16 * 4);
  // 4.5 and 8.5 bits per weight when the shape fills the blocks.
  EXPECT_EQ(packed_bytes(WeightFormat::Q4_0, kLayoutRows16, 16, 2048, 2048) * 8, 2048u * 2048 * 9 / 2);
  EXPECT_THROW(packed_bytes(WeightFormat::Q8_0, kLayoutRows16, 8, 16, 32), Error);
  EXPECT_THROW(packed_bytes(WeightFormat::Q8_0, 7, 0, 16, 32), Error);
  EXPECT_THROW(packed_bytes(WeightFormat::Q8_0, kLayoutRowMajor, 16, 16, 32), Error);
}

// The plain row-major bytes of x [N, K] in format f (f32 values, bf16 bits or plain q blocks).
std::vector<uint8_t> plain_bytes(WeightFormat f, const std::vector<float>& x, int64_t N, int64_t K) {
  const int64_t blocks = q_blocks(K);
  std::vector<uint8_t> out;
  auto append = [&](const void* p, size_t n) {
    out.insert(out.end(), static_cast<const uint8_t*>(p), static_cast<const uint8_t*>(p) + n);
  };
  switch (f) {
    case WeightFormat::F32: append(x.data(), x.size() * 4); break;
    case WeightFormat::BF16: {
      std::vector<uint16_t> plain(x.size());
      for (size_t i = 0; i < x.size(); ++i) plain[i] = f32_to_bf16(x[i]);
      append(plain.data(), plain.size() * 2);
      break;
    }
    case WeightFormat::Q8_0: {
      std::vector<BlockQ8_0> plain(size_t(N * blocks));
      for (int64_t n = 0; n < N; ++n) quantize_row_q8_0(&x[size_t(n * K)], K, &plain[size_t(n * blocks)]);
      append(plain.data(), plain.size() * sizeof(BlockQ8_0));
      break;
    }
    case WeightFormat::Q4_0: {
      std::vector<BlockQ4_0> plain(size_t(N * blocks));
      for (int64_t n = 0; n < N; ++n) quantize_row_q4_0(&x[size_t(n * K)], K, &plain[size_t(n * blocks)]);
      append(plain.data(), plain.size() * sizeof(BlockQ4_0));
      break;
    }
  }
  return out;
}

struct PackCase {
  WeightFormat format;
  int64_t N, K;
};

class Rows16 : public ::testing::TestWithParam<PackCase> {};

// pack_rows16 then unpack_rows16 gives the plain bytes back, and each row read from the packed
// group (dequantize_rows16_row) is the plain row dequantized.
TEST_P(Rows16, RoundTrip) {
  const auto& [f, N, K] = GetParam();
  const std::vector<float> x = sample(size_t(N * K), true, 3);
  const std::vector<uint8_t> plain = plain_bytes(f, x, N, K);
  std::vector<uint8_t> packed(packed_bytes(f, kLayoutRows16, 16, N, K)), back(plain.size());
  pack_rows16(f, plain.data(), N, K, packed.data());
  unpack_rows16(f, packed.data(), N, K, back.data());
  EXPECT_EQ(plain, back);

  std::vector<float> want(static_cast<size_t>(K)), got(static_cast<size_t>(K));
  for (int64_t n = 0; n < N; ++n) {
    const uint8_t* row = plain.data() + size_t(n) * plain.size() / size_t(N);
    switch (f) {
      case WeightFormat::F32: std::memcpy(want.data(), row, size_t(K) * 4); break;
      case WeightFormat::BF16:
        for (int64_t k = 0; k < K; ++k) {
          uint16_t h;
          std::memcpy(&h, row + 2 * k, 2);
          want[size_t(k)] = bf16_to_f32(h);
        }
        break;
      case WeightFormat::Q8_0: dequantize_row_q8_0(reinterpret_cast<const BlockQ8_0*>(row), K, want.data()); break;
      case WeightFormat::Q4_0: dequantize_row_q4_0(reinterpret_cast<const BlockQ4_0*>(row), K, want.data()); break;
    }
    dequantize_rows16_row(f, packed.data() + uint64_t(n / kGroupRows) * rows16_group_bytes(f, K), K,
                          n % kGroupRows, got.data());
    ASSERT_EQ(got, want) << "row " << n;
  }
}

std::vector<PackCase> pack_cases() {
  std::vector<PackCase> out;
  // One row and one k; a full group and block; ragged groups and blocks.
  for (WeightFormat f : {WeightFormat::F32, WeightFormat::BF16, WeightFormat::Q8_0, WeightFormat::Q4_0}) {
    for (const auto& [N, K] : {std::pair<int64_t, int64_t>{37, 70}, {1, 1}, {16, 32}, {17, 33}}) out.push_back({f, N, K});
  }
  return out;
}

INSTANTIATE_TEST_SUITE_P(Formats, Rows16, ::testing::ValuesIn(pack_cases()),
                         [](const ::testing::TestParamInfo<PackCase>& info) {
                           return format_label(info.param.format) + "_N" + std::to_string(info.param.N) + "_K" +
                                  std::to_string(info.param.K);
                         });

struct QuantizeCase {
  Isa isa;
  int64_t K;
};

class QuantizeRows : public ::testing::TestWithParam<QuantizeCase> {
 protected:
  IsaGuard guard_;
};

TEST_P(QuantizeRows, MatchesGeneric) {
  const auto& [isa, K] = GetParam();
  if (!isa_supported(isa)) GTEST_SKIP() << isa_name(isa) << " is not supported here";
  const int64_t M = 3;
  std::vector<float> x = sample(size_t(M * K), true, uint32_t(K));
  x[0] = 0.0f;
  if (K >= 64) std::fill(x.begin() + 32, x.begin() + 64, 0.0f);  // an all-zero block
  set_isa(Isa::Generic);
  QuantizedActivations ref;
  ref.quantize(x.data(), M, K);
  const int64_t blocks = ref.blocks();
  for (int64_t i = 0; i < M * blocks; ++i) {
    int32_t s = 0;
    for (int64_t j = 0; j < kQBlock; ++j) s += ref.q()[i * kQBlock + j];
    ASSERT_EQ(ref.sums()[i], s);
  }
  set_isa(isa);
  QuantizedActivations q;
  q.quantize(x.data(), M, K);
  ASSERT_EQ(0, std::memcmp(q.q(), ref.q(), size_t(M * blocks * kQBlock))) << isa_name(isa) << " K=" << K;
  ASSERT_EQ(0, std::memcmp(q.scales(), ref.scales(), size_t(M * blocks) * 4)) << isa_name(isa);
  ASSERT_EQ(0, std::memcmp(q.sums(), ref.sums(), size_t(M * blocks) * 4)) << isa_name(isa);
}

std::vector<QuantizeCase> quantize_cases() {
  std::vector<QuantizeCase> out;
  for (Isa isa : architecture_isas()) {
    for (int64_t K : {1, 31, 32, 33, 100, 520, 1000, 2048}) out.push_back({isa, K});
  }
  return out;
}

INSTANTIATE_TEST_SUITE_P(EveryIsa, QuantizeRows, ::testing::ValuesIn(quantize_cases()),
                         [](const ::testing::TestParamInfo<QuantizeCase>& info) {
                           return std::string(isa_name(info.param.isa)) + "_K" + std::to_string(info.param.K);
                         });

// Rows split over a pool give the bytes of one call over all rows, for row counts that leave a
// ragged last task and for a reused object that shrinks.
// The ViT attention's packer (quantizer output straight to rows16) writes the bytes pack_rows16
// gives the same rows as BlockQ8_0s, on ragged groups and blocks.
TEST(Formats, Q8RowsFromTheQuantizerPackLikeBlocks) {
  for (const int64_t N : {1, 16, 37}) {
    for (const int64_t K : {1, 32, 33, 100}) {
      const std::vector<float> x = sample(size_t(N * K), true, uint32_t(N * 131 + K));
      QuantizedActivations quantized;
      quantized.quantize(x.data(), N, K);
      const int64_t blocks = q_blocks(K);
      std::vector<BlockQ8_0> rows(size_t(N * blocks));
      for (int64_t b = 0; b < N * blocks; ++b) {
        rows[size_t(b)].d = f32_to_f16(quantized.scales()[b]);
        std::copy_n(quantized.q() + b * kQBlock, kQBlock, rows[size_t(b)].q);
      }
      const uint64_t bytes = packed_bytes(WeightFormat::Q8_0, kLayoutRows16, kGroupRows, N, K);
      std::vector<uint8_t> want(bytes, 0xAB), got(bytes, 0xCD);
      pack_rows16(WeightFormat::Q8_0, rows.data(), N, K, want.data());
      pack_rows16_q8_0(quantized.q(), quantized.scales(), N, K, got.data());
      EXPECT_EQ(got, want) << N << "x" << K;
    }
  }
}

TEST(ActivationQuantization, ThreadedRowsMatchOneCall) {
  ThreadPool pool(3);
  QuantizedActivations threaded;
  for (int64_t M : {1, 2, 17, 33, 100, 5}) {
    for (int64_t K : {31, 64, 100}) {
      std::vector<float> x = sample(size_t(M * K), true, uint32_t(M * 1000 + K));
      QuantizedActivations ref;
      ref.quantize(x.data(), M, K);
      threaded.quantize(x.data(), M, K, &pool);
      const int64_t blocks = ref.blocks();
      ASSERT_EQ(threaded.rows(), M);
      ASSERT_EQ(0, std::memcmp(threaded.q(), ref.q(), size_t(M * blocks * kQBlock))) << M << "x" << K;
      ASSERT_EQ(0, std::memcmp(threaded.scales(), ref.scales(), size_t(M * blocks) * 4)) << M << "x" << K;
      ASSERT_EQ(0, std::memcmp(threaded.sums(), ref.sums(), size_t(M * blocks) * 4)) << M << "x" << K;
    }
  }
}

}  // namespace
}  // namespace taihri::kernels
