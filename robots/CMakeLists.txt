# rapid_robots: robot-simulation library on Eigen (no Qt): motor model and motor parameter file,
# Lagrangian engine and constraints, control design, estimators, platforms.
rapid_library(rapid_robots)
target_link_libraries(rapid_robots PUBLIC rapid_base Eigen3::Eigen nlohmann_json::nlohmann_json)
