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
# states which layers it may use. The build tree's include folders are not part of what is
# installed (cmake/install.cmake gives the installed libraries include/ alone); a dependency that
# only the library's own sources use is linked as $<BUILD_INTERFACE:...> so that the installed
# package does not ask for it.
function(taihri_library target)
  add_library(${target} STATIC ${ARGN})
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}>
                             $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/include> $<BUILD_INTERFACE:${TAIHRI_GENERATED_INCLUDE}>)
  taihri_warnings(${target})
endfunction()

# Sets out_var to the sources listed after it that belong to this architecture. A file named
# `*__<isa>.cpp` is compiled with that ISA's flags and no other file is, so the baseline code runs
# on any CPU of the architecture and a dispatcher picks the faster path at run time; a file of the
# other architecture's ISAs is left out. Call it from the folder that adds the target (source file
# properties belong to a folder).
function(taihri_isa_sources out_var)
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
  foreach(src ${ARGN})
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
        message(FATAL_ERROR "source file ${src}: unknown ISA suffix '${isa}'")
      endif()
      if(isa_flags_${isa})
        set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${isa_flags_${isa}}")
      endif()
    endif()
    list(APPEND selected ${src})
  endforeach()
  set(${out_var} ${selected} PARENT_SCOPE)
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
