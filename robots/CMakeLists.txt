# rapid_robots (exported as rapid::robots): robot-simulation library on Eigen (no Qt): motor
# model and motor parameter file, Lagrangian engine and constraints, control design, estimators,
# platforms.
rapid_library(rapid_robots
  SOURCES
    backlash.cpp
    control.cpp
    encoder_velocity.cpp
    estimation.cpp
    lagrangian.cpp
    lagrangian_switched.cpp
    mip.cpp
    mip_sim.cpp
    motor_file.cpp
    motor_model.cpp
    projected_dynamics.cpp
    robot_eval.cpp
    sensors.cpp
    skysweeper.cpp
    skysweeper_fsm.cpp
    skysweeper_sim.cpp
    switchblade.cpp
    switchblade_sim.cpp
    switchbot.cpp
    switchbot_sim.cpp
    switched_sim.cpp
  HEADERS
    backlash.h
    control.h
    encoder_velocity.h
    estimation.h
    lagrangian.h
    lagrangian_switched.h
    mip.h
    mip_sim.h
    motor_file.h
    motor_model.h
    projected_dynamics.h
    robot_eval.h
    sensors.h
    skysweeper.h
    skysweeper_fsm.h
    skysweeper_sim.h
    switchblade.h
    switchblade_sim.h
    switchbot.h
    switchbot_sim.h
    switched_sim.h
)
target_link_libraries(rapid_robots PUBLIC rapid_base Eigen3::Eigen nlohmann_json::nlohmann_json)
# The longest compile of the tree (the switched kernels of every size): its own unit, so it
# runs beside the others rather than lengthening one of theirs.
set_source_files_properties(lagrangian_switched.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
