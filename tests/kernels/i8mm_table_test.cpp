// The i8mm table mixes two ISA files: smmla multiplies two activation rows at once, so tiles of
// one row (decode, and the ragged last tile of a GEMM) take dotprod's sdot kernel and the others
// i8mm's. Checks the names say so and that every way a product is cut into tiles gives the
// generic kernel's result bit for bit. Skipped where the CPU lacks i8mm (under qemu: -cpu max).
#include <gtest/gtest.h>

#include <regex>
#include <string>
#include <vector>

#include "kernels/dispatch.h"
#include "kernels/formats.h"
#include "kernels/matmul.h"
#include "kernels/thread_pool.h"
#include "tests/kernels/kernel_cases.h"

namespace taihri::kernels {
namespace {

TEST(I8mmTable, GemvEntriesAreDotprodsAndGemmEntriesI8mms) {
  IsaGuard guard;
  TAIHRI_USE_ISA_OR_SKIP(Isa::I8mm);
  const std::string described = describe_kernels();
  for (WeightFormat f : {WeightFormat::Q8_0, WeightFormat::Q4_0}) {
    const std::string w = format_name(f);
    const std::regex line("\n  matmul " + w + ": " + w + "_q8_0_gemv_1x[0-9]+__dotprod, " + w +
                          "_q8_0_gemm_2x[0-9]+__i8mm\n");
    EXPECT_TRUE(std::regex_search(described, line)) << described;
  }
}

// M = 1: the dotprod GEMV tile alone; M = 3: one i8mm tile whose odd last row smmla computes
// twice; M = 5: an i8mm tile of 4 rows, then a ragged last tile of one row on dotprod's function.
// K off the block and N off the group, with 5 groups so that a GEMV tile's 4 streams are ragged.
TEST(I8mmTable, ProductsOfEveryTileCutEqualTheGenericKernel) {
  IsaGuard guard;
  TAIHRI_USE_ISA_OR_SKIP(Isa::I8mm);
  ThreadPool pool(2);
  for (WeightFormat f : {WeightFormat::Q8_0, WeightFormat::Q4_0}) {
    for (const auto& [N, K] : {std::pair<int64_t, int64_t>{70, 257}, {37, 50}, {16, 1}}) {
      const std::vector<float> wf = random_values(size_t(N * K), 51);
      const PackedWeight w = PackedWeight::quantize(f, wf.data(), N, K);
      for (int64_t M : {int64_t(1), int64_t(3), int64_t(5)}) {
        const std::vector<float> x = random_values(size_t(M * K), 52 + uint32_t(M));
        std::vector<float> want(size_t(M * N)), got(size_t(M * N), -1.0f), got_threaded(size_t(M * N), -1.0f);
        set_isa(Isa::Generic);
        matmul(x.data(), M, K, w, want.data());
        set_isa(Isa::I8mm);
        matmul(x.data(), M, K, w, got.data());
        matmul(x.data(), M, K, w, got_threaded.data(), {}, &pool);
        const std::string where = std::string(format_name(f)) + " M=" + std::to_string(M) +
                                  " N=" + std::to_string(N) + " K=" + std::to_string(K);
        EXPECT_EQ(got, want) << where;
        EXPECT_EQ(got_threaded, want) << where << " on 2 threads";
      }
    }
  }
}

}  // namespace
}  // namespace taihri::kernels
