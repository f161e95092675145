# rapid_ident: pure numerics on Eigen (no Qt, no I/O): differentiation, smoothing, spin-down,
# least-squares fits and metrics. A controller build can link it alone.
file(GLOB RAPID_IDENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(rapid_ident STATIC ${RAPID_IDENT_SOURCES})
target_include_directories(rapid_ident PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(rapid_ident PUBLIC Eigen3::Eigen)
rapid_target_defaults(rapid_ident)
