// This machine's limits, measured by the binary that reports against them (bandwidth here
// swings by tens of percent between runs, so a fraction of the roofline is only meaningful
// against a roofline measured in the same run).
#pragma once

#include <cstddef>

#include "kernels/dispatch.h"
#include "kernels/formats.h"

namespace taihri::kernels {
class ThreadPool;
}  // namespace taihri::kernels

namespace taihri::roofline {

using kernels::Isa;
using kernels::ThreadPool;
using kernels::WeightFormat;

// Sequential read bandwidth in GB/s (1e9 bytes/s): one stream per thread over its share of a
// `bytes` buffer far larger than the caches, best of `repeats`. The buffer asks for 2 MiB huge
// pages, as ModelFile's mapping of the weights does: with 4 KiB pages the same loop read 57 GB/s
// where it reads 74 with huge pages (this project's VM, 2 threads).
double measure_read_bandwidth(ThreadPool* pool, size_t bytes = size_t(512) << 20, int repeats = 4);

// Seconds for all threads of `pool` to read `bytes` at `data` once, each thread one contiguous
// share: the bandwidth a streaming kernel over the same bytes could reach at that moment, so
// benchmarks can alternate it with the kernel and cancel the drift of a shared machine.
double time_read(const void* data, size_t bytes, ThreadPool* pool);

// A buffer of `bytes` in huge pages (as measure_read_bandwidth reads), touched once, for a
// benchmark to alternate timed reads of it with its own work: `taihri bench` reads it between
// decode steps, so the decode and the read it is divided by share the same seconds of a host
// whose bandwidth drifts.
class ReadProbe {
 public:
  ReadProbe(size_t bytes, ThreadPool* pool);
  ~ReadProbe();
  ReadProbe(const ReadProbe&) = delete;
  ReadProbe& operator=(const ReadProbe&) = delete;
  // Seconds for the pool's threads to read the whole buffer once (time_read).
  double read() const;
  size_t bytes() const { return bytes_; }

 private:
  void* data_ = nullptr;
  size_t bytes_ = 0;
  ThreadPool* pool_ = nullptr;
};

// Peak throughput in GOP/s (a multiply-add counts as 2 ops) of the instruction the matmul of
// `format` uses on `isa`: vpdpbusd (avx512vnni), vpmaddubsw+vpmaddwd+vpaddd (avx512, avx2) for
// q8_0/q4_0; FMA for f32 and bf16, vdpbf16ps for bf16 on avx512bf16. Returns 0 where there is no
// such loop (generic). Independent accumulator chains, all threads of the pool.
double measure_peak_gops(Isa isa, WeightFormat format, ThreadPool* pool);
// Seconds for every thread of `pool` to run `iterations` rounds of that loop once, with the ops
// they performed in `ops` (0 and 0 where there is no loop): GEMM benchmarks alternate it with the
// kernel, as GEMV benchmarks alternate time_read, so the peak they divide by is the one of the
// same seconds.
double time_peak(Isa isa, WeightFormat format, ThreadPool* pool, int64_t iterations, double* ops);
// The name of that instruction, for reports.
const char* peak_instruction(Isa isa, WeightFormat format);

}  // namespace taihri::roofline
