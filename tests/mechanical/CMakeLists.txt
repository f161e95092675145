# mechanical/: every CAD model is rendered to STL with Debian's openscad and checked to be a
# non-empty, closed, consistently oriented manifold; the bolt/nut and disc meshes are integrated
# and compared with the inertia rapid computes from the same parameter file.
find_program(RAPID_OPENSCAD openscad)

add_executable(stl_check stl_check.cpp)
target_include_directories(stl_check PRIVATE ${PROJECT_SOURCE_DIR})
rapid_target_defaults(stl_check)
add_test(NAME mechanical.stl_check_self_test COMMAND stl_check --self-test)

add_executable(cad_inertia_check cad_inertia_check.cpp)
target_link_libraries(cad_inertia_check PRIVATE rapid_app)
rapid_target_defaults(cad_inertia_check)

set(mech_dir ${PROJECT_SOURCE_DIR}/mechanical)
# The parts, listed (one per line, sorted); rapid_params.scad (the parameter file), lib.scad (the
# helper library) and assembly.scad (the assembly view) are not parts.
set(scad_models
  ${mech_dir}/adapter_clamp.scad
  ${mech_dir}/adapter_clamp_shaft.scad
  ${mech_dir}/adapter_face.scad
  ${mech_dir}/base.scad
  ${mech_dir}/bearing_block.scad
  ${mech_dir}/bolt_with_nuts.scad
  ${mech_dir}/chuck.scad
  ${mech_dir}/disc.scad
  ${mech_dir}/shaft_hub.scad
)
list(TRANSFORM scad_models REPLACE "^.*/" "" OUTPUT_VARIABLE scad_names)
rapid_check_listed("CAD parts" ${mech_dir} "*.scad" ${scad_names} rapid_params.scad lib.scad
                   assembly.scad)

if(NOT RAPID_OPENSCAD)
  # Not skipped: CI must have openscad (scripts/install-deps.sh installs it).
  add_test(NAME mechanical.openscad_present COMMAND ${CMAKE_COMMAND} -E false)
  message(WARNING "openscad not found: the mechanical tests fail until scripts/install-deps.sh runs")
  return()
endif()

foreach(model ${scad_models})
  get_filename_component(name ${model} NAME_WE)
  add_test(NAME mechanical.render.${name}
           COMMAND ${CMAKE_COMMAND} -DOPENSCAD=${RAPID_OPENSCAD} -DSCAD=${model}
                   -DSTL=${CMAKE_CURRENT_BINARY_DIR}/stl/${name}.stl
                   -DCHECK=$<TARGET_FILE:stl_check>
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/render_check.cmake)
  set_tests_properties(mechanical.render.${name} PROPERTIES LABELS mechanical TIMEOUT 300)
endforeach()

add_test(NAME mechanical.cad_inertia
         COMMAND cad_inertia_check ${RAPID_OPENSCAD} ${mech_dir}
                 ${CMAKE_CURRENT_BINARY_DIR}/cad_inertia)
set_tests_properties(mechanical.cad_inertia mechanical.stl_check_self_test
                     PROPERTIES LABELS mechanical TIMEOUT 300)
