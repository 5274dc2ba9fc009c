# What `cmake --install` puts where (GNUInstallDirs), in three components:
#   runtime  the `taihri` CLI, libtaihri.so.<major> (the C API), the Python module, the user docs
#   dev      the public headers, the static libraries of the C++ Session API and the namelink
#            libtaihri.so, the CMake package (taihri::taihri, taihri::session) and taihri.pc
#   demo     the demo model and its frames (optional: only `--component demo` or its package)
# Nothing of the tests, the benchmarks or the fixtures is installed.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(TAIHRI_INSTALL_PYTHONDIR "lib/python3/dist-packages" CACHE STRING
    "Where the Python module goes, relative to the prefix (Debian's python3 layout)")
set(TAIHRI_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/taihri")

install(TARGETS taihri RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)

# The C++ API is the Session library and the layers under it, each a static archive; the
# exported names are taihri::session, taihri::decode, ... and taihri::taihri for the C API.
set(TAIHRI_SESSION_LAYERS taihri_session taihri_eval taihri_decode taihri_qwen3vl taihri_image taihri_model
    taihri_tokenizer taihri_kernels)
foreach(layer ${TAIHRI_SESSION_LAYERS})
  string(REPLACE "taihri_" "" export_name ${layer})
  set_target_properties(${layer} PROPERTIES EXPORT_NAME ${export_name})
endforeach()
set_target_properties(taihri_c PROPERTIES EXPORT_NAME taihri)

install(TARGETS taihri_c ${TAIHRI_SESSION_LAYERS} EXPORT taihriTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT runtime NAMELINK_COMPONENT dev
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/taihri ${TAIHRI_GENERATED_INCLUDE}/taihri DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        COMPONENT dev FILES_MATCHING PATTERN "*.h")

install(EXPORT taihriTargets NAMESPACE taihri:: DESTINATION ${TAIHRI_INSTALL_CMAKEDIR} COMPONENT dev)
configure_package_config_file(cmake/taihriConfig.cmake.in ${CMAKE_BINARY_DIR}/cmake/taihriConfig.cmake
                              INSTALL_DESTINATION ${TAIHRI_INSTALL_CMAKEDIR})
# 0.x releases keep the C API and the SONAME (libtaihri.so.0) of their major version.
write_basic_package_version_file(${CMAKE_BINARY_DIR}/cmake/taihriConfigVersion.cmake
                                 COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_BINARY_DIR}/cmake/taihriConfig.cmake ${CMAKE_BINARY_DIR}/cmake/taihriConfigVersion.cmake
        DESTINATION ${TAIHRI_INSTALL_CMAKEDIR} COMPONENT dev)

# pkg-config finds the prefix from the file's own folder, so the installed tree can be moved.
file(RELATIVE_PATH TAIHRI_PC_TO_PREFIX "/prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/prefix")
string(REGEX REPLACE "/$" "" TAIHRI_PC_TO_PREFIX "${TAIHRI_PC_TO_PREFIX}")
configure_file(cmake/taihri.pc.in ${CMAKE_BINARY_DIR}/pkgconfig/taihri.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/pkgconfig/taihri.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT dev)

install(DIRECTORY python/taihri DESTINATION ${TAIHRI_INSTALL_PYTHONDIR} COMPONENT runtime
        PATTERN "__pycache__" EXCLUDE)
install(FILES README.md docs/json-schema.md docs/deploy-arm.md docs/python.md docs/serving.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT runtime)

install(FILES apps/demo/taihri-demo-q8.taihri DESTINATION ${CMAKE_INSTALL_DATADIR}/taihri/demo
        COMPONENT demo EXCLUDE_FROM_ALL)
install(DIRECTORY apps/demo/images DESTINATION ${CMAKE_INSTALL_DATADIR}/taihri/demo COMPONENT demo EXCLUDE_FROM_ALL)
