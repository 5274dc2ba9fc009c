// taihri_bench: Google Benchmark over kernels, tokenizer and model stages. The CPU features, the
// kernel paths in use and the rooflines (measured now, by this binary) are printed first, so
// every table says what it measured and against what.
//
// --kernels=core (default: the kernel targets on every path), all (every shape, format, path
// and thread count; hours), none (no kernel benchmarks, no roofline loops).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstring>
#include <string>

#include "bench/kernels_bench.h"
#include "kernels/cpu_features.h"

int main(int argc, char** argv) {
  std::printf("taihri_bench: cpu features: %s\n",
              taihri::kernels::describe(taihri::kernels::cpu_features()).c_str());
  taihri::bench::KernelSet kernel_set = taihri::bench::KernelSet::Core;
  int kept = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.rfind("--kernels=", 0) == 0) {
      const std::string v = arg.substr(10);
      if (v == "core") kernel_set = taihri::bench::KernelSet::Core;
      else if (v == "all") kernel_set = taihri::bench::KernelSet::All;
      else if (v == "none") kernel_set = taihri::bench::KernelSet::None;
      else {
        std::fprintf(stderr, "taihri_bench: --kernels takes core, all or none, got '%s'\n", v.c_str());
        return 1;
      }
      continue;
    }
    argv[kept++] = argv[i];
  }
  argc = kept;
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  taihri::bench::register_kernel_benchmarks(kernel_set);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
