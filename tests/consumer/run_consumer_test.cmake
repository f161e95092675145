# ctest consumer_find_package: install rapid into a temporary prefix, configure and build
# tests/consumer against it with find_package(rapid), run the two programs it built (a C
# controller on the generated header; a C++ program linking rapid::robots and rapid::ident).
#   cmake -DRAPID_BUILD_DIR=<build> -DRAPID_SOURCE_DIR=<repo> -DWORK_DIR=<scratch> -P this file
foreach(v RAPID_BUILD_DIR RAPID_SOURCE_DIR WORK_DIR)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "run_consumer_test.cmake: -D${v}=... is required")
  endif()
endforeach()
file(REMOVE_RECURSE "${WORK_DIR}")

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

run("${CMAKE_COMMAND}" --install "${RAPID_BUILD_DIR}" --prefix "${WORK_DIR}/prefix")
run("${CMAKE_COMMAND}" -S "${RAPID_SOURCE_DIR}/tests/consumer" -B "${WORK_DIR}/build" -G Ninja
    "-DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix")
run("${CMAKE_COMMAND}" --build "${WORK_DIR}/build")
run("${WORK_DIR}/build/controller")
if(NOT last_output MATCHES "model=Maxon A-max 22 64:1 k=0.361 gear=1")
  message(FATAL_ERROR "unexpected controller output: ${last_output}")
endif()
if(NOT EXISTS "${WORK_DIR}/build/rapid_motor_headers/controller/amax22.h")
  message(FATAL_ERROR "the generated header is not where rapid_motor_header() puts it")
endif()
set(controller_output "${last_output}")
run("${WORK_DIR}/build/model")
if(NOT last_output MATCHES "model=Maxon A-max 22 64:1 stall_nm=0.843896 loads=35 header_agrees=1")
  message(FATAL_ERROR "unexpected model output: ${last_output}")
endif()
message(STATUS "consumer built and ran: ${controller_output}${last_output}")
file(REMOVE_RECURSE "${WORK_DIR}")
