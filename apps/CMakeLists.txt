# The `taihri` command: one file per subcommand, each registering itself (apps/command.h).
# Image files as the CLI reads them, a library of their own for the tests and fuzz/.
taihri_library(taihri_image_file image_file.cpp)
target_link_libraries(taihri_image_file PUBLIC taihri_image PRIVATE taihri_opencv_imgcodecs)
add_executable(taihri main.cpp flags.cpp camera_flags.cpp progress.cpp overlay.cpp
               cmd_run.cpp cmd_parse.cpp cmd_eval.cpp cmd_align.cpp cmd_inspect.cpp cmd_convert.cpp
               cmd_bench.cpp cmd_cpu.cpp cmd_make_random.cpp cmd_tokenize.cpp cmd_preprocess.cpp
               cmd_verify_fixture.cpp)
target_link_libraries(taihri PRIVATE taihri_image_file taihri_session taihri_eval taihri_fixture taihri_weights_tools
                      taihri_opencv_imgcodecs nlohmann_json::nlohmann_json)
taihri_warnings(taihri)
