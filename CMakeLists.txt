cmake_minimum_required(VERSION 3.25)
project(taihri VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# A robot image builds the CLI and the libraries only: with both OFF neither GoogleTest nor
# Google Benchmark is looked for.
option(TAIHRI_BUILD_TESTS "Build the test suite (needs GoogleTest)" ${PROJECT_IS_TOP_LEVEL})
option(TAIHRI_BUILD_BENCH "Build the benchmark program taihri_bench (needs Google Benchmark)" ${PROJECT_IS_TOP_LEVEL})
option(TAIHRI_NATIVE "Compile everything with -march=native (the default build runs on any CPU of its architecture)" OFF)
option(TAIHRI_WERROR "Treat warnings in taihri's own code as errors (CI turns this on)" OFF)
# The libFuzzer targets of fuzz/ (scripts/fuzz.sh): clang only, and every library is then built
# with coverage instrumentation, so it gets a build folder of its own.
option(TAIHRI_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
set(TAIHRI_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined")
set(TAIHRI_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "The shared reference folder (fixtures, tokenizer, specs)")
set(TAIHRI_XSIMD_ROOT "$ENV{HOME}/.cache/taihri/xsimd13" CACHE PATH "Where scripts/setup.sh unpacked xsimd 13")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

include(cmake/taihri.cmake)
if(TAIHRI_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TAIHRI_BUILD_FUZZ needs clang (libFuzzer); configure with CMAKE_CXX_COMPILER=clang++-14")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
# The project's version, from project() above, for the CLI, the C API and the result JSON.
set(TAIHRI_GENERATED_INCLUDE ${CMAKE_BINARY_DIR}/include)
configure_file(cmake/version.h.in ${TAIHRI_GENERATED_INCLUDE}/taihri/version.h @ONLY)
# What the compiler embeds (__FILE__ in assertions, debug info) names sources relative to the
# repository and the build folder, so no path of the build machine ends up in a binary.
add_compile_options(-ffile-prefix-map=${CMAKE_SOURCE_DIR}/= -ffile-prefix-map=${CMAKE_BINARY_DIR}/=)

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
taihri_find_xsimd()
taihri_find_opencv()

add_subdirectory(kernels)
# The roofline probes: `taihri bench` needs them, so they build with or without TAIHRI_BUILD_BENCH.
add_subdirectory(bench/roofline)
add_subdirectory(tokenizer)
add_subdirectory(runtime)
add_subdirectory(weights_tools)
add_subdirectory(bindings)
add_subdirectory(apps)
include(cmake/install.cmake)
include(cmake/package.cmake)
if(TAIHRI_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(TAIHRI_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(TAIHRI_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
