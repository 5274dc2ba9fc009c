// Marks one iteration of a kernel's inner loop as an llvm-mca code region, so bench/arm_mca.sh
// can predict its cycles on ARM cores we do not have. Only with -DTAIHRI_MCA_MARKERS: otherwise
// the marks are nothing and the kernels compile as they ship. The region's name
// `<isa>_q<bits>_<rows>x<cols>_k<k>` is the register tile (kernels/README.md) and the k one
// iteration covers, which the script turns into multiply-accumulates per iteration.
#pragma once

#if defined(TAIHRI_MCA_MARKERS)
#define TAIHRI_MCA_BEGIN(isa, bits, rows, cols, k)                        \
  asm volatile("# LLVM-MCA-BEGIN " isa "_q%c0_%c1x%c2_k%c3" ::"i"(bits), \
               "i"(rows), "i"(cols), "i"(k))
#define TAIHRI_MCA_END() asm volatile("# LLVM-MCA-END")
#else
#define TAIHRI_MCA_BEGIN(isa, bits, rows, cols, k) \
  do {                                             \
  } while (0)
#define TAIHRI_MCA_END() \
  do {                   \
  } while (0)
#endif
