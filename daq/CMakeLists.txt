# rapid_daq: samples, trial files, the bench model, the sweep, backends and the acquisition session.
file(GLOB RAPID_DAQ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(rapid_daq STATIC ${RAPID_DAQ_SOURCES})
target_include_directories(rapid_daq PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(rapid_daq PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
rapid_target_defaults(rapid_daq)
