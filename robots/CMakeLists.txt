# rapid_robots: robot-simulation library on Eigen (no Qt): motor model and motor parameter file,
# Lagrangian engine and constraints, control design, estimators, platforms.
file(GLOB RAPID_ROBOTS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(rapid_robots STATIC ${RAPID_ROBOTS_SOURCES})
target_include_directories(rapid_robots PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(rapid_robots PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
rapid_target_defaults(rapid_robots)
