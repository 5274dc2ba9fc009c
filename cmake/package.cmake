# Debian packages of the install components (cmake/install.cmake), made by `cpack -G DEB` in the
# build folder (scripts/package.sh):
#   taihri         runtime: the CLI, libtaihri.so.<major>, the Python module, the user docs
#   libtaihri-dev  dev: headers, static libraries, CMake and pkg-config files
#   taihri-demo    demo: the demo model and its frames (Architecture: all)
# The runtime package's Depends come from dpkg-shlibdeps on the binaries. dpkg-shlibdeps needs
# the target's dpkg database, which a cross build's unpacked root lacks, so a cross build is
# given them in TAIHRI_DEB_DEPENDS (scripts/package.sh takes the native build's, after checking
# that both builds link the same libraries).
set(TAIHRI_DEB_DEPENDS "" CACHE STRING "Depends of the taihri package; empty: dpkg-shlibdeps")
set(TAIHRI_DEB_MAINTAINER "taihri.cpp developers" CACHE STRING "Maintainer field of the Debian packages")

if(TAIHRI_ARCH_X86)
  set(TAIHRI_DEB_ARCH amd64)
elseif(TAIHRI_ARCH_ARM64)
  set(TAIHRI_DEB_ARCH arm64)
else()
  set(TAIHRI_DEB_ARCH "${CMAKE_SYSTEM_PROCESSOR}")
endif()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME taihri)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "${TAIHRI_DEB_MAINTAINER}")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_PACKAGE_DIRECTORY ${CMAKE_BINARY_DIR}/packages)
set(CPACK_COMPONENTS_ALL runtime dev demo)
set(CPACK_DEB_COMPONENT_INSTALL ON)
# Each component's description: its first line is the package's summary.
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_RELEASE 1)
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE ${TAIHRI_DEB_ARCH})
set(taihri_deb_version "${PROJECT_VERSION}-${CPACK_DEBIAN_PACKAGE_RELEASE}")

set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME taihri)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SECTION science)
set(CPACK_COMPONENT_RUNTIME_DESCRIPTION
    "TAIHRI 3D human keypoints on robot CPUs: CLI, C library and Python module\n\
The taihri command (run, serve, convert, inspect, ...), libtaihri.so (the C API) and the\n\
python3 module taihri (ctypes over libtaihri; it needs python3-numpy).")
if(TAIHRI_DEB_DEPENDS)
  set(CPACK_DEBIAN_RUNTIME_PACKAGE_DEPENDS "${TAIHRI_DEB_DEPENDS}")
else()
  set(CPACK_DEBIAN_RUNTIME_PACKAGE_SHLIBDEPS ON)
endif()
set(CPACK_DEBIAN_RUNTIME_PACKAGE_RECOMMENDS "python3, python3-numpy")
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SUGGESTS "taihri-demo")
# A shlibs file for libtaihri.so.<major> and the ldconfig trigger.
set(CPACK_DEBIAN_PACKAGE_GENERATE_SHLIBS ON)
set(CPACK_DEBIAN_PACKAGE_GENERATE_SHLIBS_POLICY ">=")

set(CPACK_DEBIAN_DEV_PACKAGE_NAME libtaihri-dev)
set(CPACK_DEBIAN_DEV_PACKAGE_SECTION libdevel)
set(CPACK_COMPONENT_DEV_DESCRIPTION
    "TAIHRI keypoint runtime: development files\n\
Headers (taihri/session.h, taihri/taihri_c.h, ...), the static libraries of the C++ Session\n\
API, the CMake package (find_package(taihri): taihri::taihri, taihri::session) and taihri.pc.")
# The static libraries link OpenCV core; libtaihri.so is the namelink to the runtime package's.
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS "taihri (= ${taihri_deb_version}), libopencv-core-dev")

set(CPACK_DEBIAN_DEMO_PACKAGE_NAME taihri-demo)
set(CPACK_DEBIAN_DEMO_PACKAGE_SECTION science)
set(CPACK_DEBIAN_DEMO_PACKAGE_ARCHITECTURE all)
set(CPACK_COMPONENT_DEMO_DESCRIPTION
    "TAIHRI keypoint runtime: the demo model\n\
A 5.6 M-parameter Qwen3-VL demo model (q8) and four synthetic camera frames with their\n\
intrinsics, in /usr/share/taihri/demo.")

# A cross build without TAIHRI_DEB_DEPENDS stops at `cpack` time, not at configure time.
set(CPACK_PROJECT_CONFIG_FILE ${CMAKE_BINARY_DIR}/cmake/cpack_checks.cmake)
file(WRITE ${CMAKE_BINARY_DIR}/cmake/cpack_checks.cmake
     "if(CPACK_GENERATOR STREQUAL \"DEB\" AND \"${CMAKE_CROSSCOMPILING}\" AND NOT \"${TAIHRI_DEB_DEPENDS}\")\n"
     "  message(FATAL_ERROR \"a cross build's taihri package needs -DTAIHRI_DEB_DEPENDS=... \"\n"
     "          \"(dpkg-shlibdeps cannot read the target's libraries); scripts/package.sh sets it\")\n"
     "endif()\n")
include(CPack)
