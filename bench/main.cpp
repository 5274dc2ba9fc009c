// taihri_bench: Google Benchmark over kernels, tokenizer and model stages. The CPU features and
// the kernel paths in use are printed first, so every table says what it measured.
#include <benchmark/benchmark.h>

#include <cstdio>

#include "kernels/cpu_features.h"

int main(int argc, char** argv) {
  std::printf("taihri_bench: cpu features: %s\n",
              taihri::kernels::describe(taihri::kernels::cpu_features()).c_str());
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
