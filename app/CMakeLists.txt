# rapid_app: everything the CLI does (Qt6 Core); `rapid` is main.cpp on top of it so the tests
# can link the same code the binary runs.
find_package(Qt6 6.2 REQUIRED COMPONENTS Core)
rapid_library(rapid_app
  SOURCES
    bench_store.cpp
    cli.cpp
    cli_json.cpp
    cmd_batch.cpp
    cmd_db.cpp
    cmd_design.cpp
    cmd_devices.cpp
    cmd_export.cpp
    cmd_identify.cpp
    cmd_replay.cpp
    cmd_report.cpp
    cmd_rig.cpp
    cmd_robot.cpp
    cmd_run.cpp
    cmd_run_common.cpp
    cmd_sim.cpp
    cmd_sim_skysweeper.cpp
    cmd_spindown.cpp
    data_dir.cpp
    header_export.cpp
    identify_report.cpp
    lot_summary.cpp
    mip_sim_output.cpp
    rig_file.cpp
    rig_params.cpp
    robot_output.cpp
    skysweeper_output.cpp
    store_open.cpp
  HEADERS
    bench_store.h
    cli.h
    cli_json.h
    cmd_run_common.h
    data_dir.h
    header_export.h
    identify_report.h
    lot_summary.h
    mip_sim_output.h
    rig_file.h
    rig_params.h
    robot_output.h
    skysweeper_output.h
    store_open.h
  NOT_BUILT
    main.cpp  # the `rapid` executable below
)
target_link_libraries(rapid_app PUBLIC rapid_daq rapid_ident rapid_robots rapid_store rapid_plot
                                        Qt6::Core)
target_compile_definitions(rapid_app PUBLIC RAPID_VERSION="${PROJECT_VERSION}")

# The data directory, relative to the executable (app/data_dir.h): bindir -> datadir/rapid of the
# install layout. It is installed from the sources below, and the build tree stages the same
# layout beside its rapid as links into the sources, so the built and the installed rapid find
# their data the same way.
file(RELATIVE_PATH RAPID_DATA_FROM_BIN ${CMAKE_INSTALL_FULL_BINDIR}
     ${CMAKE_INSTALL_FULL_DATADIR}/rapid)
set_source_files_properties(data_dir.cpp PROPERTIES COMPILE_DEFINITIONS
                            RAPID_DATA_FROM_BIN="${RAPID_DATA_FROM_BIN}")
cmake_path(ABSOLUTE_PATH RAPID_DATA_FROM_BIN BASE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} NORMALIZE
           OUTPUT_VARIABLE staged_data)
file(MAKE_DIRECTORY ${staged_data})
foreach(pair "motors;fixtures/motors" "rig;fixtures/rig" "channel-maps;electrical/channel-maps"
        "usb-bench;electrical/usb-bench" "rapid_params.scad;mechanical/rapid_params.scad"
        "robots;robots/params")
  list(GET pair 0 name)
  list(GET pair 1 source)
  file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${source} ${staged_data}/${name} SYMBOLIC)
  if(IS_DIRECTORY ${PROJECT_SOURCE_DIR}/${source})
    install(DIRECTORY ${PROJECT_SOURCE_DIR}/${source}/ DESTINATION ${CMAKE_INSTALL_DATADIR}/rapid/${name}
            COMPONENT runtime FILES_MATCHING PATTERN "*.json")
  else()
    install(FILES ${PROJECT_SOURCE_DIR}/${source} DESTINATION ${CMAKE_INSTALL_DATADIR}/rapid
            COMPONENT runtime)
  endif()
endforeach()

add_executable(rapid main.cpp)
target_link_libraries(rapid PRIVATE rapid_app)
rapid_target_defaults(rapid)
