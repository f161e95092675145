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
# No fused multiply-adds: GCC contracts a·b + c into one FMA wherever the target has it (its
# default, also in ISO mode for C++), which rounds differently. The baseline and AVX2 clones have
# no FMA; the AVX-512 clone (ident/simd_clones.h) does, and must give the same results.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" OR CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  target_compile_options(rapid_ident PRIVATE -ffp-contract=off)
endif()
