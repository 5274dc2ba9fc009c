# Kernels: one library holding every ISA path of this architecture (cmake/taihri.cmake,
# taihri_isa_sources: `*__<isa>.cpp` files get that ISA's flags, the rest the baseline ISA); the
# dispatcher picks a path at run time.
taihri_isa_sources(kernel_sources
  attention_q8.cpp
  cpu_features.cpp
  dispatch.cpp
  formats.cpp
  matmul.cpp
  matmul_generic.cpp
  matmul__avx2.cpp
  matmul__avx512.cpp
  matmul__avx512vnni.cpp
  matmul__avx512bf16.cpp
  matmul__neon.cpp
  matmul__dotprod.cpp
  matmul__i8mm.cpp
  ops_dispatch.cpp
  ops_generic.cpp
  ops__avx2.cpp
  ops__avx512.cpp
  ops__neon.cpp
  profile.cpp
  thread_pool.cpp)
taihri_library(taihri_kernels ${kernel_sources})
target_link_libraries(taihri_kernels PUBLIC Threads::Threads $<BUILD_INTERFACE:xsimd>)
