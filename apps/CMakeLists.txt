# The `taihri` command: one file per subcommand, each registering itself (apps/command.h).
# `taihri serve` uses Debian's cpp-httplib (libcpp-httplib-dev), which ships a pkg-config file and
# a compiled library; its Cflags carry the feature macros the library was built with, which the
# header's class layouts depend on. GLOBAL: tests/serve drives the server with httplib's client.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)

# The serve debug page, compiled in from its HTML at configure time.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/serve/debug_page.html TAIHRI_DEBUG_PAGE)
configure_file(serve/debug_page.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/debug_page.cpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS serve/debug_page.html)

# Image files as the CLI reads them, a library of their own for the tests and fuzz/.
taihri_library(taihri_image_file image_file.cpp)
target_link_libraries(taihri_image_file PUBLIC taihri_image PRIVATE taihri_opencv_imgcodecs)

# The overlay picture and where it goes, a library of their own for the tests.
taihri_library(taihri_overlay overlay.cpp)
target_link_libraries(taihri_overlay PUBLIC taihri_session taihri_opencv_imgproc PRIVATE taihri_opencv_imgcodecs)

add_executable(taihri main.cpp flags.cpp camera_source.cpp run_frames.cpp video_frames.cpp progress.cpp request_json.cpp run_stream.cpp
               cmd_run.cpp cmd_parse.cpp cmd_eval.cpp cmd_align.cpp cmd_inspect.cpp cmd_convert.cpp
               cmd_bench.cpp bench_profile.cpp cmd_cpu.cpp cmd_make_random.cpp cmd_tokenize.cpp cmd_preprocess.cpp
               cmd_verify_fixture.cpp cmd_serve.cpp
               serve/deadline_stream.cpp serve/image_bytes.cpp serve/metrics.cpp serve/server.cpp
               serve/session_pool.cpp ${CMAKE_CURRENT_BINARY_DIR}/debug_page.cpp)
target_link_libraries(taihri PRIVATE taihri_image_file taihri_overlay taihri_session taihri_eval taihri_fixture taihri_weights_tools
                      taihri_roofline taihri_opencv_videoio nlohmann_json::nlohmann_json PkgConfig::CPP_HTTPLIB)
taihri_warnings(taihri)
