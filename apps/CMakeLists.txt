# The `taihri` command: one file per subcommand, each registering itself (apps/command.h).
file(GLOB app_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(taihri ${app_sources})
target_link_libraries(taihri PRIVATE taihri_weights_tools taihri_runtime taihri_opencv_imgcodecs
                      nlohmann_json::nlohmann_json)
taihri_warnings(taihri)
target_compile_definitions(taihri PRIVATE TAIHRI_DEFAULT_TOKENIZER="${TAIHRI_SHARED_DIR}/tokenizer/tokenizer.json")
