# rapid_motor_header(<target> <motor.json> [PREFIX <macro prefix>] [HEADER <file name>])
#
# Generates, at build time, a C99/C++ header of motor constants from a motor parameter file
# (schema rapid-motor-params, as `rapid export --format json` writes it) and adds it to <target>:
#   #include "<header>"   ->   <PREFIX>_K_NM_PER_A, <PREFIX>_JE_KGM2, ... (units in the names)
# PREFIX defaults to RAPID_MOTOR, HEADER to the lower-case prefix + ".h". The generator is the
# installed `rapid export --from-json ... --format header`, the same code as a database export, so
# there is one header writer. The header is regenerated when the JSON file or rapid changes.
function(rapid_motor_header target json)
  cmake_parse_arguments(PARSE_ARGV 2 ARG "" "PREFIX;HEADER" "")
  if(ARG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "rapid_motor_header: unexpected arguments: ${ARG_UNPARSED_ARGUMENTS}")
  endif()
  if(NOT TARGET ${target})
    message(FATAL_ERROR "rapid_motor_header: '${target}' is not a target")
  endif()
  if(NOT TARGET rapid::rapid)
    message(FATAL_ERROR "rapid_motor_header: rapid::rapid is missing; call find_package(rapid)")
  endif()
  if(NOT ARG_PREFIX)
    set(ARG_PREFIX RAPID_MOTOR)
  endif()
  if(NOT ARG_PREFIX MATCHES "^[A-Za-z_][A-Za-z0-9_]*$")
    message(FATAL_ERROR "rapid_motor_header: PREFIX '${ARG_PREFIX}' is not a C identifier")
  endif()
  if(NOT ARG_HEADER)
    string(TOLOWER "${ARG_PREFIX}.h" ARG_HEADER)
  endif()
  get_filename_component(json_abs "${json}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
  if(NOT EXISTS "${json_abs}")
    message(FATAL_ERROR "rapid_motor_header: motor file '${json_abs}' does not exist")
  endif()
  set(out_dir "${CMAKE_CURRENT_BINARY_DIR}/rapid_motor_headers/${target}")
  set(out "${out_dir}/${ARG_HEADER}")
  add_custom_command(
    OUTPUT "${out}"
    COMMAND "${CMAKE_COMMAND}" -E make_directory "${out_dir}"
    COMMAND rapid::rapid export --from-json "${json_abs}" --format header --prefix "${ARG_PREFIX}"
            --out "${out}"
    DEPENDS "${json_abs}" "$<TARGET_FILE:rapid::rapid>"
    COMMENT "rapid: ${ARG_HEADER} from ${json}"
    VERBATIM)
  target_sources(${target} PRIVATE "${out}")
  target_include_directories(${target} PRIVATE "${out_dir}")
endfunction()
