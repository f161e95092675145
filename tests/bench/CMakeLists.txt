# Google Benchmark programs. Built with the tests, run by hand (see docs/benchmarks.md); never
# part of ctest, so no timing is ever asserted.
find_package(benchmark REQUIRED)
# One program per file, listed (one per line, sorted).
set(bench_programs
  batch_bench
  identify_bench
  identify_lot_run
  mip_sim_run
  robots_bench
  robots_traj_dump
  session_timing_bench
  switched_sim_run
  trial_read_bench
  trial_tokens_run
)
list(TRANSFORM bench_programs APPEND .cpp OUTPUT_VARIABLE bench_sources)
# Stand-alone programs built by hand with the command in their first lines (like the .c ones).
set(bench_by_hand
  qt_start.cpp
)
rapid_check_listed("benchmark programs" ${CMAKE_CURRENT_SOURCE_DIR} "*.cpp" ${bench_sources}
                   ${bench_by_hand})
# The robots programs need the robots library only (no Qt: quick to build for a before/after
# comparison of an engine change, docs/benchmarks.md).
set(robots_only_programs robots_bench robots_traj_dump)
# The parse + encode driver needs the trial reader and the store's codec only (a before/after
# build of daq/ and store/ is quick).
set(daq_only_programs trial_tokens_run)
foreach(name ${bench_programs})
  add_executable(${name} ${name}.cpp)
  if(name IN_LIST robots_only_programs)
    target_link_libraries(${name} PRIVATE rapid_robots benchmark::benchmark)
  elseif(name IN_LIST daq_only_programs)
    target_link_libraries(${name} PRIVATE rapid_daq rapid_store)
  else()
    target_link_libraries(${name} PRIVATE rapid_app benchmark::benchmark)
  endif()
  target_compile_definitions(${name} PRIVATE RAPID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  rapid_target_defaults(${name})
endforeach()

# The MIP against its scipy peer (sim_vs_peer.py, docs/benchmarks.md): the timing is run by hand;
# ctest checks only that the two trajectories still agree (ideal sensors, 2 s, 1e-6 rad), so the
# peer and the comparison cannot rot. Debian's python3 with numpy, scipy and sympy
# (scripts/install-deps.sh), not whichever python3 comes first on PATH.
find_program(RAPID_DEBIAN_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
# rapid_peer_agreement(<test name> <runner target> <sim_vs_peer.py arguments>...)
function(rapid_peer_agreement name runner)
  add_test(NAME ${name}
           COMMAND ${RAPID_DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/sim_vs_peer.py --check-only
                   ${ARGN} --runner $<TARGET_FILE:${runner}>)
  set_tests_properties(${name} PROPERTIES LABELS "robots;bench" TIMEOUT 120)
endfunction()

rapid_peer_agreement(robots_sim_vs_peer_agreement mip_sim_run --duration 2)
# Switchblade's V-balancing uprighting against its peer (switchblade_peer.py): the same check over
# 2 s (the tread's lift-off at the first sample and the swing up to balance), 1e-6 rad on φ, α,
# θ and the contact mode equal at every sample.
rapid_peer_agreement(robots_switchblade_vs_peer_agreement switched_sim_run
                     --platform switchblade --duration 2)
# Switchbot's kneel-to-stand against its peer (switchbot_peer.py): the whole 9 s maneuver (the
# lower legs' lift-off, the gain schedule along the moving reference, the hold), 1e-6 rad on φ,
# α, γ, θ and the contact mode equal at every sample.
rapid_peer_agreement(robots_switchbot_vs_peer_agreement switched_sim_run
                     --platform switchbot --duration 9)
# Switchbot's moonwalk against its peer (switchbot_peer.py): the whole 13 s (two cycles of the
# legs pivoting alternately, the left pulley held by the peer's own multiplier rows, the
# decentralized schedule, the hold), 1e-6 rad on both legs' φ, α, γ and θ against its solve_ivp
# (the C++'s 4 kHz RK4 meets it; docs/benchmarks.md, "fifth step"). sim_vs_peer.py without
# --check-only also checks the peer integrating as the C++ does (--fixed-step, the model's check).
rapid_peer_agreement(robots_switchbot_moonwalk_vs_peer_agreement switched_sim_run
                     --platform switchbot --scenario moonwalk --duration 13)
# SkySweeper's inchworm against its peer (skysweeper_peer.py): one stroke to its end condition
# (pivot-rolling, the clamp swaps with their seating and collisions, the mirrored rolling-pivot
# configuration, rolling resistance), 1e-6 rad on θ, γ, α and the machine's state and clamps
# equal at every sample.
rapid_peer_agreement(robots_skysweeper_vs_peer_agreement switched_sim_run
                     --platform skysweeper --scenario inchworm --cycles 1)
