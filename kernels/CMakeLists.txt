# Kernels: one library holding every ISA path of this architecture. A file named `*__<isa>.cpp`
# is compiled with that ISA's flags and nothing else is; the baseline files use the plain ISA,
# and the dispatcher picks a path at run time.
file(GLOB_RECURSE kernel_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)

# GCC 12's AVX-512 headers self-initialise "undefined" vectors (_mm512_undefined_*), which
# -W(maybe-)uninitialized reports inside every intrinsic that uses one (clang, for the fuzz
# build, knows only the second flag).
set(isa_flags_avx2        -mavx2 -mfma -mf16c -mbmi2 $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>
                          -Wno-uninitialized)
set(isa_flags_avx512      ${isa_flags_avx2} -mavx512f -mavx512cd -mavx512bw -mavx512vl -mavx512dq)
set(isa_flags_avx512vnni  ${isa_flags_avx512} -mavx512vnni)
set(isa_flags_avx512bf16  ${isa_flags_avx512} -mavx512bf16)
set(isa_flags_neon        "")
set(isa_flags_dotprod     -march=armv8.2-a+dotprod)
set(isa_flags_i8mm        -march=armv8.6-a+dotprod+i8mm)
set(x86_isas avx2 avx512 avx512vnni avx512bf16)
set(arm_isas neon dotprod i8mm)

set(selected "")
foreach(src ${kernel_sources})
  get_filename_component(name ${src} NAME_WE)
  if(name MATCHES "__([a-z0-9]+)$")
    set(isa ${CMAKE_MATCH_1})
    if(isa IN_LIST x86_isas AND NOT TAIHRI_ARCH_X86)
      continue()
    endif()
    if(isa IN_LIST arm_isas AND NOT TAIHRI_ARCH_ARM64)
      continue()
    endif()
    if(NOT DEFINED isa_flags_${isa})
      message(FATAL_ERROR "kernel file ${src}: unknown ISA suffix '${isa}'")
    endif()
    if(isa_flags_${isa})
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${isa_flags_${isa}}")
    endif()
  endif()
  list(APPEND selected ${src})
endforeach()

add_library(taihri_kernels STATIC ${selected})
target_include_directories(taihri_kernels PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/include)
target_link_libraries(taihri_kernels PUBLIC Threads::Threads xsimd)
taihri_warnings(taihri_kernels)
