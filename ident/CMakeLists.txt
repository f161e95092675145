# rapid_ident (exported as rapid::ident): pure numerics on Eigen (no Qt, no I/O):
# differentiation, smoothing, spin-down, least-squares fits and metrics. A controller build can
# link it alone.
rapid_library(rapid_ident
  SOURCES
    disc_loads.cpp
    least_squares.cpp
    motor_fit.cpp
    signal.cpp
    spindown.cpp
  HEADERS
    disc_loads.h
    least_squares.h
    motor_fit.h
    rig.h
    signal.h
    simd_clones.h
    spindown.h
)
target_link_libraries(rapid_ident PUBLIC rapid_base Eigen3::Eigen)
