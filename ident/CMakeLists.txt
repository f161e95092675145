# rapid_ident: pure numerics on Eigen (no Qt, no I/O): differentiation, smoothing, spin-down,
# least-squares fits and metrics. A controller build can link it alone.
rapid_library(rapid_ident)
target_link_libraries(rapid_ident PUBLIC rapid_base Eigen3::Eigen)
