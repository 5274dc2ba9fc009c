// The axes the kernel tests are parameterised over (weight format, ISA path, shape) and their
// readable names, so `--gtest_filter='*Q4_0*dotprod*'` picks one case and every failing case is
// reported on its own. Every ISA of this build's architecture is a case; one the CPU lacks skips.
#pragma once

#include <gtest/gtest.h>

#include <cctype>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "kernels/dispatch.h"
#include "kernels/formats.h"

namespace taihri::kernels {

inline std::vector<float> random_values(size_t n, uint32_t seed, float scale = 1.0f) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> dist(0.0f, scale);
  std::vector<float> v(n);
  for (float& x : v) x = dist(rng);
  return v;
}

inline const std::vector<WeightFormat>& all_formats() {
  static const std::vector<WeightFormat> formats = {WeightFormat::F32, WeightFormat::BF16,
                                                    WeightFormat::Q8_0, WeightFormat::Q4_0};
  return formats;
}

inline bool is_integer(WeightFormat f) { return f == WeightFormat::Q8_0 || f == WeightFormat::Q4_0; }

// Test-name spelling of a format: upper case, as in `*Q4_0*`.
inline std::string format_label(WeightFormat f) {
  std::string s = format_name(f);
  for (char& c : s) c = char(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// Every kernel path of this architecture, supported by this CPU or not.
inline const std::vector<Isa>& architecture_isas() {
#if defined(__x86_64__)
  static const std::vector<Isa> isas = {Isa::Generic, Isa::Avx2, Isa::Avx512, Isa::Avx512Vnni, Isa::Avx512Bf16};
#elif defined(__aarch64__)
  static const std::vector<Isa> isas = {Isa::Generic, Isa::Neon, Isa::Dotprod, Isa::I8mm};
#else
  static const std::vector<Isa> isas = {Isa::Generic};
#endif
  return isas;
}

// Restores the ISA the process started with, whatever a test switched to.
class IsaGuard {
 public:
  IsaGuard() : saved_(active_isa()) {}
  ~IsaGuard() { set_isa(saved_); }
  IsaGuard(const IsaGuard&) = delete;
  IsaGuard& operator=(const IsaGuard&) = delete;

 private:
  Isa saved_;
};

// Skips the calling test where the CPU or the build lacks `isa`, else switches to it.
#define TAIHRI_USE_ISA_OR_SKIP(isa)                                                      \
  do {                                                                                   \
    if (!isa_supported(isa)) GTEST_SKIP() << isa_name(isa) << " is not supported here"; \
    set_isa(isa);                                                                        \
  } while (0)

}  // namespace taihri::kernels
