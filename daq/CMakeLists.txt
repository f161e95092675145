# rapid_daq: samples, trial files, the bench model, the sweep, backends and the acquisition session.
rapid_library(rapid_daq)
target_link_libraries(rapid_daq PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
