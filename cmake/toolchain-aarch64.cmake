# Cross-compiling for 64-bit ARM Linux with Debian's aarch64-linux-gnu GCC against an arm64 root
# holding the libraries (scripts/test-arm.sh builds one with mmdebstrap). On an ARM board, build
# natively without this file.
#
#   cmake -S . -B build-arm -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-aarch64.cmake -DTAIHRI_SYSROOT=<root>
#
# The baseline is plain armv8-a so one binary runs on every 64-bit ARM core; the dotprod and
# i8mm kernel files carry their own -march (taihri_isa_sources, cmake/taihri.cmake) and are
# chosen at run time.
# Programs built here run through qemu-aarch64 (ctest and gtest discovery use
# CMAKE_CROSSCOMPILING_EMULATOR); QEMU_CPU in the environment picks the emulated core.

set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(TAIHRI_SYSROOT "$ENV{HOME}/.cache/taihri/sysroot-arm64" CACHE PATH "arm64 root holding the target's libraries")
# try_compile projects re-read this file without the cache, so hand the root to them.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES TAIHRI_SYSROOT)
if(NOT EXISTS "${TAIHRI_SYSROOT}/usr/lib/aarch64-linux-gnu")
  message(FATAL_ERROR "no arm64 root at ${TAIHRI_SYSROOT}; scripts/test-arm.sh builds one")
endif()

set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_SYSROOT "${TAIHRI_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH "${TAIHRI_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

set(CMAKE_C_FLAGS_INIT "-march=armv8-a")
set(CMAKE_CXX_FLAGS_INIT "-march=armv8-a")
# The root was unpacked without an ld.so.cache, so the linker needs the library folders to
# resolve the dependencies of the libraries it links (OpenCV's pull in BLAS, GDAL, ...).
set(multiarch_libs "${TAIHRI_SYSROOT}/usr/lib/aarch64-linux-gnu:${TAIHRI_SYSROOT}/lib/aarch64-linux-gnu")
set(CMAKE_EXE_LINKER_FLAGS_INIT "-Wl,-rpath-link,${multiarch_libs}")
set(CMAKE_SHARED_LINKER_FLAGS_INIT "-Wl,-rpath-link,${multiarch_libs}")

# pkg-config (cpp-httplib for `taihri serve`) reads the root's .pc files, and the paths in them
# are taken inside the root.
set(ENV{PKG_CONFIG_LIBDIR} "${TAIHRI_SYSROOT}/usr/lib/aarch64-linux-gnu/pkgconfig:${TAIHRI_SYSROOT}/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_SYSROOT_DIR} "${TAIHRI_SYSROOT}")

set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64 -L "${TAIHRI_SYSROOT}")
