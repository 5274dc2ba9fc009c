# libFuzzer targets (docs/fuzzing.md): one program per input the program reads, each built from one
# fuzz/<name>.cpp. The top-level TAIHRI_BUILD_FUZZ option instruments every library for coverage;
# scripts/fuzz.sh configures this with clang-14 and the sanitizers and runs each target.
set(fuzz_link_taihri taihri_session taihri_eval nlohmann_json::nlohmann_json)
set(TAIHRI_FUZZ_TARGETS "")

# taihri_fuzzer(<name> [SOURCES extra.cpp...] [LIBS lib...]): fuzz/<name>.cpp plus the extra
# sources (relative to the repository), linked with the libraries and libFuzzer's main.
function(taihri_fuzzer name)
  cmake_parse_arguments(arg "" "" "SOURCES;LIBS" ${ARGN})
  list(TRANSFORM arg_SOURCES PREPEND ${CMAKE_SOURCE_DIR}/)
  add_executable(${name} ${name}.cpp ${arg_SOURCES})
  target_link_libraries(${name} PRIVATE ${arg_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/include
                             ${CMAKE_SOURCE_DIR}/tests)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  taihri_warnings(${name})
  set(TAIHRI_FUZZ_TARGETS ${TAIHRI_FUZZ_TARGETS} ${name} PARENT_SCOPE)
endfunction()

taihri_fuzzer(model_file_fuzzer LIBS taihri_qwen3vl taihri_tokenizer)
taihri_fuzzer(tokenizer_json_fuzzer LIBS taihri_tokenizer)
taihri_fuzzer(tokenizer_blob_fuzzer LIBS taihri_tokenizer)
taihri_fuzzer(tokenizer_encode_decode_fuzzer LIBS taihri_tokenizer)
target_compile_definitions(tokenizer_encode_decode_fuzzer PRIVATE
                           TAIHRI_DEMO_TOKENIZER="${CMAKE_SOURCE_DIR}/apps/demo/hf/tokenizer.json")
taihri_fuzzer(answer_parser_fuzzer LIBS ${fuzz_link_taihri})
taihri_fuzzer(grammar_token_stream_fuzzer
              SOURCES tests/grammar/oracle.cpp tests/grammar/vocabularies.cpp
              LIBS taihri_session)
target_compile_definitions(grammar_token_stream_fuzzer PRIVATE TAIHRI_SHARED_DIR="${TAIHRI_SHARED_DIR}")
taihri_fuzzer(eval_ground_truth_fuzzer LIBS ${fuzz_link_taihri})
taihri_fuzzer(eval_predictions_fuzzer LIBS ${fuzz_link_taihri})
taihri_fuzzer(extrinsics_fuzzer LIBS ${fuzz_link_taihri})
taihri_fuzzer(camera_info_fuzzer LIBS ${fuzz_link_taihri})
taihri_fuzzer(image_decode_fuzzer LIBS taihri_image_file)
taihri_fuzzer(safetensors_header_fuzzer LIBS taihri_weights_tools)
taihri_fuzzer(hf_config_fuzzer LIBS taihri_weights_tools)
taihri_fuzzer(request_json_fuzzer SOURCES apps/request_json.cpp LIBS ${fuzz_link_taihri})

add_custom_target(fuzz_targets DEPENDS ${TAIHRI_FUZZ_TARGETS})

# The seed of model_file_fuzzer (fuzz/corpus/model_file_fuzzer), rewritten with this when the
# format changes.
add_executable(model_seed_writer model_seed_writer.cpp)
target_link_libraries(model_seed_writer PRIVATE taihri_weights_tools taihri_tokenizer nlohmann_json::nlohmann_json)
target_include_directories(model_seed_writer PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/include
                           ${CMAKE_SOURCE_DIR}/tests)
set_target_properties(model_seed_writer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
taihri_warnings(model_seed_writer)
