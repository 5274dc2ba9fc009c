#include "kernels/attention_q8.h"

#include <algorithm>
#include <chrono>
#include <vector>

#include "kernels/formats.h"
#include "kernels/kernel_table.h"
#include "kernels/matmul.h"
#include "kernels/ops.h"
#include "kernels/profile.h"

namespace taihri::kernels {
namespace {

// Queries per pass: their [rows, n_k] f32 scores (845 KB at 3,300 keys) stay in L2 between the
// score product, the softmax, the quantization and the value product.
constexpr int64_t kQueryRows = 64;

// rows [n, cols] of f32 (row r at src + r * stride) -> a packed q8_0 weight in `packed`. The
// activation quantizer (SIMD) rounds against its f32 scale, which the block then stores as f16:
// 2^-11 of relative error on top of the int8 rounding, where quantize_row_q8_0 (the reference
// weight quantizer, scalar) would round against the f16 scale itself.
PackedWeight pack_q8(const float* src, int64_t stride, int64_t n, int64_t cols, std::vector<float>& plain,
                     QuantizedActivations& quantized, std::vector<uint8_t>& packed) {
  const float* rows = src;
  if (stride != cols) {
    plain.resize(size_t(n * cols));
    for (int64_t r = 0; r < n; ++r) std::copy_n(src + r * stride, cols, plain.data() + r * cols);
    rows = plain.data();
  }
  quantized.quantize(rows, n, cols);
  const uint64_t bytes = packed_bytes(WeightFormat::Q8_0, kLayoutRows16, kGroupRows, n, cols);
  packed.resize(bytes);
  pack_rows16_q8_0(quantized.q(), quantized.scales(), n, cols, packed.data());
  return PackedWeight::view(WeightFormat::Q8_0, n, cols, packed.data(), bytes);
}

// scores[r][j] = q[r]·k[j] for the quantized queries against the packed keys, each tile of the
// q8_0 GEMM stored straight into rows of `ld` floats (a multiple of 16, so a tile's last group
// of 16 keys stays in its row): what matmul() computes, without its per-tile epilogue and copy,
// which at K = head_dim = 64 cost as much as the tile itself.
void score_product(const QuantizedActivations& q, const PackedWeight& kw, float* scores, int64_t ld) {
  const KernelTable& table = active_kernels();
  const PreparedActivations a = prepared_rows(q);
  const int64_t groups = kw.groups();
  for (int64_t g0 = 0; g0 < groups; g0 += kTileGroups) {
    const uint8_t* tile_groups[kTileGroups];
    const int ng = int(std::min<int64_t>(kTileGroups, groups - g0));
    for (int g = 0; g < ng; ++g) tile_groups[g] = kw.group(g0 + g);
    for (int64_t m0 = 0; m0 < a.rows; m0 += kTileRows) {
      const int mr = int(std::min<int64_t>(kTileRows, a.rows - m0));
      table.tile(WeightFormat::Q8_0, mr)(a, m0, mr, tile_groups, ng, scores + m0 * ld + g0 * kGroupRows, ld);
    }
  }
}

// vt[d][j] = v[j][d] for d < hd, j < n_k (row j of v at v + j * stride, row d of vt at
// vt + d * ld, zero from n_k to ld), a tile of keys at a time so that each written row of vt and
// each read row of v stay in cache.
void transpose_values(const float* v, int64_t stride, int64_t n_k, int64_t hd, float* vt, int64_t ld) {
  constexpr int64_t kTileKeys = 32;
  for (int64_t j0 = 0; j0 < n_k; j0 += kTileKeys) {
    const int64_t j1 = std::min(n_k, j0 + kTileKeys);
    for (int64_t d = 0; d < hd; ++d) {
      for (int64_t j = j0; j < j1; ++j) vt[d * ld + j] = v[j * stride + d];
    }
  }
  for (int64_t d = 0; d < hd; ++d) std::fill(vt + d * ld + n_k, vt + (d + 1) * ld, 0.0f);
}

// Thread-seconds of each part of the attention, for the stage profile: a clock read between
// parts only when the profile is on, handed to the profile once per call.
class PartClock {
 public:
  PartClock() : on_(profile::enabled()) {
    if (on_) last_ = std::chrono::steady_clock::now();
  }
  ~PartClock() {
    for (int i = 0; i < used_; ++i) profile::add_part_seconds(names_[i], seconds_[i]);
  }
  PartClock(const PartClock&) = delete;
  PartClock& operator=(const PartClock&) = delete;
  void lap(const char* part) {
    if (!on_) return;
    const auto now = std::chrono::steady_clock::now();
    int i = 0;
    while (i < used_ && names_[i] != part) ++i;
    if (i == used_) names_[used_++] = part;
    seconds_[i] += std::chrono::duration<double>(now - last_).count();
    last_ = now;
  }

 private:
  static constexpr int kParts = 6;
  bool on_;
  int used_ = 0;
  const char* names_[kParts] = {};
  double seconds_[kParts] = {};
  std::chrono::steady_clock::time_point last_;
};

struct Scratch {
  std::vector<float> plain, vt, rows, scores, out;
  std::vector<uint8_t> k_packed, v_packed;
  QuantizedActivations q_rows, probs, weight_rows;
};

}  // namespace

void attention_q8(const float* q, int64_t q_stride, const float* k, const float* v, int64_t kv_stride,
                  float* out, int64_t out_stride, int64_t n_q, int64_t n_k, int64_t head_dim, float scale) {
  if (n_q <= 0) return;
  const int64_t hd = head_dim;
  if (n_k <= 0) {
    for (int64_t i = 0; i < n_q; ++i) std::fill(out + i * out_stride, out + i * out_stride + hd, 0.0f);
    return;
  }
  thread_local Scratch s;
  PartClock clock;
  // Keys as the weight of the score product ([n_k, hd]), values transposed as the weight of the
  // value product ([hd, ld]: a scale per dimension and block of 32 keys). Score rows are ld =
  // n_k rounded up to a block wide, zero past n_k after the softmax: quantized over ld columns
  // they give the blocks of n_k columns, and V's zero tail the same packed bytes.
  const int64_t ld = q_blocks(n_k) * kQBlock;
  const PackedWeight kw = pack_q8(k, kv_stride, n_k, hd, s.plain, s.weight_rows, s.k_packed);
  s.vt.resize(size_t(hd * ld));
  transpose_values(v, kv_stride, n_k, hd, s.vt.data(), ld);
  const PackedWeight vw = pack_q8(s.vt.data(), ld, hd, ld, s.plain, s.weight_rows, s.v_packed);
  clock.lap("attention: pack keys and values (q8_0)");
  s.rows.resize(size_t(kQueryRows * hd));
  s.scores.resize(size_t(kQueryRows * ld));
  s.out.resize(size_t(kQueryRows * hd));
  for (int64_t i0 = 0; i0 < n_q; i0 += kQueryRows) {
    const int64_t rows = std::min(kQueryRows, n_q - i0);
    for (int64_t r = 0; r < rows; ++r) {
      const float* qr = q + (i0 + r) * q_stride;
      for (int64_t d = 0; d < hd; ++d) s.rows[size_t(r * hd + d)] = qr[d] * scale;
    }
    s.q_rows.quantize(s.rows.data(), rows, hd);
    clock.lap("attention: scale and quantize queries");
    score_product(s.q_rows, kw, s.scores.data(), ld);  // [rows, ld]
    clock.lap("attention: score product");
    // softmax_j = e_j / sum_j e_j: the int8 values of e and of e / sum are the same (up to the
    // rounding of x / scale), so e is quantized and its scales divided by the sum.
    float inv_sum[kQueryRows];
    for (int64_t r = 0; r < rows; ++r) {
      float* p = s.scores.data() + r * ld;
      inv_sum[r] = 1.0f / exp_minus_max(p, n_k);
      std::fill(p + n_k, p + ld, 0.0f);
    }
    clock.lap("attention: softmax");
    s.probs.quantize(s.scores.data(), rows, ld);
    for (int64_t r = 0; r < rows; ++r) s.probs.scale_row(r, inv_sum[r]);
    clock.lap("attention: quantize probabilities");
    matmul(s.probs, vw, s.out.data());  // [rows, hd]
    for (int64_t r = 0; r < rows; ++r) std::copy_n(s.out.data() + r * hd, hd, out + (i0 + r) * out_stride);
    clock.lap("attention: value product");
  }
}

}  // namespace taihri::kernels
