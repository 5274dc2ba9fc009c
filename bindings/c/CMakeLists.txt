# libtaihri.so: the C API (include/taihri/taihri_c.h) for ctypes, ROS nodes and other languages.
add_library(taihri_c SHARED c_api.cpp)
set_target_properties(taihri_c PROPERTIES OUTPUT_NAME taihri C_VISIBILITY_PRESET hidden CXX_VISIBILITY_PRESET hidden
                      VISIBILITY_INLINES_HIDDEN ON)
target_link_libraries(taihri_c PRIVATE taihri_session)
# Only the C functions are the interface; the static layers stay private to the library.
target_link_options(taihri_c PRIVATE -Wl,--exclude-libs,ALL)
target_include_directories(taihri_c PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/include>
                           $<BUILD_INTERFACE:${TAIHRI_GENERATED_INCLUDE}>)
# SONAME libtaihri.so.<major>: the C API's compatibility follows the project's major version.
set_target_properties(taihri_c PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
taihri_warnings(taihri_c)
