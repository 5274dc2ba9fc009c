#include "bench/roofline/roofline.h"

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include <algorithm>
#include <chrono>
#include <cstring>
#include <memory>
#include <new>
#include <vector>

#include "bench/roofline/roofline_loops.h"
#include "kernels/thread_pool.h"

namespace taihri::roofline {
namespace {

// Anonymous memory in 2 MiB huge pages where the kernel gives them (the way ModelFile maps the
// weights, runtime/model/model_file.cpp), else in base pages.
void* map_huge(size_t bytes) {
#if defined(__linux__)
  void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) throw std::bad_alloc();
#if defined(MADV_HUGEPAGE)
  madvise(p, bytes, MADV_HUGEPAGE);
#endif
  return p;
#else
  return new uint64_t[bytes / sizeof(uint64_t)];
#endif
}

void unmap_huge(void* p, size_t bytes) {
#if defined(__linux__)
  munmap(p, bytes);
#else
  (void)bytes;
  delete[] static_cast<uint64_t*>(p);
#endif
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

using PeakLoop = double (*)(int64_t);

PeakLoop peak_loop(Isa isa, WeightFormat format) {
#if defined(__x86_64__)
  const bool integer = format == WeightFormat::Q8_0 || format == WeightFormat::Q4_0;
  switch (isa) {
    case Isa::Avx2: return integer ? avx2::int8_dot_peak_loop : avx2::fma_peak_loop;
    case Isa::Avx512: return integer ? avx512::int8_dot_peak_loop : avx512::fma_peak_loop;
    case Isa::Avx512Vnni: return integer ? avx512vnni::int8_dot_peak_loop : avx512::fma_peak_loop;
    case Isa::Avx512Bf16:
      return integer ? avx512vnni::int8_dot_peak_loop
                     : format == WeightFormat::BF16 ? avx512bf16::bf16_dot_peak_loop : avx512::fma_peak_loop;
    default: return nullptr;
  }
#else
  (void)isa;
  (void)format;
  return nullptr;
#endif
}

// Runs loop(iterations) on every thread at once: wall seconds, and the ops of all threads.
double run_peak_once(PeakLoop loop, ThreadPool* pool, int64_t iterations, double* ops) {
  const int threads = pool ? pool->size() : 1;
  std::vector<double> per_thread(static_cast<size_t>(threads));
  const auto t0 = std::chrono::steady_clock::now();
  if (pool) pool->parallel_for(threads, [&](int64_t t) { per_thread[size_t(t)] = loop(iterations); });
  else per_thread[0] = loop(iterations);
  const double s = seconds_since(t0);
  *ops = 0;
  for (double o : per_thread) *ops += o;
  return s;
}

}  // namespace

double time_read(const void* data, size_t bytes, ThreadPool* pool) {
  const int threads = pool ? pool->size() : 1;
  const auto* words = static_cast<const uint64_t*>(data);
  const size_t n = bytes / sizeof(uint64_t);
  std::vector<uint64_t> sinks(static_cast<size_t>(threads));
  auto read_share = [&](int64_t t) {
    const size_t w0 = n * size_t(t) / size_t(threads), w1 = n * size_t(t + 1) / size_t(threads);
    uint64_t acc[8] = {};
    size_t i = w0;
    for (; i + 8 <= w1; i += 8) {
      for (int j = 0; j < 8; ++j) acc[j] += words[i + size_t(j)];
    }
    for (; i < w1; ++i) acc[0] += words[i];
    uint64_t s = 0;
    for (uint64_t a : acc) s += a;
    sinks[size_t(t)] = s;
  };
  const auto t0 = std::chrono::steady_clock::now();
  if (pool) pool->parallel_for(threads, read_share);
  else read_share(0);
  const double s = seconds_since(t0);
  volatile uint64_t sink = sinks[0];
  (void)sink;
  return s;
}

ReadProbe::ReadProbe(size_t bytes, ThreadPool* pool)
    : bytes_(bytes / sizeof(uint64_t) * sizeof(uint64_t)), pool_(pool) {
  if (bytes_ == 0) throw std::bad_alloc();
  data_ = map_huge(bytes_);
  // Every page touched first, so the timed reads see reads, not page faults.
  auto* words = static_cast<uint64_t*>(data_);
  const size_t n = bytes_ / sizeof(uint64_t);
  const int threads = pool ? pool->size() : 1;
  auto fill = [&](int64_t t) {
    const size_t w0 = n * size_t(t) / size_t(threads), w1 = n * size_t(t + 1) / size_t(threads);
    for (size_t i = w0; i < w1; ++i) words[i] = i;
  };
  if (pool) pool->parallel_for(threads, fill);
  else fill(0);
}

ReadProbe::~ReadProbe() { unmap_huge(data_, bytes_); }

double ReadProbe::read() const { return time_read(data_, bytes_, pool_); }

double measure_read_bandwidth(ThreadPool* pool, size_t bytes, int repeats) {
  const ReadProbe probe(bytes, pool);
  double best = 0;
  for (int rep = 0; rep < repeats; ++rep) best = std::max(best, double(probe.bytes()) / probe.read() * 1e-9);
  return best;
}

const char* peak_instruction(Isa isa, WeightFormat format) {
  const bool integer = format == WeightFormat::Q8_0 || format == WeightFormat::Q4_0;
  switch (isa) {
    case Isa::Avx2: return integer ? "avx2 vpmaddubsw+vpmaddwd+vpaddd" : "avx2 vfmadd (ymm)";
    case Isa::Avx512: return integer ? "avx512bw vpmaddubsw+vpmaddwd+vpaddd" : "avx512 vfmadd (zmm)";
    case Isa::Avx512Vnni: return integer ? "avx512vnni vpdpbusd" : "avx512 vfmadd (zmm)";
    case Isa::Avx512Bf16:
      return integer ? "avx512vnni vpdpbusd"
                     : format == WeightFormat::BF16 ? "avx512bf16 vdpbf16ps" : "avx512 vfmadd (zmm)";
    default: return "none";
  }
}

double measure_peak_gops(Isa isa, WeightFormat format, ThreadPool* pool) {
  const PeakLoop loop = peak_loop(isa, format);
  if (!loop) return 0;
  double best = 0;
  for (int rep = 0; rep < 3; ++rep) {
    double ops = 0;
    const double s = run_peak_once(loop, pool, 20'000'000, &ops);
    best = std::max(best, ops / s * 1e-9);
  }
  return best;
}

double time_peak(Isa isa, WeightFormat format, ThreadPool* pool, int64_t iterations, double* ops) {
  *ops = 0;
  const PeakLoop loop = peak_loop(isa, format);
  return loop ? run_peak_once(loop, pool, iterations, ops) : 0;
}

}  // namespace taihri::roofline
