# The `taihri` command: one file per subcommand, each registering itself (apps/command.h).
add_executable(taihri main.cpp flags.cpp progress.cpp overlay.cpp
               cmd_run.cpp cmd_parse.cpp cmd_eval.cpp cmd_align.cpp cmd_inspect.cpp cmd_convert.cpp
               cmd_bench.cpp cmd_cpu.cpp cmd_make_random.cpp cmd_tokenize.cpp cmd_preprocess.cpp
               cmd_verify_fixture.cpp)
target_link_libraries(taihri PRIVATE taihri_session taihri_eval taihri_fixture taihri_weights_tools
                      taihri_roofline taihri_opencv_imgcodecs nlohmann_json::nlohmann_json)
taihri_warnings(taihri)
