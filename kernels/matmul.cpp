#include "kernels/matmul.h"

#include <algorithm>
#include <string>

#include "kernels/kernel_table.h"
#include "kernels/ops.h"
#include "kernels/thread_pool.h"
#include "taihri/error.h"

namespace taihri::kernels {

PackedWeight PackedWeight::view(WeightFormat format, int64_t N, int64_t K, const void* data,
                                uint64_t bytes) {
  const uint64_t want = packed_bytes(format, kLayoutRows16, kGroupRows, N, K);
  if (bytes != want || N <= 0 || K <= 0) {
    throw Error(std::string("packed ") + format_name(format) + " weight [" + std::to_string(N) +
                ", " + std::to_string(K) + "] needs " + std::to_string(want) + " bytes, got " +
                std::to_string(bytes));
  }
  PackedWeight w;
  w.format_ = format;
  w.N_ = N;
  w.K_ = K;
  w.data_ = static_cast<const uint8_t*>(data);
  w.bytes_ = bytes;
  w.group_bytes_ = rows16_group_bytes(format, K);
  return w;
}

PackedWeight PackedWeight::pack(WeightFormat format, const void* plain, int64_t N, int64_t K) {
  if (N <= 0 || K <= 0) throw Error("PackedWeight::pack: empty shape");
  auto owned = std::make_shared<std::vector<uint8_t>>(
      packed_bytes(format, kLayoutRows16, kGroupRows, N, K));
  pack_rows16(format, plain, N, K, owned->data());
  PackedWeight w = view(format, N, K, owned->data(), owned->size());
  w.owned_ = std::move(owned);
  return w;
}

PackedWeight PackedWeight::quantize(WeightFormat format, const float* w, int64_t N, int64_t K) {
  const int64_t blocks = q_blocks(K);
  switch (format) {
    case WeightFormat::F32: return pack(format, w, N, K);
    case WeightFormat::BF16: {
      std::vector<uint16_t> plain(size_t(N * K));
      for (size_t i = 0; i < plain.size(); ++i) plain[i] = f32_to_bf16(w[i]);
      return pack(format, plain.data(), N, K);
    }
    case WeightFormat::Q8_0: {
      std::vector<BlockQ8_0> plain(size_t(N * blocks));
      for (int64_t n = 0; n < N; ++n) quantize_row_q8_0(w + n * K, K, &plain[size_t(n * blocks)]);
      return pack(format, plain.data(), N, K);
    }
    case WeightFormat::Q4_0: {
      std::vector<BlockQ4_0> plain(size_t(N * blocks));
      for (int64_t n = 0; n < N; ++n) quantize_row_q4_0(w + n * K, K, &plain[size_t(n * blocks)]);
      return pack(format, plain.data(), N, K);
    }
  }
  throw Error("PackedWeight::quantize: unknown format");
}

void PackedWeight::dequantize_row(int64_t row, float* out) const {
  if (row < 0 || row >= N_) throw Error("packed row " + std::to_string(row) + " is out of range");
  dequantize_rows16_row(format_, group(row / kGroupRows), K_, row % kGroupRows, out);
}

void QuantizedActivations::quantize(const float* x, int64_t M, int64_t K, ThreadPool* pool) {
  M_ = M;
  K_ = K;
  const int64_t blocks = q_blocks(K);
  if (q_.size() < size_t(M * blocks * kQBlock)) q_.resize(size_t(M * blocks * kQBlock));
  if (d_.size() < size_t(M * blocks)) {
    d_.resize(size_t(M * blocks));
    sum_.resize(size_t(M * blocks));
  }
  const QuantizeFn quantize_rows = active_kernels().quantize;
  // On one thread, quantizing a 512 x 2048 input made the two-thread q8 GEMM 2048 -> 2048 over it
  // 8-12% slower (docs/kernels.md).
  for_row_chunks(pool, M, [&](int64_t m0, int64_t m1) {
    quantize_rows(x + m0 * K, m1 - m0, K, q_.data() + m0 * blocks * kQBlock, d_.data() + m0 * blocks,
                  sum_.data() + m0 * blocks);
  });
}

void QuantizedActivations::scale_row(int64_t m, float factor) {
  if (m < 0 || m >= M_) throw Error("QuantizedActivations::scale_row: row " + std::to_string(m) + " of " + std::to_string(M_));
  float* d = d_.data() + m * blocks();
  for (int64_t b = 0; b < blocks(); ++b) d[b] *= factor;
}

namespace {

bool is_quantized(WeightFormat f) { return f == WeightFormat::Q8_0 || f == WeightFormat::Q4_0; }

// Rows of activations handled per task in GEMM: each task streams its tile of 32 weight rows
// from L2 once per 4 of its rows, and the whole weight is read from L3 or DRAM once per chunk.
// At M = 512, 256 rows made two-thread q8 GEMMs 3-10% faster than 64 and q4 ones no slower
// (docs/kernels.md, session 8).
constexpr int64_t kGemmRowChunk = 256;

void apply_activation(Activation act, float* v, int64_t n) {
  switch (act) {
    case Activation::None:
    case Activation::SiluMul: break;
    case Activation::GeluTanh: gelu_tanh(v, n); break;
    case Activation::GeluErf: gelu_erf(v, n); break;
    case Activation::Silu: silu(v, n); break;
  }
}

// One product of a job: y = epilogue(x · Wᵀ), or with `up`, y = silu(x · Wᵀ + bias) ·
// (x · Upᵀ + up_bias) from two weights of the same shape.
struct Product {
  const PackedWeight* w = nullptr;
  const PackedWeight* up = nullptr;
  const float* up_bias = nullptr;
  float* y = nullptr;
  Epilogue ep;
};

// How one product is cut into tasks.
struct Plan {
  bool fused_gate = false;
  int64_t out_cols = 0, out_groups = 0, up_offset = 0;  // up_offset: up group 0 when [gate; up]
  int64_t m_chunk = 0, groups_per_task = 0, n_tasks_n = 0, n_tasks = 0;
};

Plan plan_product(const Product& p, int64_t M, int threads) {
  Plan plan;
  const int64_t N = p.w->rows();
  plan.fused_gate = p.ep.act == Activation::SiluMul || p.up;
  if (p.up) {
    if (p.up->rows() != N || p.up->cols() != p.w->cols() || p.up->format() != p.w->format()) {
      throw Error("SiLU(gate)*up from two weights needs them of one shape and format");
    }
    plan.out_cols = N;
  } else {
    if (plan.fused_gate && (N % (2 * kGroupRows)) != 0) {
      throw Error("SiLU(gate)*up epilogue needs [gate; up] halves of a multiple of 16 rows, got N = " +
                  std::to_string(N));
    }
    plan.out_cols = plan.fused_gate ? N / 2 : N;
  }
  plan.out_groups = row_groups(plan.out_cols);
  plan.up_offset = p.up ? 0 : plan.out_groups;
  if (M <= kTileRows) {
    // Decode: only the weights matter; enough tasks for the threads to balance.
    plan.m_chunk = M;
    const int64_t width = M == 1 ? kGemvGroups : kTileGroups;
    plan.groups_per_task =
        std::max<int64_t>(width, plan.out_groups / (int64_t(threads) * 8) / width * width);
  } else {
    plan.m_chunk = kGemmRowChunk;
    plan.groups_per_task = plan.fused_gate ? 1 : kTileGroups;
  }
  plan.n_tasks_n = (plan.out_groups + plan.groups_per_task - 1) / plan.groups_per_task;
  plan.n_tasks = ((M + plan.m_chunk - 1) / plan.m_chunk) * plan.n_tasks_n;
  return plan;
}

void run_task(const PreparedActivations& a, const Product& p, const Plan& plan, int64_t task_id) {
  const KernelTable& table = active_kernels();
  const PackedWeight& w = *p.w;
  const PackedWeight& up = p.up ? *p.up : w;
  const Epilogue& ep = p.ep;
  const bool fused_gate = plan.fused_gate;
  const int64_t M = a.rows, out_cols = plan.out_cols;
  const float* up_bias = p.up ? p.up_bias : (ep.bias ? ep.bias + out_cols : nullptr);
  const int64_t m_begin = (task_id / plan.n_tasks_n) * plan.m_chunk;
  const int64_t m_end = std::min(M, m_begin + plan.m_chunk);
  // Units: output groups of 16 columns, each one weight group, or a [gate, up] group pair.
  const int64_t u_begin = (task_id % plan.n_tasks_n) * plan.groups_per_task;
  const int64_t units = std::min(plan.out_groups, u_begin + plan.groups_per_task) - u_begin;
  const int per_unit = fused_gate ? 2 : 1;
  static_assert(kGemvGroups >= kTileGroups);
  alignas(64) float buf[kTileRows * kTileGroups * kGroupRows + kGemvGroups * kGroupRows];
  for (int64_t m0 = m_begin; m0 < m_end; m0 += kTileRows) {
    const int mr = int(std::min<int64_t>(kTileRows, m_end - m0));
    const TileFn tile = table.tile(w.format(), mr);
    const int slots = (mr == 1 ? kGemvGroups : kTileGroups) / per_unit;
    const int64_t ld = slots * per_unit * kGroupRows;
    // A GEMV tile gives each slot its own contiguous run of units, so each of its weight streams
    // runs on through consecutive groups for the whole task, prefetched across their seams; with
    // neighbouring groups per tile, every stream restarted cold after one group (18 KB at K =
    // 2048). GEMM tiles take neighbouring units: their weights come from cache.
    const int64_t lanes = mr == 1 ? std::min<int64_t>(slots, units) : 1;
    const int64_t lane_len = (units + lanes - 1) / lanes;
    const int64_t steps = mr == 1 ? lane_len : (units + slots - 1) / slots;
    for (int64_t step = 0; step < steps; ++step) {
      int64_t unit[kGemvGroups];
      int n = 0;
      for (int i = 0; i < slots; ++i) {
        const int64_t u = mr == 1 ? (i < lanes ? i * lane_len + step : units) : step * slots + i;
        if (u < units) unit[n++] = u_begin + u;
      }
      const uint8_t* groups[kGemvGroups];
      for (int i = 0; i < n; ++i) {
        if (fused_gate) {
          groups[2 * i] = w.group(unit[i]);
          groups[2 * i + 1] = up.group(unit[i] + plan.up_offset);
        } else {
          groups[i] = w.group(unit[i]);
        }
      }
      tile(a, m0, mr, groups, n * per_unit, buf, ld);
      // Output pieces: runs of neighbouring units of a plain product, each through the epilogue
      // at once (a GEMM tile is one run, as before GEMV lanes), or single [gate, up] pairs.
      for (int i = 0; i < n;) {
        int run = 1;
        while (!fused_gate && i + run < n && unit[i + run] == unit[i] + run) ++run;
        const int64_t c0 = unit[i] * kGroupRows;
        const int64_t cols = std::min<int64_t>(run * kGroupRows, out_cols - c0);
        for (int m = 0; m < mr; ++m) {
          float* v = buf + m * ld + i * per_unit * kGroupRows;
          if (ep.bias) {
            for (int64_t c = 0; c < cols; ++c) v[c] += ep.bias[c0 + c];
          }
          if (fused_gate && up_bias) {
            for (int64_t c = 0; c < cols; ++c) v[kGroupRows + c] += up_bias[c0 + c];
          }
          if (fused_gate) silu_mul(v, v + kGroupRows, v, cols);
          else apply_activation(ep.act, v, cols);
          float* yr = p.y + (m0 + m) * out_cols + c0;
          if (ep.residual) {
            const float* rr = ep.residual + (m0 + m) * out_cols + c0;
            for (int64_t c = 0; c < cols; ++c) yr[c] = v[c] + rr[c];
          } else {
            std::copy(v, v + cols, yr);
          }
        }
        i += run;
      }
    }
  }
}

// All products of one input in one dispatch: their tasks are numbered one after the other, so
// small products (k and v) share the threads' time with big ones and the pool wakes once.
void run(const PreparedActivations& a, std::span<const Product> products, ThreadPool* pool) {
  const int threads = pool ? pool->size() : 1;
  constexpr size_t kMaxProducts = 4;
  if (products.size() > kMaxProducts) throw Error("matmul: at most 4 products per call");
  Plan plans[kMaxProducts];
  int64_t first_task[kMaxProducts + 1] = {0};
  for (size_t i = 0; i < products.size(); ++i) {
    plans[i] = plan_product(products[i], a.rows, threads);
    first_task[i + 1] = first_task[i] + plans[i].n_tasks;
  }
  const size_t n = products.size();
  auto task = [&](int64_t id) {
    size_t i = 0;
    while (id >= first_task[i + 1]) ++i;
    run_task(a, products[i], plans[i], id - first_task[i]);
  };
  if (pool) pool->parallel_for(first_task[n], task);
  else for (int64_t i = 0; i < first_task[n]; ++i) task(i);
}

void run(const PreparedActivations& a, const PackedWeight& w, float* y, const Epilogue& ep,
         ThreadPool* pool) {
  const Product p{&w, nullptr, nullptr, y, ep};
  run(a, std::span(&p, 1), pool);
}

}  // namespace

namespace {

void check_cols(int64_t K, const PackedWeight& w) {
  if (K != w.cols()) {
    throw Error("matmul: activations have " + std::to_string(K) + " columns, weight has " +
                std::to_string(w.cols()));
  }
}

PreparedActivations prepared(const QuantizedActivations& x, const PackedWeight& w) {
  if (!is_quantized(w.format())) {
    throw Error(std::string("matmul: quantized activations need a q8_0/q4_0 weight, got ") +
                format_name(w.format()));
  }
  check_cols(x.cols(), w);
  return prepared_rows(x);
}

// f32 activations for an f32 or bf16 weight (the vdpbf16ps path reads them as bf16 pairs, made
// in a per-thread buffer).
PreparedActivations prepared_float(const float* x, int64_t M, int64_t K, const PackedWeight& w) {
  PreparedActivations a;
  a.rows = M;
  a.K = K;
  a.x = x;
  if (w.format() == WeightFormat::BF16 && active_kernels().bf16_wants_bf16_activations) {
    thread_local std::vector<uint32_t> pairs;
    const int64_t np = (K + 1) / 2;
    if (pairs.size() < size_t(M * np)) pairs.resize(size_t(M * np));
    for (int64_t m = 0; m < M; ++m) {
      for (int64_t i = 0; i < np; ++i) {
        const uint32_t lo = f32_to_bf16(x[m * K + 2 * i]);
        const uint32_t hi = 2 * i + 1 < K ? f32_to_bf16(x[m * K + 2 * i + 1]) : 0;
        pairs[size_t(m * np + i)] = lo | (hi << 16);
      }
    }
    a.x_bf16_pairs = pairs.data();
  }
  return a;
}

void run_row_groups(const PreparedActivations& a, const PackedWeight& w, std::span<const int64_t> groups,
                    float* y, ThreadPool* pool) {
  const int64_t total = row_groups(w.rows());
  for (int64_t g : groups) {
    if (g < 0 || g >= total) {
      throw Error("matmul_row_groups: group " + std::to_string(g) + " of a weight with " +
                  std::to_string(total) + " groups");
    }
  }
  const KernelTable& table = active_kernels();
  const int64_t M = a.rows, n = int64_t(groups.size()), ld = n * kGroupRows;
  const int width = M == 1 ? kGemvGroups : kTileGroups;
  const int64_t chunks = (n + width - 1) / width;
  auto chunk = [&](int64_t c) {
    const int64_t i0 = c * width;
    const int ng = int(std::min<int64_t>(width, n - i0));
    const uint8_t* ptrs[kGemvGroups];
    for (int i = 0; i < ng; ++i) ptrs[i] = w.group(groups[size_t(i0 + i)]);
    for (int64_t m0 = 0; m0 < M; m0 += kTileRows) {
      const int mr = int(std::min<int64_t>(kTileRows, M - m0));
      const TileFn tile = table.tile(w.format(), mr);
      if (mr == 1 || ng <= kTileGroups) {
        tile(a, m0, mr, ptrs, ng, y + m0 * ld + i0 * kGroupRows, ld);
      } else {
        for (int i = 0; i < ng; i += kTileGroups) {
          tile(a, m0, mr, ptrs + i, std::min(kTileGroups, ng - i), y + m0 * ld + (i0 + i) * kGroupRows, ld);
        }
      }
    }
  };
  // A handful of groups is cheaper than waking the pool.
  if (pool && chunks > 4) pool->parallel_for(chunks, chunk);
  else for (int64_t c = 0; c < chunks; ++c) chunk(c);
}

// f32 activations quantized into a per-thread buffer, for the f32-input entry points.
const QuantizedActivations& quantized_scratch(const float* x, int64_t M, int64_t K, ThreadPool* pool) {
  thread_local QuantizedActivations scratch;
  scratch.quantize(x, M, K, pool);
  return scratch;
}

}  // namespace

void matmul(const float* x, int64_t M, int64_t K, const PackedWeight& w, float* y,
            const Epilogue& epilogue, ThreadPool* pool) {
  check_cols(K, w);
  if (M <= 0) return;
  if (is_quantized(w.format())) matmul(quantized_scratch(x, M, K, pool), w, y, epilogue, pool);
  else run(prepared_float(x, M, K, w), w, y, epilogue, pool);
}

void matmul_row_groups(const float* x, int64_t M, int64_t K, const PackedWeight& w,
                       std::span<const int64_t> groups, float* y, ThreadPool* pool) {
  check_cols(K, w);
  if (M <= 0 || groups.empty()) return;
  if (is_quantized(w.format())) matmul_row_groups(quantized_scratch(x, M, K, pool), w, groups, y, pool);
  else run_row_groups(prepared_float(x, M, K, w), w, groups, y, pool);
}

void matmul_row_groups(const QuantizedActivations& x, const PackedWeight& w,
                       std::span<const int64_t> groups, float* y, ThreadPool* pool) {
  const PreparedActivations a = prepared(x, w);
  if (a.rows <= 0 || groups.empty()) return;
  run_row_groups(a, w, groups, y, pool);
}

void matmul(const QuantizedActivations& x, const PackedWeight& w, float* y,
            const Epilogue& epilogue, ThreadPool* pool) {
  const PreparedActivations a = prepared(x, w);
  if (a.rows <= 0) return;
  run(a, w, y, epilogue, pool);
}

void matmul_many(const QuantizedActivations& x, std::span<const MatmulOutput> outputs, ThreadPool* pool) {
  if (outputs.empty()) return;
  if (outputs.size() > 4) throw Error("matmul_many: at most 4 outputs");
  Product products[4];
  PreparedActivations a;
  for (size_t i = 0; i < outputs.size(); ++i) {
    if (!outputs[i].w || !outputs[i].y) throw Error("matmul_many: an output without weight or buffer");
    if (outputs[i].epilogue.act == Activation::SiluMul) throw Error("matmul_many: use matmul_silu_mul");
    a = prepared(x, *outputs[i].w);
    products[i] = {outputs[i].w, nullptr, nullptr, outputs[i].y, outputs[i].epilogue};
  }
  if (a.rows <= 0) return;
  run(a, std::span(products, outputs.size()), pool);
}

void matmul_silu_mul(const QuantizedActivations& x, const PackedWeight& gate, const PackedWeight& up,
                     const float* gate_bias, const float* up_bias, float* y, ThreadPool* pool) {
  const PreparedActivations a = prepared(x, gate);
  prepared(x, up);
  if (a.rows <= 0) return;
  const Product p{&gate, &up, up_bias, y, {gate_bias, Activation::SiluMul, nullptr}};
  run(a, std::span(&p, 1), pool);
}

}  // namespace taihri::kernels
