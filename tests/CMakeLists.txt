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
file(GLOB test_areas LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(area_dir ${test_areas})
  if(NOT IS_DIRECTORY ${area_dir} OR NOT EXISTS ${area_dir}/CMakeLists.txt AND NOT EXISTS ${area_dir})
    continue()
  endif()
  get_filename_component(area ${area_dir} NAME)
  if(area STREQUAL "data")
    continue()
  endif()
  file(GLOB area_sources CONFIGURE_DEPENDS ${area_dir}/*.cpp)
  if(NOT area_sources)
    continue()
  endif()
  set(target taihri_${area}_tests)
  add_executable(${target} ${area_sources})
  target_link_libraries(${target} PRIVATE taihri_weights_tools taihri_runtime GTest::gtest GTest::gtest_main
                        nlohmann_json::nlohmann_json taihri_opencv_imgcodecs)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${target} PRIVATE
    TAIHRI_SHARED_DIR="${TAIHRI_SHARED_DIR}"
    TAIHRI_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    TAIHRI_CLI="${taihri_cli}")
  add_dependencies(${target} taihri)
  taihri_warnings(${target})
  gtest_discover_tests(${target} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS ${area})
endforeach()
