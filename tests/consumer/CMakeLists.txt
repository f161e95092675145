# A tiny controller project that uses an installed rapid: find_package(rapid), a motor header
# generated at build time, and the Qt-free libraries rapid::robots and rapid::ident linked into
# a C++ program. Built by tests/consumer/run_consumer_test.cmake (ctest consumer_find_package)
# against a temporary install prefix.
cmake_minimum_required(VERSION 3.25)
project(rapid_consumer LANGUAGES C CXX)

find_package(rapid 0.1 REQUIRED)
set(MOTOR_JSON "${RAPID_MOTOR_DIR}/maxon-amax22-64.json" CACHE FILEPATH "motor parameter file")

add_executable(controller controller.c)
set_target_properties(controller PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(controller PRIVATE -Wall -Wextra -Wpedantic -Werror)
rapid_motor_header(controller "${MOTOR_JSON}" PREFIX AMAX22)

add_executable(model model.cpp)
set_target_properties(model PROPERTIES CXX_STANDARD 20 CXX_STANDARD_REQUIRED ON
                                       CXX_EXTENSIONS OFF)
target_compile_options(model PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_compile_definitions(model PRIVATE MOTOR_JSON="${MOTOR_JSON}")
target_link_libraries(model PRIVATE rapid::robots rapid::ident)
rapid_motor_header(model "${MOTOR_JSON}" PREFIX AMAX22)
