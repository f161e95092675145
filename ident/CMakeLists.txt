# rapid_ident (exported as rapid::ident): pure numerics on Eigen (no Qt, no I/O):
# differentiation, smoothing, spin-down, least-squares fits and metrics. A controller build can
# link it alone.
rapid_library(rapid_ident
  SOURCES
    disc_loads.cpp
    lag_model.cpp
    least_squares.cpp
    motor_fit.cpp
    motor_fit_stages.cpp
    signal.cpp
    spindown.cpp
    validation.cpp
  HEADERS
    disc_loads.h
    lag_model.h
    least_squares.h
    motor_fit.h
    motor_fit_stages.h
    rig.h
    signal.h
    simd_clones.h
    spindown.h
    validation.h
)
target_link_libraries(rapid_ident PUBLIC rapid_base Eigen3::Eigen)
