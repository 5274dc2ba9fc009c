// Internal: the peak-throughput loops of bench/roofline/roofline.h, one per ISA file. Each runs
// `iterations` rounds of independent accumulator chains and returns the ops it performed.
#pragma once

#include <cstdint>

namespace taihri::roofline {

#if defined(__x86_64__)
namespace avx2 {
double int8_dot_peak_loop(int64_t iterations);
double fma_peak_loop(int64_t iterations);
}  // namespace avx2
namespace avx512 {
double int8_dot_peak_loop(int64_t iterations);
double fma_peak_loop(int64_t iterations);
}  // namespace avx512
namespace avx512vnni {
double int8_dot_peak_loop(int64_t iterations);
}  // namespace avx512vnni
namespace avx512bf16 {
double bf16_dot_peak_loop(int64_t iterations);
}  // namespace avx512bf16
#endif

}  // namespace taihri::roofline
