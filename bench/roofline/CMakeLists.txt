# This machine's limits (read bandwidth, peak multiply-add rates per ISA), measured by the program
# that reports against them: `taihri bench` and taihri_bench. Not part of the library a robot
# links for inference.
taihri_isa_sources(roofline_sources
  roofline.cpp
  roofline__avx2.cpp
  roofline__avx512.cpp
  roofline__avx512vnni.cpp
  roofline__avx512bf16.cpp)
taihri_library(taihri_roofline ${roofline_sources})
target_link_libraries(taihri_roofline PUBLIC taihri_kernels)
