# The `taihri` command: one file per subcommand, each registering itself (apps/command.h).
file(GLOB app_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(taihri ${app_sources})
target_link_libraries(taihri PRIVATE taihri_weights_tools taihri_runtime taihri_opencv_imgcodecs
                      nlohmann_json::nlohmann_json)
taihri_warnings(taihri)
target_compile_definitions(taihri PRIVATE TAIHRI_DEFAULT_TOKENIZER="${TAIHRI_SHARED_DIR}/tokenizer/tokenizer.json")

# libtaihri.so: the C API (include/taihri/taihri_c.h) for ctypes, ROS nodes and other languages.
add_library(taihri_c SHARED ${CMAKE_CURRENT_SOURCE_DIR}/capi/c_api.cpp)
set_target_properties(taihri_c PROPERTIES OUTPUT_NAME taihri C_VISIBILITY_PRESET hidden CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_link_libraries(taihri_c PRIVATE taihri_runtime)
# Only the C functions are the interface; the static layers stay private to the library.
target_link_options(taihri_c PRIVATE -Wl,--exclude-libs,ALL)
target_include_directories(taihri_c PUBLIC ${CMAKE_SOURCE_DIR}/include)
taihri_warnings(taihri_c)
