// Benchmarks of the dispatched f32 ops: op_<name>/<shape>/<isa>, single thread, with GB/s of
// data read and written (elementwise ops, norms) or GFLOP/s (attention).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "bench/kernels_bench.h"
#include "kernels/attention_q8.h"
#include "kernels/dispatch.h"
#include "kernels/matmul.h"
#include "kernels/ops.h"

namespace taihri::bench {
namespace {

using kernels::Isa;

std::vector<float> wave(size_t n, float scale) {
  std::vector<float> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = scale * std::sin(float(i) * 0.731f);
  return v;
}

// Runs body() per iteration and reports `bytes` (or `flops`) per iteration as a rate.
template <class Body>
void timed(benchmark::State& state, Isa isa, double bytes, double flops, Body body) {
  kernels::set_isa(isa);
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    body();
    benchmark::ClobberMemory();
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double it = double(state.iterations());
  if (bytes > 0) state.counters["GB/s"] = bytes * it / s * 1e-9;
  if (flops > 0) state.counters["GFLOP/s"] = flops * it / s * 1e-9;
}

void register_op(const std::string& name, Isa isa, std::function<void(benchmark::State&)> fn) {
  benchmark::RegisterBenchmark((name + "/" + kernels::isa_name(isa)).c_str(), fn)
      ->UseRealTime()
      ->Unit(benchmark::kMicrosecond);
}

}  // namespace

void register_ops_benchmarks() {
  for (Isa isa : kernels::supported_isas()) {
    for (int64_t rows : {1, 512}) {
      register_op("op_rmsnorm/2048/rows:" + std::to_string(rows), isa, [isa, rows](benchmark::State& st) {
        const int64_t dim = 2048;
        std::vector<float> x = wave(size_t(rows * dim), 3.0f), w = wave(size_t(dim), 1.0f);
        timed(st, isa, double(rows * dim) * 8, 0, [&] { kernels::rmsnorm(x.data(), w.data(), x.data(), rows, dim, 1e-6f); });
      });
    }
    register_op("op_layernorm/1024/rows:1024", isa, [isa](benchmark::State& st) {
      const int64_t dim = 1024, rows = 1024;
      std::vector<float> x = wave(size_t(rows * dim), 3.0f), w = wave(size_t(dim), 1.0f), b = wave(size_t(dim), 0.1f);
      timed(st, isa, double(rows * dim) * 8, 0,
            [&] { kernels::layernorm(x.data(), w.data(), b.data(), x.data(), rows, dim, 1e-6f); });
    });
    register_op("op_softmax/151936", isa, [isa](benchmark::State& st) {
      const std::vector<float> src = wave(151936, 8.0f);
      std::vector<float> x = src;
      timed(st, isa, 151936.0 * 8, 0, [&] {
        std::copy(src.begin(), src.end(), x.begin());
        kernels::softmax(x.data(), int64_t(x.size()));
      });
    });
    // A ViT attention pass of TAIHRI's frame: 64 query rows of 3,300 scores, e^(s - max) per row
    // and the int8 quantization of the result (kernels/attention_q8.cpp).
    register_op("op_exp_minus_max/rows:64/n:3300", isa, [isa](benchmark::State& st) {
      const int64_t rows = 64, n = 3300;
      const std::vector<float> src = wave(size_t(rows * n), 8.0f);
      std::vector<float> x = src;
      timed(st, isa, double(rows * n) * 8, 0, [&] {
        std::copy(src.begin(), src.end(), x.begin());
        for (int64_t r = 0; r < rows; ++r) benchmark::DoNotOptimize(kernels::exp_minus_max(x.data() + r * n, n));
      });
    });
    register_op("op_quantize_q8_0/rows:64/K:3328", isa, [isa](benchmark::State& st) {
      const int64_t rows = 64, K = 3328;
      const std::vector<float> x = wave(size_t(rows * K), 1.0f);
      kernels::QuantizedActivations q;
      timed(st, isa, double(rows * K) * 5, 0, [&] { q.quantize(x.data(), rows, K); });
    });
    // The q8/q4 schemes' f32 patch embedding: 3,300 patches of 1,536 values to 1,024 at TAIHRI's
    // frame, a third of them here (one thread's share of two is 1,650).
    register_op("op_matmul_f32/M:1100/N:1024/K:1536", isa, [isa](benchmark::State& st) {
      const int64_t M = 1100, N = 1024, K = 1536;
      const std::vector<float> x = wave(size_t(M * K), 1.0f), w = wave(size_t(N * K), 0.05f), b = wave(size_t(N), 0.1f);
      std::vector<float> y(size_t(M * N));
      timed(st, isa, 0, 2.0 * double(M * N * K), [&] { kernels::matmul_f32(x.data(), w.data(), b.data(), y.data(), M, N, K); });
    });
    for (const char* op : {"gelu_tanh", "gelu_erf", "silu"}) {
      register_op(std::string("op_") + op + "/4194304", isa, [isa, op](benchmark::State& st) {
        const std::vector<float> src = wave(size_t(1) << 22, 4.0f);
        std::vector<float> x = src;
        const std::string name = op;
        timed(st, isa, double(x.size()) * 8, 0, [&] {
          std::copy(src.begin(), src.end(), x.begin());
          if (name == "gelu_tanh") kernels::gelu_tanh(x.data(), int64_t(x.size()));
          else if (name == "gelu_erf") kernels::gelu_erf(x.data(), int64_t(x.size()));
          else kernels::silu(x.data(), int64_t(x.size()));
        });
      });
    }
    // Decode: one query against a 4096-token cache (head_dim 128); ViT: 1024 patches (head_dim 64).
    register_op("op_attention/decode/n_k:4096/d:128", isa, [isa](benchmark::State& st) {
      const int64_t n_k = 4096, d = 128;
      const std::vector<float> q = wave(size_t(d), 0.3f), k = wave(size_t(n_k * d), 0.3f), v = wave(size_t(n_k * d), 1.0f);
      std::vector<float> out(static_cast<size_t>(d));
      timed(st, isa, double(2 * n_k * d) * 4, 4.0 * double(n_k * d), [&] {
        kernels::attention_f32(q.data(), d, k.data(), v.data(), d, out.data(), d, 1, n_k, d, 0.088f, true, n_k - 1);
      });
    });
    register_op("op_attention_f16kv/decode/n_k:4096/d:128", isa, [isa](benchmark::State& st) {
      const int64_t n_k = 4096, d = 128;
      const std::vector<float> q = wave(size_t(d), 0.3f), k = wave(size_t(n_k * d), 0.3f), v = wave(size_t(n_k * d), 1.0f);
      std::vector<uint16_t> k16(k.size()), v16(v.size());
      kernels::f32_to_f16_row(k.data(), k16.data(), int64_t(k.size()));
      kernels::f32_to_f16_row(v.data(), v16.data(), int64_t(v.size()));
      std::vector<float> out(static_cast<size_t>(d));
      timed(st, isa, double(2 * n_k * d) * 2, 4.0 * double(n_k * d), [&] {
        kernels::attention_f16kv(q.data(), d, k16.data(), v16.data(), d, out.data(), d, 1, n_k, d, 0.088f, true,
                                 n_k - 1);
      });
    });
    // A decode step's GQA group: the query heads of one KV head in one call (2 for the 2B, 4 for
    // the 4B), rows head_dim apart, against 512 tokens of an f16 cache.
    for (int64_t group : {2, 4}) {
      register_op("op_attention_f16kv/decode_group:" + std::to_string(group) + "/n_k:512/d:128", isa,
                  [isa, group](benchmark::State& st) {
        const int64_t n_k = 512, d = 128;
        const std::vector<float> q = wave(size_t(group * d), 0.3f), k = wave(size_t(n_k * d), 0.3f),
                                 v = wave(size_t(n_k * d), 1.0f);
        std::vector<uint16_t> k16(k.size()), v16(v.size());
        kernels::f32_to_f16_row(k.data(), k16.data(), int64_t(k.size()));
        kernels::f32_to_f16_row(v.data(), v16.data(), int64_t(v.size()));
        std::vector<float> out(q.size());
        timed(st, isa, double(2 * n_k * d) * 2, 4.0 * double(group * n_k * d), [&] {
          kernels::attention_f16kv(q.data(), d, k16.data(), v16.data(), d, out.data(), d, group, n_k, d, 0.088f,
                                   false, 0);
        });
      });
    }
    // ViT: a 448x448 image (1,024 patches) and the TAIHRI frame of a 640x480, f = 600 camera
    // (3,300 patches), one head.
    for (int64_t n : {1024, 3300}) {
    register_op("op_attention/vit/n:" + std::to_string(n) + "/d:64", isa, [isa, n](benchmark::State& st) {
      const int64_t d = 64;
      const std::vector<float> q = wave(size_t(n * d), 0.3f), k = wave(size_t(n * d), 0.3f), v = wave(size_t(n * d), 1.0f);
      std::vector<float> out(size_t(n * d));
      timed(st, isa, 0, 4.0 * double(n) * double(n) * double(d), [&] {
        kernels::attention_f32(q.data(), d, k.data(), v.data(), d, out.data(), d, n, n, d, 0.125f, false, 0);
      });
    });
    // The same as two int8 products (the ViT of q8/q4 models).
    register_op("op_attention_q8/vit/n:" + std::to_string(n) + "/d:64", isa, [isa, n](benchmark::State& st) {
      const int64_t d = 64;
      const std::vector<float> q = wave(size_t(n * d), 0.3f), k = wave(size_t(n * d), 0.3f), v = wave(size_t(n * d), 1.0f);
      std::vector<float> out(size_t(n * d));
      timed(st, isa, 0, 4.0 * double(n) * double(n) * double(d), [&] {
        kernels::attention_q8(q.data(), d, k.data(), v.data(), d, out.data(), d, n, n, d, 0.125f);
      });
    });
    }
  }
}

}  // namespace taihri::bench
