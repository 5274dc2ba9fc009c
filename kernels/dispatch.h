// Run-time choice of the kernel instruction set. The best path this CPU supports is chosen at
// start-up; TAIHRI_ISA=generic|avx2|avx512|avx512vnni|avx512bf16|neon|dotprod|i8mm forces one
// (a path the CPU or the build lacks is an error, never an illegal instruction).
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace taihri::kernels {

// Ascending ladders: each level uses every instruction of the levels below it.
// x86-64: generic < avx2 < avx512 (F/BW/DQ/VL) < avx512vnni < avx512bf16.
// aarch64: generic < neon < dotprod < i8mm.
enum class Isa { Generic, Avx2, Avx512, Avx512Vnni, Avx512Bf16, Neon, Dotprod, I8mm };

const char* isa_name(Isa isa);
// Throws taihri::Error naming the accepted values.
Isa parse_isa(std::string_view name);
// Compiled into this binary and runnable on this CPU.
bool isa_supported(Isa isa);
std::vector<Isa> supported_isas();
Isa best_isa();

// The path in use: TAIHRI_ISA if set (checked on first use), else best_isa().
Isa active_isa();
// Switches every kernel entry point to `isa` (tests, benchmarks, --isa); throws taihri::Error
// when it is not supported. Not thread-safe against kernels running at the same time.
void set_isa(Isa isa);

// One line per kernel family: which function runs for each weight format and op, for --verbose
// and benchmark headers.
std::string describe_kernels();

}  // namespace taihri::kernels
