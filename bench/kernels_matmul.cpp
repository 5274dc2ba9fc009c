// Matmul benchmarks. Names: <format>_<gemv|gemm>/<K>x<N>[/M:<rows>]/threads:<T>/<isa>, so
// --benchmark_filter picks a family, a shape, a thread count or a path. Counters: GB/s of
// weights streamed and its fraction of the measured read bandwidth (gemv), GOP/s and its
// fraction of the measured peak of the path's instruction (gemm).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "bench/kernels_bench.h"
#include "bench/roofline/roofline.h"
#include "kernels/dispatch.h"
#include "kernels/formats.h"
#include "kernels/matmul.h"
#include "kernels/ops.h"
#include "kernels/thread_pool.h"

namespace taihri::bench {
namespace {

using kernels::Isa;
using kernels::WeightFormat;

kernels::ThreadPool& pool_for(int threads) {
  static std::map<int, std::unique_ptr<kernels::ThreadPool>> pools;
  auto& p = pools[threads];
  if (!p) p = std::make_unique<kernels::ThreadPool>(threads);
  return *p;
}

// Packed weights with random content of realistic range, written straight into the packed
// layout (quantizing 300M f32 values with the reference code would dominate the run).
std::vector<uint8_t> random_packed(WeightFormat f, int64_t N, int64_t K, uint64_t seed) {
  std::vector<uint8_t> bytes(kernels::packed_bytes(f, kernels::kLayoutRows16, 16, N, K));
  uint64_t s = seed * 0x9E3779B97F4A7C15ull + 1;
  auto next = [&] {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
  };
  if (f == WeightFormat::F32 || f == WeightFormat::BF16) {
    for (size_t i = 0; i < bytes.size(); i += 4) {
      const float v = (float(next() % 2001) - 1000.0f) * 1e-5f;
      uint32_t bits;
      if (f == WeightFormat::F32) std::memcpy(&bits, &v, 4);
      else bits = kernels::f32_to_bf16(v) | (uint32_t(kernels::f32_to_bf16(-v)) << 16);
      std::memcpy(&bytes[i], &bits, 4);
    }
    return bytes;
  }
  for (size_t i = 0; i + 8 <= bytes.size(); i += 8) {
    const uint64_t r = next();
    std::memcpy(&bytes[i], &r, 8);
  }
  const uint64_t block_bytes = uint64_t(kernels::rows16_block_bytes(f));
  const uint16_t scale = kernels::f32_to_f16(1e-3f);
  for (uint64_t b = 0; b < bytes.size(); b += block_bytes) {
    for (int r = 0; r < kernels::kGroupRows; ++r) {
      std::memcpy(&bytes[b + uint64_t(kernels::rows16_scale_offset(r))], &scale, 2);
    }
  }
  return bytes;
}

struct Case {
  WeightFormat format;
  int64_t K, N, M;
  int threads;
  Isa isa;
};

const char* short_name(WeightFormat f) {
  switch (f) {
    case WeightFormat::F32: return "f32";
    case WeightFormat::BF16: return "bf16";
    case WeightFormat::Q8_0: return "q8";
    case WeightFormat::Q4_0: return "q4";
  }
  return "?";
}

void run_case(benchmark::State& state, const Case& c) {
  kernels::set_isa(c.isa);
  kernels::ThreadPool& pool = pool_for(c.threads);
  const bool gemv = c.M <= 4;
  const uint64_t wbytes = kernels::packed_bytes(c.format, kernels::kLayoutRows16, 16, c.N, c.K);
  // Decode streams every weight once per token, so GEMV cycles through copies that together
  // exceed the L3 cache; GEMM reuses its weights from cache, as prefill does.
  const int copies = gemv ? int(std::max<uint64_t>(1, (uint64_t(160) << 20) / wbytes + 1)) : 1;
  std::vector<std::vector<uint8_t>> storage;
  std::vector<kernels::PackedWeight> weights;
  for (int i = 0; i < copies; ++i) {
    storage.push_back(random_packed(c.format, c.N, c.K, uint64_t(i + 1)));
    weights.push_back(kernels::PackedWeight::view(c.format, c.N, c.K, storage.back().data(), wbytes));
  }
  std::vector<float> x(size_t(c.M * c.K)), y(size_t(c.M * c.N));
  for (size_t i = 0; i < x.size(); ++i) x[i] = std::sin(float(i) * 0.37f);
  size_t next = 0;
  // The shared host's bandwidth drifts by tens of percent within seconds, so a GEMV is compared
  // with a plain read of the same weights by the same threads, alternated with it: after each
  // pass over all copies, one untimed-for-the-kernel read pass over them.
  double kernel_seconds = 0, read_seconds = 0, read_bytes = 0, peak_seconds = 0, peak_ops = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    kernels::matmul(x.data(), c.M, c.K, weights[next], y.data(), {}, &pool);
    benchmark::DoNotOptimize(y.data());
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(s);
    kernel_seconds += s;
    next = (next + 1) % weights.size();
    if (gemv && (next == 0 || read_seconds == 0)) {
      for (size_t i = 0; i < storage.size(); ++i) read_seconds += roofline::time_read(storage[i].data(), wbytes, &pool);
      read_bytes += double(wbytes) * double(storage.size());
    }
    if (!gemv) {
      // About 2 ms of the peak loop after each product (2-15 ms), long enough that waking the
      // pool is under 1% of it.
      double ops = 0;
      peak_seconds += roofline::time_peak(c.isa, c.format, &pool, 1'000'000, &ops);
      peak_ops += ops;
    }
  }
  const double iters = double(state.iterations());
  if (gemv) {
    const double gbs = double(wbytes) * 1e-9 * iters / kernel_seconds;
    const double read_gbs = read_bytes * 1e-9 / read_seconds;
    state.counters["GB/s"] = gbs;
    state.counters["read_GB/s"] = read_gbs;
    state.counters["roofline"] = gbs / read_gbs;
  } else {
    const double seconds = kernel_seconds;
    const double gops = 2.0 * double(c.M) * double(c.N) * double(c.K) * 1e-9 * iters / seconds;
    state.counters["GOP/s"] = gops;
    if (peak_seconds > 0) {
      const double peak = peak_ops * 1e-9 / peak_seconds;
      state.counters["peak_GOP/s"] = peak;
      state.counters["roofline"] = gops / peak;
    }
  }
}

void register_case(const Case& c) {
  std::string name = std::string(short_name(c.format)) + (c.M <= 4 ? "_gemv/" : "_gemm/") +
                     std::to_string(c.K) + "x" + std::to_string(c.N);
  if (c.M > 1) name += "/M:" + std::to_string(c.M);
  name += "/threads:" + std::to_string(c.threads) + "/" + kernels::isa_name(c.isa);
  benchmark::RegisterBenchmark(name.c_str(), [c](benchmark::State& s) { run_case(s, c); })
      ->UseManualTime()
      ->Unit(benchmark::kMicrosecond);
}

struct KN {
  int64_t K, N;
};

}  // namespace

void register_kernel_benchmarks(KernelSet set) {
  if (set == KernelSet::None) return;
  const std::vector<Isa> isas = kernels::supported_isas();
  const WeightFormat all_formats[] = {WeightFormat::Q4_0, WeightFormat::Q8_0, WeightFormat::BF16,
                                      WeightFormat::F32};

  // The start-up table, for the record; each benchmark's `roofline` divides by the read or peak
  // loop it alternates with its own kernel.
  std::printf("taihri_bench: %s\n", kernels::describe_kernels().c_str());
  for (int threads : {1, 2}) {
    std::printf("roofline: read bandwidth, %d thread(s): %.1f GB/s\n", threads,
                roofline::measure_read_bandwidth(&pool_for(threads)));
    for (Isa isa : isas) {
      for (WeightFormat f : all_formats) {
        if (f == WeightFormat::Q4_0) continue;  // same instruction as q8_0
        const double p = roofline::measure_peak_gops(isa, f, &pool_for(threads));
        if (p > 0) {
          std::printf("roofline: %-10s %-4s %d thread(s): %7.1f GOP/s (%s)\n", kernels::isa_name(isa),
                      kernels::format_name(f), threads, p, roofline::peak_instruction(isa, f));
        }
      }
    }
  }
  std::fflush(stdout);

  // Qwen3-VL text (2B: hidden 2048, 16 q / 8 kv heads of 128, MLP 6144; 4B: hidden 2560, 32 q /
  // 8 kv heads, MLP 9728; vocab 151936) and vision (hidden 1024, MLP 4096, merger 4096 -> 2048).
  const std::vector<KN> text_2b = {{2048, 2048}, {2048, 1024}, {2048, 12288}, {6144, 2048}, {2048, 151936}};
  const std::vector<KN> text_4b = {{2560, 4096}, {2560, 1024}, {2560, 19456}, {9728, 2560}, {2560, 151936}};
  const std::vector<KN> vision = {{1024, 3072}, {1024, 1024}, {1024, 4096}, {4096, 1024}, {4096, 4096}, {4096, 2048}};

  register_ops_benchmarks();
  if (set == KernelSet::Core) {
    // The targets on every path, one and two threads.
    for (Isa isa : isas) {
      for (int threads : {1, 2}) {
        for (KN s : {KN{2048, 12288}, KN{6144, 2048}}) {
          register_case({WeightFormat::Q4_0, s.K, s.N, 1, threads, isa});
          register_case({WeightFormat::Q8_0, s.K, s.N, 1, threads, isa});
        }
        if (isa == Isa::Generic) continue;  // seconds per iteration
        for (WeightFormat f : {WeightFormat::Q8_0, WeightFormat::Q4_0}) {
          register_case({f, 2048, 2048, 512, threads, isa});
          register_case({f, 2048, 12288, 512, threads, isa});
        }
      }
    }
    return;
  }
  for (Isa isa : isas) {
    for (int threads : {1, 2}) {
      for (WeightFormat f : all_formats) {
        const bool big = f == WeightFormat::F32 || f == WeightFormat::BF16;
        for (const auto* shapes : {&text_2b, &text_4b}) {
          for (KN s : *shapes) {
            if (big && s.N > 100000) continue;  // gigabytes of f32 head
            register_case({f, s.K, s.N, 1, threads, isa});
            if (isa != Isa::Generic) register_case({f, s.K, s.N, 512, threads, isa});
          }
        }
        if (isa == Isa::Generic) continue;
        for (KN s : vision) {
          register_case({f, s.K, s.N, 1024, threads, isa});
          register_case({f, s.K, s.N, 4096, threads, isa});
        }
      }
    }
  }
}

}  // namespace taihri::bench
