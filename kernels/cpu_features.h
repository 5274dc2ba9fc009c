// What the CPU (and the OS, for x86 register state) supports, read once at start-up.
#pragma once

#include <string>

namespace taihri::kernels {

struct CpuFeatures {
  // x86-64
  bool avx2 = false;        // with FMA and F16C
  bool avx512 = false;      // F, CD, BW, DQ, VL with ZMM state enabled by the OS
  bool avx512vnni = false;
  bool avx512bf16 = false;
  // aarch64
  bool neon = false;
  bool dotprod = false;
  bool i8mm = false;
};

const CpuFeatures& cpu_features();
std::string describe(const CpuFeatures& f);

}  // namespace taihri::kernels
