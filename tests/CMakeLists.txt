# One GoogleTest program per subfolder (tests/<area>/*_test.cpp -> taihri_<area>_tests), so a
# kernel's test is found by its name and areas build independently.
include(GoogleTest)

# Tests start the CLI with std::system; in a cross build that too has to go through the emulator.
set(taihri_cli "$<TARGET_FILE:taihri>")
if(CMAKE_CROSSCOMPILING_EMULATOR)
  list(JOIN CMAKE_CROSSCOMPILING_EMULATOR "\" \"" emulator)
  set(taihri_cli "${CMAKE_BINARY_DIR}/bin/taihri-emulated")
  file(GENERATE OUTPUT "${taihri_cli}"
       CONTENT "#!/bin/sh\nexec \"${emulator}\" \"$<TARGET_FILE:taihri>\" \"$@\"\n"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
endif()
# Tiny random models (fixture shapes) made once per ctest run for the end-to-end areas: one with
# the stock Qwen3 vocabulary, one with TAIHRI's single-token markers, joints and bins.
set(TAIHRI_TINY_MODEL ${CMAKE_BINARY_DIR}/test-models/tiny_random.taihri)
set(TAIHRI_TINY_TAIHRI_MODEL ${CMAKE_BINARY_DIR}/test-models/tiny_random_taihri_vocab.taihri)
add_test(NAME make_tiny_random_models
         COMMAND sh -c "mkdir -p ${CMAKE_BINARY_DIR}/test-models && \
                        ${taihri_cli} make-random --preset tiny --seed 7 --out ${TAIHRI_TINY_MODEL} \
                          --tokenizer ${TAIHRI_SHARED_DIR}/tokenizer/tokenizer.json && \
                        ${taihri_cli} make-random --preset tiny --seed 7 --out ${TAIHRI_TINY_TAIHRI_MODEL} \
                          --tokenizer ${TAIHRI_SHARED_DIR}/tokenizer/tokenizer_taihri.json")
set_tests_properties(make_tiny_random_models PROPERTIES FIXTURES_SETUP tiny_models)
set(areas_needing_models session)
# The demo model (apps/demo/hf: bf16 weights trained by scripts/demo_model) converted to each
# weight type once per ctest run, for tests/demo.
set(TAIHRI_DEMO_MODELS ${CMAKE_BINARY_DIR}/test-models/demo)
set(demo_hf ${CMAKE_SOURCE_DIR}/apps/demo/hf)
add_test(NAME convert_demo_models
         COMMAND sh -c "mkdir -p ${TAIHRI_DEMO_MODELS} && \
                        ${taihri_cli} convert ${demo_hf} ${TAIHRI_DEMO_MODELS}/taihri-demo-f32.taihri --weights f32 && \
                        ${taihri_cli} convert ${demo_hf} ${TAIHRI_DEMO_MODELS}/taihri-demo-q8.taihri --weights q8 && \
                        ${taihri_cli} convert ${demo_hf} ${TAIHRI_DEMO_MODELS}/taihri-demo-q4.taihri --weights q4")
set_tests_properties(convert_demo_models PROPERTIES FIXTURES_SETUP demo_models)
# Scratch files of the tests live in the build tree (std::filesystem::temp_directory_path and
# ::testing::TempDir both follow TMPDIR), so two builds testing at once on one machine cannot
# overwrite each other's files.
set(test_tmp ${CMAKE_BINARY_DIR}/test-tmp)
file(MAKE_DIRECTORY ${test_tmp})
# Every folder of C++ tests is an area (data/ holds their inputs; c_api/ is the C program below;
# consumer/ is a project of its own against the installed packages, scripts/check-packages.sh).
set(test_areas cli convert demo forward grammar kernels model_file preprocess quant serve session taihri tokenizer)
foreach(area ${test_areas})
  set(area_dir ${CMAKE_CURRENT_SOURCE_DIR}/${area})
  file(GLOB area_sources CONFIGURE_DEPENDS ${area_dir}/*.cpp)
  if(NOT area_sources)
    continue()
  endif()
  set(target taihri_${area}_tests)
  add_executable(${target} ${area_sources})
  target_link_libraries(${target} PRIVATE taihri_session taihri_eval taihri_fixture taihri_weights_tools
                        taihri_image_file taihri_overlay GTest::gtest GTest::gtest_main nlohmann_json::nlohmann_json Eigen3::Eigen
                        taihri_opencv_videoio)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${target} PRIVATE
    TAIHRI_SHARED_DIR="${TAIHRI_SHARED_DIR}"
    TAIHRI_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    TAIHRI_CLI="${taihri_cli}"
    TAIHRI_TINY_MODEL="${TAIHRI_TINY_MODEL}"
    TAIHRI_TINY_TAIHRI_MODEL="${TAIHRI_TINY_TAIHRI_MODEL}"
    TAIHRI_EMULATED=$<BOOL:${CMAKE_CROSSCOMPILING_EMULATOR}>)
  add_dependencies(${target} taihri)
  taihri_warnings(${target})
  set(extra_properties "")
  if(area IN_LIST areas_needing_models)
    set(extra_properties FIXTURES_REQUIRED tiny_models)
  elseif(area STREQUAL "demo")
    # Its own timeout, so that emulated runs (scripts/test-arm.sh gives every other test 180 s)
    # can run the f32 model's slow emulated path on a few images; natively it takes 15 s.
    set(extra_properties FIXTURES_REQUIRED demo_models TIMEOUT 600)
    target_compile_definitions(${target} PRIVATE TAIHRI_DEMO_DIR="${CMAKE_SOURCE_DIR}/apps/demo"
                                                 TAIHRI_DEMO_MODELS="${TAIHRI_DEMO_MODELS}")
  elseif(area STREQUAL "cli")
    # The taihri command on the demo model as a user runs it: inputs, flags, help, output.
    set(extra_properties FIXTURES_REQUIRED demo_models)
    target_compile_definitions(${target} PRIVATE TAIHRI_DEMO_DIR="${CMAKE_SOURCE_DIR}/apps/demo"
                                                 TAIHRI_DEMO_MODELS="${TAIHRI_DEMO_MODELS}")
  elseif(area STREQUAL "serve")
    # Starts `taihri serve` on the committed demo model and talks to it with httplib's client.
    target_link_libraries(${target} PRIVATE PkgConfig::CPP_HTTPLIB)
    target_compile_definitions(${target} PRIVATE TAIHRI_DEMO_DIR="${CMAKE_SOURCE_DIR}/apps/demo")
  endif()
  gtest_discover_tests(${target} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS ${area} ${extra_properties}
                                  ENVIRONMENT "TMPDIR=${test_tmp}")
endforeach()

# What a robot installs names no folder of the machine that built it. Sanitizer builds are never
# installed, and their instrumentation records each object's source path, which
# -ffile-prefix-map does not rewrite.
if(NOT TAIHRI_SANITIZE)
  add_test(NAME no_build_paths_in_binaries
           COMMAND sh -c "for f in \"$<TARGET_FILE:taihri>\" \"$<TARGET_FILE:taihri_c>\"; do \
                            if grep -aqF -e '${CMAKE_SOURCE_DIR}' -e '${CMAKE_BINARY_DIR}' -e '${TAIHRI_SHARED_DIR}' \"$f\"; then \
                              echo \"$f holds a path of the build machine\"; exit 1; \
                            fi; \
                          done")
  set_tests_properties(no_build_paths_in_binaries PROPERTIES LABELS build)
endif()

# The Python module (python/taihri, ctypes over libtaihri.so) on Debian's python3 with numpy and
# PIL (scripts/setup.sh installs them), against the CLI's answers on the demo model.
# A cross build's library cannot load into the build machine's python.
if(NOT CMAKE_CROSSCOMPILING)
  set(TAIHRI_PYTHON3 /usr/bin/python3 CACHE FILEPATH "python3 with numpy and PIL, for the Python module's tests")
  add_test(NAME python_module COMMAND ${TAIHRI_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_session.py)
  set_tests_properties(python_module PROPERTIES LABELS python
                       ENVIRONMENT "TAIHRI_LIBRARY=$<TARGET_FILE:taihri_c>;TAIHRI_CLI=${taihri_cli};TAIHRI_DEMO_DIR=${CMAKE_SOURCE_DIR}/apps/demo;TMPDIR=${test_tmp}")
endif()

# The C API from a C program.
add_executable(taihri_c_api_test ${CMAKE_CURRENT_SOURCE_DIR}/c_api/c_api_test.c)
target_link_libraries(taihri_c_api_test PRIVATE taihri_c)
set_target_properties(taihri_c_api_test PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_compile_options(taihri_c_api_test PRIVATE -Wall -Wextra $<$<BOOL:${TAIHRI_WERROR}>:-Werror>)
add_test(NAME c_api COMMAND taihri_c_api_test ${TAIHRI_TINY_MODEL})
set_tests_properties(c_api PROPERTIES FIXTURES_REQUIRED tiny_models LABELS c_api)
