// Kernel benchmarks of taihri_bench: matmul shapes of Qwen3-VL-2B/4B per format, ISA path and
// thread count, with counters against the roofline measured at start-up by the same binary.
#pragma once

#include <string>

namespace taihri::bench {

enum class KernelSet { None, Core, All };

// Measures the read bandwidth and the per-ISA peaks (printed), then registers the benchmarks.
void register_kernel_benchmarks(KernelSet set);
// The f32 ops (norms, softmax, activations, attention) on every ISA path; single thread.
void register_ops_benchmarks();

}  // namespace taihri::bench
