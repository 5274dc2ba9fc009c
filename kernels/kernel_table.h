// Internal: the function table behind the ISA-independent entry points, and the functions each
// ISA file exports into it. Only kernels/*.cpp include this.
#pragma once

#include <cstdint>
#include <string>

#include "kernels/dispatch.h"
#include "kernels/formats.h"
#include "kernels/matmul.h"
#include "kernels/ops_table.h"

namespace taihri::kernels {

// Activations of one matmul call in every form a kernel may read. Row m of `q` starts at
// m * blocks * 32; `d` and `sum` (the block's scale and the sum of its int8 values, which the
// unsigned-weight dot products subtract) at m * blocks.
struct PreparedActivations {
  int64_t rows = 0, K = 0, blocks = 0;
  const float* x = nullptr;              // [rows, K]
  const int8_t* q = nullptr;
  const float* d = nullptr;
  const int32_t* sum = nullptr;
  const uint32_t* x_bf16_pairs = nullptr;  // [rows, ceil(K/2)], {bf16 x[2i], bf16 x[2i+1]}
};

// Quantized activations as the q8_0/q4_0 tiles read them.
inline PreparedActivations prepared_rows(const QuantizedActivations& x) {
  PreparedActivations a;
  a.rows = x.rows();
  a.K = x.cols();
  a.blocks = x.blocks();
  a.q = x.q();
  a.d = x.scales();
  a.sum = x.sums();
  return a;
}

// Computes out[m, g*16 + r] for m < mr (<= kTileRows) and g < ng (<= kTileGroups, or
// <= kGemvGroups when mr == 1) over the full K: rows m0.. of the activations against packed
// groups `groups[g]` (rows16 layout). `out` has row stride ld. Any tile of the output can be
// computed, so threading is tiling. One activation row needs few registers, so a GEMV tile
// reads more weight streams at once (more independent dot-product chains per activation load).
inline constexpr int kTileRows = 4;
inline constexpr int kTileGroups = 2;
inline constexpr int kGemvGroups = 4;
using TileFn = void (*)(const PreparedActivations& a, int64_t m0, int mr,
                        const uint8_t* const* groups, int ng, float* out, int64_t ld);
// Quantizes rows of x [rows, K] to int8 per block of 32 (see PreparedActivations).
using QuantizeFn = void (*)(const float* x, int64_t rows, int64_t K, int8_t* q, float* d,
                            int32_t* sum);

// The register tile of a kernel: the activation rows and output columns it keeps in registers
// over one pass of K. Each ISA file states its tiles beside its kernels; the names carry them.
struct TileShape {
  int rows = 0, cols = 0;
};

// One matmul entry: the function and where it comes from, named as kernels/README.md describes
// (`q4_0_q8_0_gemm_4x32__avx512vnni`).
struct TileKernel {
  TileFn fn = nullptr;
  TileShape tile;
  Isa isa = Isa::Generic;  // of the file the function is in (a level at or below the table's)
  std::string name;
};

struct KernelTable {
  Isa isa = Isa::Generic;
  // Indexed by WeightFormat: GEMV serves tiles of one activation row (decode), GEMM the others.
  TileKernel gemv[4], gemm[4];
  QuantizeFn quantize = nullptr;
  std::string quantize_name;
  bool bf16_wants_bf16_activations = false;
  OpsTable ops;

  TileFn tile(WeightFormat f, int mr) const { return (mr == 1 ? gemv : gemm)[int(f)].fn; }
};

const KernelTable& active_kernels();

// Calls fn.template operator()<MR, NG>() for the run-time tile shape, so each ISA file writes its
// register tile once as a template over the shape.
template <class Fn>
inline void with_tile_shape(int mr, int ng, Fn&& fn) {
  if (mr == 1) {
    switch (ng) {
      case 1: fn.template operator()<1, 1>(); break;
      case 2: fn.template operator()<1, 2>(); break;
      case 3: fn.template operator()<1, 3>(); break;
      default: fn.template operator()<1, kGemvGroups>(); break;
    }
    return;
  }
  auto rows = [&]<int NG>() {
    switch (mr) {
      case 2: fn.template operator()<2, NG>(); break;
      case 3: fn.template operator()<3, NG>(); break;
      default: fn.template operator()<4, NG>(); break;
    }
  };
  if (ng == 2) rows.template operator()<2>();
  else rows.template operator()<1>();
}

// A tile function of an ISA file with its GEMV and GEMM register tiles (`q8` declares q8_tile,
// q8_gemv_tile and q8_gemm_tile); the function serves both, choosing its shape from `mr`.
#define TAIHRI_TILE_KERNEL(format)                                                                \
  TAIHRI_GEMM_TILE_KERNEL(format)                                                                 \
  extern const TileShape format##_gemv_tile;
// One that serves only the GEMM entry (tiles of mr >= 2), its GEMV entry coming from another file.
#define TAIHRI_GEMM_TILE_KERNEL(format)                                                           \
  void format##_tile(const PreparedActivations& a, int64_t m0, int mr,                            \
                     const uint8_t* const* groups, int ng, float* out, int64_t ld);               \
  extern const TileShape format##_gemm_tile;

#define TAIHRI_KERNEL_EXPORTS                                                                     \
  TAIHRI_TILE_KERNEL(q8)                                                                          \
  TAIHRI_TILE_KERNEL(q4)                                                                          \
  TAIHRI_TILE_KERNEL(f32)                                                                         \
  TAIHRI_TILE_KERNEL(bf16)                                                                        \
  void quantize_rows(const float* x, int64_t rows, int64_t K, int8_t* q, float* d, int32_t* sum);

namespace generic { TAIHRI_KERNEL_EXPORTS }
#if defined(__x86_64__)
namespace avx2 { TAIHRI_KERNEL_EXPORTS }
namespace avx512 { TAIHRI_KERNEL_EXPORTS }
namespace avx512vnni { TAIHRI_TILE_KERNEL(q8) TAIHRI_TILE_KERNEL(q4) }
namespace avx512bf16 { TAIHRI_TILE_KERNEL(bf16) }
#elif defined(__aarch64__)
namespace neon { TAIHRI_KERNEL_EXPORTS }
namespace dotprod { TAIHRI_TILE_KERNEL(q8) TAIHRI_TILE_KERNEL(q4) }
namespace i8mm { TAIHRI_GEMM_TILE_KERNEL(q8) TAIHRI_GEMM_TILE_KERNEL(q4) }
#endif

}  // namespace taihri::kernels
