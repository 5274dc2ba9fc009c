# A project outside the main build that uses an installed taihri the way robot code does:
# find_package(taihri) with CMAKE_PREFIX_PATH at the install (scripts/check-packages.sh points it
# at the packages unpacked into a scratch root). consumer_c links the C API (taihri::taihri),
# consumer_session the C++ Session API (taihri::session); both answer one frame and print the
# result JSON.
cmake_minimum_required(VERSION 3.25)
project(taihri_consumer LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(taihri CONFIG REQUIRED)

add_executable(consumer_c consumer_c.c ppm.c)
target_link_libraries(consumer_c PRIVATE taihri::taihri)
target_compile_options(consumer_c PRIVATE -Wall -Wextra -Werror)

add_executable(consumer_session consumer_session.cpp ppm.c)
target_link_libraries(consumer_session PRIVATE taihri::session)
target_compile_options(consumer_session PRIVATE -Wall -Wextra -Werror)
