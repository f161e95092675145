# rapid_app: everything the CLI does (Qt6 Core); `rapid` is main.cpp on top of it so the tests
# can link the same code the binary runs.
find_package(Qt6 6.2 REQUIRED COMPONENTS Core)
rapid_library(rapid_app ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
target_link_libraries(rapid_app PUBLIC rapid_daq rapid_ident rapid_robots rapid_store Qt6::Core)
target_compile_definitions(rapid_app PUBLIC RAPID_VERSION="${PROJECT_VERSION}"
                                            RAPID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(rapid main.cpp)
target_link_libraries(rapid PRIVATE rapid_app)
rapid_target_defaults(rapid)
