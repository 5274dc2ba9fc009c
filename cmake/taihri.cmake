# Shared build helpers: warnings, sanitizers, OpenCV without the all-modules package.

set(TAIHRI_ARCH "${CMAKE_SYSTEM_PROCESSOR}")
if(TAIHRI_ARCH MATCHES "^(x86_64|AMD64|amd64)$")
  set(TAIHRI_ARCH_X86 ON)
elseif(TAIHRI_ARCH MATCHES "^(aarch64|arm64|ARM64)$")
  set(TAIHRI_ARCH_ARM64 ON)
endif()

set(TAIHRI_COMMON_FLAGS "")
if(TAIHRI_NATIVE)
  list(APPEND TAIHRI_COMMON_FLAGS -march=native)
endif()
if(TAIHRI_SANITIZE)
  list(APPEND TAIHRI_COMMON_FLAGS -fsanitize=${TAIHRI_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${TAIHRI_SANITIZE})
endif()
add_compile_options(${TAIHRI_COMMON_FLAGS})

# Warnings for taihri's own targets (not for third-party headers, which come in as SYSTEM).
function(taihri_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
  if(TAIHRI_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(TAIHRI_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # With the sanitizers' instrumentation at -O1, GCC 12 flags libstdc++'s own std::function
    # moves inside std::regex (tests/grammar/oracle.cpp) as maybe-uninitialized.
    target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
  endif()
endfunction()

# Debian ships OpenCVConfig.cmake only with the all-modules libopencv-dev, so find the four
# modules we use directly and wrap them as imported targets.
function(taihri_find_opencv)
  find_path(TAIHRI_OPENCV_INCLUDE opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
  foreach(module core imgproc imgcodecs videoio)
    find_library(TAIHRI_OPENCV_${module} opencv_${module} REQUIRED)
    add_library(taihri_opencv_${module} UNKNOWN IMPORTED GLOBAL)
    set_target_properties(taihri_opencv_${module} PROPERTIES
      IMPORTED_LOCATION "${TAIHRI_OPENCV_${module}}"
      INTERFACE_INCLUDE_DIRECTORIES "${TAIHRI_OPENCV_INCLUDE}")
  endforeach()
  set_property(TARGET taihri_opencv_imgproc PROPERTY INTERFACE_LINK_LIBRARIES taihri_opencv_core)
  set_property(TARGET taihri_opencv_imgcodecs PROPERTY INTERFACE_LINK_LIBRARIES taihri_opencv_imgproc)
  set_property(TARGET taihri_opencv_videoio PROPERTY INTERFACE_LINK_LIBRARIES taihri_opencv_imgcodecs)
endfunction()

# A static library of taihri's own code from the sources listed after the target name (paths
# relative to the calling folder). Each folder's CMakeLists.txt lists its files, and its link line
# states which layers it may use.
function(taihri_library target)
  add_library(${target} STATIC ${ARGN})
  target_include_directories(${target} PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/include)
  taihri_warnings(${target})
endfunction()

# xsimd 13 is header-only; Debian's package config drags in xtl for std::complex support we do
# not use, so wrap the headers directly and check the version.
function(taihri_find_xsimd)
  # The headers are the same for every architecture, so a cross build takes them from the host.
  find_path(TAIHRI_XSIMD_INCLUDE xsimd/xsimd.hpp PATHS "${TAIHRI_XSIMD_ROOT}/usr/include" NO_DEFAULT_PATH
            NO_CMAKE_FIND_ROOT_PATH)
  if(NOT TAIHRI_XSIMD_INCLUDE)
    message(FATAL_ERROR "xsimd 13 not found under ${TAIHRI_XSIMD_ROOT}; run scripts/setup.sh")
  endif()
  file(STRINGS "${TAIHRI_XSIMD_INCLUDE}/xsimd/config/xsimd_config.hpp" major REGEX "define XSIMD_VERSION_MAJOR")
  if(NOT major MATCHES "XSIMD_VERSION_MAJOR 13")
    message(FATAL_ERROR "xsimd under ${TAIHRI_XSIMD_ROOT} is not version 13 (${major})")
  endif()
  add_library(xsimd INTERFACE IMPORTED GLOBAL)
  set_target_properties(xsimd PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${TAIHRI_XSIMD_INCLUDE}")
endfunction()
