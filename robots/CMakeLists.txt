# rapid_robots (exported as rapid::robots): robot-simulation library on Eigen (no Qt): motor
# model and motor parameter file, Lagrangian engine and constraints, control design, estimators,
# platforms.
rapid_library(rapid_robots
  SOURCES
    control.cpp
    estimation.cpp
    lagrangian.cpp
    mip.cpp
    mip_sim.cpp
    motor_file.cpp
    motor_model.cpp
  HEADERS
    control.h
    estimation.h
    lagrangian.h
    mip.h
    mip_sim.h
    motor_file.h
    motor_model.h
)
target_link_libraries(rapid_robots PUBLIC rapid_base Eigen3::Eigen nlohmann_json::nlohmann_json)
